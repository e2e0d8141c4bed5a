"""The planner's constraint families: one registry that every module imposing or checking a
limit reads (the NLP's rows and bounds, the mesh's active families, the dense check, the
verification ratios, the start-state check and the inverse-dynamics endpoint).

Every point of the trajectory carries the collocation state
``z = (x, y, psi, V, omega, T_L, T_R)`` (T motor-side torques, N m). A *point family* is a
set of rows of :func:`limit_function`, CasADi expressions of z and the robot parameter
vector p, each bounded by the same field of :class:`planners.problem.Limits`:
|value| <= limit. The NLP imposes them at every collocation point (simple bounds on z for
the families that bound a column of z, general rows g otherwise) and the checks evaluate
the *same* function on a dense grid (:func:`limit_columns`). Two families are not point
limits: the torque rate (rows per mesh interval) and the corridor (rows at the path points,
bounded by the segment's geometry).

Each family is one class below; its docstring states its maths. An entry holds:

- ``name``: the family's key in :attr:`planners.transcription.Layout.families` (when it
  adds rows to g) and in the verification's ``limit_ratios`` / ``dense_limit_ratios``;
- ``limit``: the field of :class:`~planners.problem.Limits` (and of the inverse endpoint's
  limits) that bounds it;
- ``rows`` and :meth:`PointFamily.values`: the names and expressions of its rows of
  :func:`limit_function` (built from :class:`Point`);
- ``z_columns``: the columns of z it bounds directly (simple bounds on the decision vector),
  empty for rows of g;
- :meth:`PointFamily.nlp_bounds`: the bounds the NLP imposes, derived from the limits
  (tightened by the margin ``keep``; V >= 0 unless reversing; the torque's diagnosis scale);
- ``drivers`` / :meth:`PointFamily.start_fields`: the start-state field that drives each
  row (named in a rejected start);
- :meth:`PointFamily.magnitude`: |quantity| per sample, what the inverse endpoint compares
  with a limit.

Adding a limit: a field of :class:`~planners.problem.Limits` and a class here, listed in
:data:`REGISTRY` (``docs/constraints.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import TYPE_CHECKING, Any, ClassVar

import casadi as ca
import numpy as np

from model.dynamics import NP, FloatArray
from model.kinematics import motor_speeds
from model.params import PARAM_ORDER
from model.vectorised import ColumnFunction, bind

if TYPE_CHECKING:
    from model.params import RobotParams
    from planners.problem import PlanProblem, StartState
    from planners.transcription import Layout

NZ = 7  #: collocation state size (x, y, psi, V, omega, T_L, T_R)


def _inf(v: float | None) -> float:
    return math.inf if v is None else float(v)


@dataclass(frozen=True)
class Point:
    """What the rows of one point are written in: z's speed V [m/s], yaw rate omega
    [rad/s] and torques T_L, T_R [N m], and the motor speeds omega_m,L/R = n (V -+ l omega)
    / r [rad/s] (:func:`model.kinematics.motor_speeds`). CasADi SX (or NumPy) values."""

    V: Any
    omega: Any
    T_L: Any
    T_R: Any
    wm_l: Any
    wm_r: Any

    @classmethod
    def of(cls, z: Any, p: Any) -> Point:
        """The quantities of state ``z`` (7,) for the robot parameter vector ``p`` (NP,)."""
        q = {name: p[i] for i, name in enumerate(PARAM_ORDER)}
        V, omega = z[3], z[4]
        wm_l, wm_r = motor_speeds(V, omega, q["gear_ratio"], q["wheel_radius"], q["half_track"])
        return cls(V, omega, z[5], z[6], wm_l, wm_r)


class Family:
    """A constraint family (module docstring): its name, and the field of the limits that
    bounds it."""

    #: key in ``Layout.families`` (a family with rows in g) and in the verification ratios
    name: ClassVar[str]
    #: the field of :class:`~planners.problem.Limits` bounding it (None: the corridor)
    limit: ClassVar[str | None] = None
    #: whether a moving start's widening of the first segment's limits applies (see
    #: :func:`planners.bounds.nlp_bounds`)
    widened: ClassVar[bool] = True
    #: whether its path rows are rows of g at the interval's three Radau points as well as
    #: at its midpoint (False: at the midpoint only, the points held by simple bounds on w,
    #: :meth:`point_bounds`)
    rows_at_points: ClassVar[bool] = True

    def bound(self, limits: Any) -> float | None:
        """The limit value in ``limits`` (None when not given)."""
        return None if self.limit is None else getattr(limits, self.limit)

    def path_rows_per_point(self) -> int:
        """Its rows of g at each path point (0: none, or it is a simple bound on w)."""
        return 0

    def hull_rows(self) -> int:
        """Its rows of g per interval that bound a column's cubic between the points (0:
        none; see :class:`PointFamily`)."""
        return 0

    def active(self, problem: PlanProblem, *, use_corridor: bool = True) -> bool:
        """Whether ``problem`` needs its rows of g (a family with path rows): its limit is
        given."""
        return self.bound(problem.limits) is not None

    def path_rows(self, z: ca.SX, values: ca.SX, w0: ca.SX, w1: ca.SX) -> ca.SX:
        """The family's rows of g at one path point: state ``z``, its limit rows ``values``
        (:func:`limit_function`), in segment ``w0 -> w1``."""
        raise NotImplementedError

    def path_bounds(
        self, problem: PlanProblem, layout: Layout, keep: float, *, use_corridor: bool = True
    ) -> list[tuple[FloatArray, FloatArray]]:
        """(lower, upper) per interval (N,) of each of its rows of g at a path point."""
        raise NotImplementedError

    def magnitude(self, t: FloatArray, z: FloatArray, values: FloatArray) -> FloatArray:
        """|quantity| per sample (K,) that its limit bounds, from the samples' times ``t``
        (K,), states ``z`` (K, 7) and limit rows ``values`` (K, 9) (:func:`limit_samples`)."""
        raise NotImplementedError

    def point_bounds(
        self, problem: PlanProblem, layout: Layout
    ) -> list[tuple[int, FloatArray, FloatArray]]:
        """The simple bounds it puts on the states at the Radau points instead of rows there
        (``rows_at_points`` False): (column of z, lower, upper) with the bounds per interval
        (N,) of that column at each of the interval's three points."""
        return []


class PointFamily(Family):
    """Rows of :func:`limit_function` at one point, each bounded by |value| <= limit."""

    #: names of its rows of :func:`limit_function`
    rows: ClassVar[tuple[str, ...]]
    #: the field of :class:`~planners.problem.StartState` driving each row
    drivers: ClassVar[tuple[str, ...]]
    #: the columns of z it bounds as simple bounds on w (empty: rows of g)
    z_columns: ClassVar[tuple[int, ...]] = ()
    #: whether the NLP bounds its rows on every interval by their Bernstein coefficients
    #: (rows of g per interval, :func:`planners.transcription.bernstein_matrix`) instead of
    #: at points: on a mesh interval each row is a polynomial of degree ``degree`` in tau
    #: (the states cubic, the torques linear), which lies within the hull of its
    #: coefficients, so bounded coefficients bound it at every instant, where bounded
    #: points let it pass the limit between them. A family bounding a column of z keeps its
    #: simple bounds (the end coefficients) and adds the interior ones.
    hull: ClassVar[bool] = False
    #: the degree in tau of its rows on an interval (for the hull)
    degree: ClassVar[int] = 3
    #: its rows' place in :func:`limit_function` (set by the registry)
    columns: slice

    def values(self, pt: Point) -> list[Any]:
        """Its rows at a point, in the order of ``rows``."""
        raise NotImplementedError

    def path_rows_per_point(self) -> int:
        return 0 if self.z_columns or self.hull else len(self.rows)

    def hull_rows(self) -> int:
        """Its hull rows per interval (see ``hull``): the coefficients beta_1..beta_m of
        each row, m = ``degree`` (beta_0 is the previous interval's beta_m, the same point);
        a family of simple bounds leaves out the interval's end value beta_m (a simple
        bound)."""
        if not self.hull:
            return 0
        if self.z_columns:
            return (self.degree - 1) * len(self.z_columns)
        return self.degree * len(self.rows)

    def nlp_bounds(
        self, problem: PlanProblem, keep: float, torque_scale: float = 1.0
    ) -> tuple[float, float]:
        """(lower, upper) bound the NLP imposes on each row: the limit tightened to ``keep``
        of itself, -inf..inf without one (``torque_scale``: the diagnosis's relaxation of
        the torque limit, read by the torque family only)."""
        hi = _inf(self.bound(problem.limits)) * keep
        return -hi, hi

    def path_rows(self, z: ca.SX, values: ca.SX, w0: ca.SX, w1: ca.SX) -> ca.SX:
        return ca.vertcat(*[values[r] for r in range(self.columns.start, self.columns.stop)])

    def path_bounds(
        self, problem: PlanProblem, layout: Layout, keep: float, *, use_corridor: bool = True
    ) -> list[tuple[FloatArray, FloatArray]]:
        lo, hi = self.nlp_bounds(problem, keep)
        N = layout.n_intervals
        return [(np.full(N, lo), np.full(N, hi)) for _ in self.rows]

    def start_fields(self, start: StartState, robot: RobotParams) -> tuple[str, ...]:
        """The start-state field driving each row (named when a start exceeds the limit)."""
        return self.drivers

    def ratio(self, values: FloatArray, bound: float) -> float:
        """max |row| / bound over the samples ``values`` (K, len(rows)) of its rows."""
        out = 0.0
        for r in range(values.shape[1]):
            out = max(out, float(np.max(np.abs(values[:, r])) / bound))
        return out

    def exceeded(self, problem: PlanProblem, values: FloatArray, tolerance: float) -> np.ndarray:
        """Where the samples ``values`` (K, len(rows)) of its rows exceed the limit by more
        than the relative ``tolerance``, (K,) bool."""
        bound = self.bound(problem.limits)
        if bound is None:
            return np.zeros(values.shape[0], dtype=bool)
        out: np.ndarray = np.any(np.abs(values) > bound * (1 + tolerance), axis=1)
        return out

    def magnitude(self, t: FloatArray, z: FloatArray, values: FloatArray) -> FloatArray:
        """The largest |row| among its rows of ``values`` per sample (K,)."""
        out: FloatArray = np.abs(values[:, self.columns]).max(axis=1)
        return out


class MotorTorque(PointFamily):
    """Motor torque  |T_i| <= T_max  [N m] (i = L, R; motor side of the gear).

    A simple bound on the torques of w (T is linear on each mesh interval, so the bound at
    the mesh points holds at every instant), T_max tightened by the NLP's margin and
    scaled by the diagnosis's ``torque_scale``. The dense check and the verification judge
    the torques of eq. (15) and the references instead of the collocation's linear T."""

    name = limit = "motor_torque"
    rows = ("torque_left", "torque_right")
    drivers = ("torque_left", "torque_right")
    z_columns = (5, 6)

    def values(self, pt: Point) -> list[Any]:
        return [pt.T_L, pt.T_R]

    def nlp_bounds(
        self, problem: PlanProblem, keep: float, torque_scale: float = 1.0
    ) -> tuple[float, float]:
        tmax = problem.limits.motor_torque * torque_scale * keep
        return -tmax, tmax


class Speed(PointFamily):
    """Forward speed  |V| <= v_max  [m/s], and V >= 0 unless ``allow_reverse``.

    A simple bound on V at every collocation point; the dense check also flags V < 0
    between the points (beyond the dense tolerance of v_max, or of 1 m/s without one)."""

    name = limit = "speed"
    rows = ("speed",)
    drivers = ("v",)
    z_columns = (3,)

    def values(self, pt: Point) -> list[Any]:
        return [pt.V]

    def nlp_bounds(
        self, problem: PlanProblem, keep: float, torque_scale: float = 1.0
    ) -> tuple[float, float]:
        v_hi = _inf(problem.limits.speed) * keep
        return (-v_hi if problem.allow_reverse else 0.0), v_hi

    def exceeded(self, problem: PlanProblem, values: FloatArray, tolerance: float) -> np.ndarray:
        over = super().exceeded(problem, values, tolerance)
        if problem.allow_reverse:
            return over
        return over | (values[:, 0] < -self.reverse_tolerance(problem, tolerance))

    @staticmethod
    def reverse_tolerance(problem: PlanProblem, tolerance: float) -> float:
        """How far [m/s] V of a forward-only plan may fall below zero for a relative
        ``tolerance``: that share of v_max, or of 1 m/s without a speed limit."""
        scale = problem.limits.speed if problem.limits.speed is not None else 1.0
        return tolerance * scale

    @staticmethod
    def reverse(problem: PlanProblem, values: FloatArray) -> float:
        """The largest backward speed [m/s] among the samples ``values`` (K, 1) of V of a
        forward-only plan (0 where none, and whenever ``allow_reverse``)."""
        if problem.allow_reverse or values.size == 0:
            return 0.0
        return max(0.0, -float(np.min(values[:, 0])))


class AngularSpeed(PointFamily):
    """Yaw rate  |omega| <= omega_max  [rad/s] at every instant.

    A simple bound on omega at every collocation point and, on each mesh interval, two rows
    of g on the interior Bernstein coefficients beta_1, beta_2 of omega's cubic
    (:func:`planners.transcription.bernstein_matrix`, linear in the interval's values of
    omega):

        omega(tau) = sum_k beta_k b_k(tau),   b_k >= 0,  sum_k b_k = 1   (tau in [0, 1]),

    so |beta_k| <= omega_max for k = 0..3 (beta_0, beta_3 the end values, held by the
    simple bounds) gives |omega(tau)| <= omega_max on the whole interval. A turn shorter
    than an interval drives omega to a peak between the points, where the collocation
    points alone let it pass the limit by up to 10 % (general routes, bench/README.md) and
    the mesh had to be refined 2-3 times about it. The hull is conservative at a peak
    inside one interval: for omega = w - a (tau - 1/2)^2 it is a / 12 above the peak
    (a third of the drop to the interval's ends), which costs 0.05-0.15 % of the duration
    on those routes and vanishes as the mesh refines."""

    name = limit = "angular_speed"
    rows = ("angular_speed",)
    drivers = ("omega",)
    z_columns = (4,)
    hull = True

    def values(self, pt: Point) -> list[Any]:
        return [pt.omega]


class MotorSpeed(PointFamily):
    """Motor speed  |omega_m,i| = |n (V -+ l omega) / r| <= W  [rad/s] at every instant.

    omega_m,i is linear in the state, a cubic in tau on each interval; the NLP bounds its
    Bernstein coefficients beta_1..beta_3 (rows of g, linear; beta_0 is the previous
    interval's beta_3) by W, which bounds the cubic on the whole interval (the hull
    property, :class:`AngularSpeed`)."""

    name = limit = "motor_speed"
    rows = ("motor_speed_left", "motor_speed_right")
    drivers = ("v", "v")
    hull = True

    def values(self, pt: Point) -> list[Any]:
        return [pt.wm_l, pt.wm_r]

    def start_fields(self, start: StartState, robot: RobotParams) -> tuple[str, ...]:
        """``omega`` when the turning part l |omega| of a wheel's speed dominates, else ``v``."""
        turning = "omega" if robot.half_track * abs(start.omega) > abs(start.v) else "v"
        return (turning, turning)


class MotorPower(PointFamily):
    """Mechanical motor power  |T_i omega_m,i| <= P  [W] (rows of g at the path points).

    On a mesh interval T_i is linear and omega_m,i cubic in tau, so the power is a quartic;
    the NLP bounds it at the three Radau points and the midpoint, and the dense check
    refines the mesh where it passes P between them (by up to 1.8 % on a first solve, where
    a torque limit gives way to the power limit). Its hull (``hull``, of degree 4: the
    coefficients beta_k = sum_{a+c=k} C(1, a) C(3, c) / C(4, k) T_a W_c, bilinear in the
    Bernstein coefficients T_a of T and W_c of omega_m) was tried and is left out: it
    holds P at every instant with no refinement, but its plans came out 0.1-0.6 % longer on
    random power-limited requests (a line T under the hyperbola P / omega_m leaves power
    unused that the refinement's gain estimate does not always recover), against the
    quality the point rows with refinement give (bench/README.md)."""

    name = limit = "motor_power"
    rows = ("power_left", "power_right")
    drivers = ("torque_left", "torque_right")

    def values(self, pt: Point) -> list[Any]:
        return [pt.T_L * pt.wm_l, pt.T_R * pt.wm_r]


class LateralAcceleration(PointFamily):
    """Lateral (centripetal) acceleration  |V omega| <= a_lat  [m/s^2] (a row of g)."""

    name = limit = "lateral_acceleration"
    rows = ("lateral_acceleration",)
    drivers = ("v",)

    def values(self, pt: Point) -> list[Any]:
        return [pt.V * pt.omega]


class TorqueRate(Family):
    """Torque rate  |dT_i/dt| <= R  [N m/s], R = ``limits.torque_rate`` (default
    T_max / 0.05 s).

    The torques are linear on each mesh interval, so u_j = (T_j+1 - T_j) / h_j is constant
    there, and one ranged row per torque and interval

        -1 <= (T_j+1 - T_j) / (R h_j) <= 1        (dimensionless: the rate over its limit)

    holds it at every instant. A ranged row costs the KKT system of IPOPT one row and one
    slack, where the two linear rows (T_j+1 - T_j) -+ R h_j <= / >= 0 it replaces cost two
    of each: with the ranged mesh row (:mod:`planners.transcription`) 6 of 49 KKT
    dimensions per interval fewer, 9 % less time per IPOPT iteration (bench/README.md).
    h_j > 0 is kept by its bound and the mesh row. R enters the NLP as a parameter. A rate
    that ramps the whole torque range in under FREE_RAMP_TIME counts as none at the route's
    ends (the torques are not held at zero there)."""

    name = limit = "motor_torque_rate"
    #: s: a rate limit this fast counts as "no rate limit" at the ends
    FREE_RAMP_TIME = 1e-3
    #: bounds of the two rows (left, right)
    ROW_LOWER = (-1.0, -1.0)
    ROW_UPPER = (1.0, 1.0)

    def value(self, limits: Any) -> float:
        """R [N m/s] in force (the default when not given)."""
        rate: float = limits.torque_rate
        return rate

    def free_ends(self, limits: Any) -> bool:
        """Whether the rate limit is too fast to matter at the ends (FREE_RAMP_TIME)."""
        return bool(limits.motor_torque / self.value(limits) < self.FREE_RAMP_TIME)

    def interval_rows(self, T_prev: ca.SX, T_next: ca.SX, h: ca.SX, rate: ca.SX) -> ca.SX:
        """The two rows of one interval (class docstring), (2,)."""
        out: ca.SX = (T_next - T_prev) / (rate * h)
        return out

    def magnitude(self, t: FloatArray, z: FloatArray, values: FloatArray) -> FloatArray:
        """max_i |dT_i/dt| per sample (K,), by finite differences of the torques of z on
        the times ``t``."""
        out: FloatArray = np.abs(np.gradient(z[:, 5:7], t, axis=0)).max(axis=1)
        return out


class Corridor(Family):
    """Corridor: the robot's position P stays in a rectangle about each segment.

    Segment k from waypoint W_k to W_k+1 (unit direction e, length L_k) with lane
    (left_k, right_k) [m] (:meth:`~planners.problem.PlanProblem.lanes`), at the points of
    segment k (two rows of g at each path point):

        -right_k <= e x (P - W_k) <= left_k,   -c_k <= e . (P - W_k) <= L_k + c_k,

    c_k = max(left_k, right_k). Not widened for a moving start. Where every segment with a
    lane runs along the x or the y axis, :class:`BoxCorridor` imposes the same rectangles
    instead."""

    name = "corridor"
    widened = False

    def path_rows_per_point(self) -> int:
        return 2

    def active(self, problem: PlanProblem, *, use_corridor: bool = True) -> bool:
        return use_corridor and problem.lanes() is not None and not axis_aligned_lanes(problem)

    def path_rows(self, z: ca.SX, values: ca.SX, w0: ca.SX, w1: ca.SX) -> ca.SX:
        return corridor_offsets(z, w0, w1)

    def path_bounds(
        self, problem: PlanProblem, layout: Layout, keep: float, *, use_corridor: bool = True
    ) -> list[tuple[FloatArray, FloatArray]]:
        lanes = problem.lanes() if use_corridor else None
        if lanes is None:
            lanes = np.full((layout.n_segments, 2), np.inf)
        pts = np.array([[w.x, w.y] for w in problem.waypoints])
        seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        seg = layout.segment_of_interval()
        left, right = lanes[seg, 0], lanes[seg, 1]
        ends = np.maximum(left, right)
        return [(-right, left), (-ends, seg_len[seg] + ends)]


class BoxCorridor(Corridor):
    """Corridor whose every lane runs along the x or the y axis (an aisle grid): the same
    rectangles as :class:`Corridor`, imposed more cheaply.

    A rectangle about a segment along an axis is a box in (x, y): with e = (+-1, 0) or
    (0, +-1) and n = (-e_y, e_x), the rectangle {W_k + a e + b n : -c_k <= a <= L_k + c_k,
    -right_k <= b <= left_k} is [min, max] of its corners in each coordinate. At the
    interval's three Radau points it is therefore imposed as simple bounds on the states x
    and y (:meth:`point_bounds`), which cost IPOPT's KKT system nothing, where each row of
    g costs two of its dimensions (the row and its slack: 12 of an interval's 59 with the
    rows at the points); at the midpoint, which is not a variable, by the two offset rows
    of :class:`Corridor`. The NLP is the same NLP. Lanes along a grid turned by theta
    (:func:`lane_grid_angle`) get it in the grid's frame
    (:func:`planners.spans.solve_span`)."""

    name = "corridor_box"
    rows_at_points = False

    def active(self, problem: PlanProblem, *, use_corridor: bool = True) -> bool:
        return use_corridor and axis_aligned_lanes(problem)

    def point_bounds(
        self, problem: PlanProblem, layout: Layout
    ) -> list[tuple[int, FloatArray, FloatArray]]:
        lanes = problem.lanes()
        S = layout.n_segments
        lo, hi = np.full((S, 2), -np.inf), np.full((S, 2), np.inf)
        if lanes is not None:
            pts = np.array([[w.x, w.y] for w in problem.waypoints])
            for k in range(S):
                left, right = lanes[k]
                if not (math.isfinite(left) and math.isfinite(right)):
                    continue
                d = pts[k + 1] - pts[k]
                length = float(np.hypot(d[0], d[1]))
                e = d / length
                n = np.array([-e[1], e[0]])
                c = max(left, right)
                corners = np.array(
                    [pts[k] + a * e + b * n for a in (-c, length + c) for b in (-right, left)]
                )
                lo[k], hi[k] = corners.min(axis=0), corners.max(axis=0)
        seg = layout.segment_of_interval()
        return [(0, lo[seg, 0], hi[seg, 0]), (1, lo[seg, 1], hi[seg, 1])]


#: a lane's direction within this angle [rad] of a grid line runs along the grid (its box and
#: its rectangle then differ by at most this times its length, nanometres)
AXIS_TOLERANCE = 1e-9


def lane_grid_angle(problem: PlanProblem) -> float | None:
    """The angle theta in [0, pi/2) [rad] of a grid that every segment of ``problem`` with a
    corridor runs along: each such segment's direction is theta + k pi/2 for an integer k,
    to ``AXIS_TOLERANCE``; 0 for the x and y axes themselves, None without a corridor or
    without such a grid (an aisle grid drawn in a map frame turned by theta gives theta)."""
    lanes = problem.lanes()
    if lanes is None:
        return None
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    d = np.diff(pts, axis=0)[np.isfinite(lanes).all(axis=1)]
    quarter = math.pi / 2
    ang = np.mod(np.arctan2(d[:, 1], d[:, 0]), quarter)
    theta = float(ang[0])
    off = np.mod(ang - theta + quarter / 2, quarter) - quarter / 2
    if np.max(np.abs(off)) > AXIS_TOLERANCE:
        return None
    return 0.0 if min(theta, quarter - theta) <= AXIS_TOLERANCE else theta


def axis_aligned_lanes(problem: PlanProblem) -> bool:
    """Whether every segment of ``problem`` with a corridor runs along the x or the y axis."""
    return lane_grid_angle(problem) == 0.0


def corridor_offsets(z: ca.SX, w0: ca.SX, w1: ca.SX) -> ca.SX:
    """(lateral, longitudinal) offset [m] of z's position from the segment w0 -> w1."""
    d = w1 - w0
    length = ca.sqrt(ca.sumsqr(d))
    e = d / length
    rel = z[0:2] - w0
    return ca.vertcat(e[0] * rel[1] - e[1] * rel[0], e[0] * rel[0] + e[1] * rel[1])


MOTOR_TORQUE = MotorTorque()
SPEED = Speed()
TORQUE_RATE = TorqueRate()
CORRIDOR = Corridor()
BOX_CORRIDOR = BoxCorridor()

#: The registry: every constraint family. The point families' rows of
#: :func:`limit_function` and the families' rows of g at a path point follow this order.
REGISTRY: tuple[Family, ...] = (
    MOTOR_TORQUE,
    SPEED,
    AngularSpeed(),
    MotorSpeed(),
    MotorPower(),
    LateralAcceleration(),
    TORQUE_RATE,
    CORRIDOR,
    BOX_CORRIDOR,
)

#: the families with rows of :func:`limit_function`, in its order
POINT_FAMILIES: tuple[PointFamily, ...] = tuple(f for f in REGISTRY if isinstance(f, PointFamily))
_start = 0
for _fam in POINT_FAMILIES:
    _fam.columns = slice(_start, _start + len(_fam.rows))
    _start += len(_fam.rows)
del _start, _fam

#: the optional families, which add rows of g when a problem needs them (at each path point,
#: or per interval on the hull of a column's cubic)
#: (:meth:`Family.active`), by name, in row order
PATH_FAMILIES: dict[str, Family] = {
    f.name: f for f in REGISTRY if f.path_rows_per_point() or f.hull_rows()
}
#: the families by the field of the limits bounding them
BY_LIMIT: dict[str, Family] = {f.limit: f for f in REGISTRY if f.limit is not None}

#: Names of the rows of :func:`limit_function`, in order, with the limit field bounding each.
LIMIT_ROWS: tuple[tuple[str, str], ...] = tuple(
    (row, str(f.limit)) for f in POINT_FAMILIES for row in f.rows
)


@cache
def limit_function() -> ca.Function:
    """``limits(z[7], p[NP]) -> values[9]``: the point families' rows, in the order of
    :data:`LIMIT_ROWS`."""
    z = ca.SX.sym("z", NZ)
    p = ca.SX.sym("p", NP)
    pt = Point.of(z, p)
    values = ca.vertcat(*[v for f in POINT_FAMILIES for v in f.values(pt)])
    return ca.Function("limits", [z, p], [values], ["z", "p"], ["values"])


@lru_cache(maxsize=32)
def limit_columns(p: tuple[float, ...]) -> ColumnFunction:
    """:func:`limit_function` for the robot of parameter vector ``p`` (folded in), evaluated
    on many columns at once (:mod:`model.vectorised`): ``(z [7, K]) -> values [9, K]``."""
    return ColumnFunction(bind(limit_function(), 1, p))


def limit_samples(robot: RobotParams, z: FloatArray) -> FloatArray:
    """Rows of :data:`LIMIT_ROWS` at states z (K, 7) of ``robot``, shape (K, 9)."""
    (values,) = limit_columns(tuple(float(v) for v in robot.vector()))(z.T)
    return np.asarray(values.T, dtype=float)

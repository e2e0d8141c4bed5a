"""Evaluate limits on the collocation polynomials: dense checks, samples, torque references."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np

from model.direct import interval_end_states, simulate_fixed_step
from model.dynamics import FloatArray, state_derivative, wheel_torques_for
from model.kinematics import motor_speeds, window_inconsistency
from planners.constraints import (
    CORRIDOR,
    MOTOR_TORQUE,
    POINT_FAMILIES,
    SPEED,
    PointFamily,
    limit_samples,
)
from planners.problem import PlanProblem
from planners.references import bounded_projection, quadrature_loads
from planners.sampling import Solution

#: open-loop drift [m] at the waypoints above which the mesh is refined, for routes up to
#: DRIFT_LENGTH_SCALE long; longer routes allow it in proportion to their length (a heading
#: error turns into a lateral error that grows with the distance driven)
DRIFT_TOLERANCE = 4e-3
DRIFT_LENGTH_SCALE = 100.0  # m
#: largest RK4 step [s] of the drift simulation (errors of micrometres per interval)
DRIFT_MAX_STEP = 0.04
DENSE_TOLERANCE = 1e-3  # relative excess over a limit that triggers refinement
#: share of an interval after its start where the eq. (15) torque is not judged (see
#: :func:`dense_check`)
TORQUE_EDGE = 0.02
#: largest disagreement [m] of the sampled positions with the integral of the plan's own
#: speed and heading over any CONSISTENCY_WINDOW [s] (:func:`inconsistent_segments`)
CONSISTENCY_TOLERANCE = 1.5e-3
CONSISTENCY_WINDOW = 0.5
REFERENCE_GAUSS_POINTS = 2  # quadrature nodes per piece of the projection's loads


def limit_values(problem: PlanProblem, z: FloatArray) -> FloatArray:
    """Rows of :data:`planners.constraints.LIMIT_ROWS` at states z (K, 7), shape (K, 9)."""
    return limit_samples(problem.robot, z)


def limit_ratios(problem: PlanProblem, values: FloatArray) -> dict[str, float]:
    """max |row| / limit of every point family whose limit is given, by limit name, from
    the samples ``values`` (K, 9) of :func:`limit_values`."""
    ratios: dict[str, float] = {}
    for fam in POINT_FAMILIES:
        bound = fam.bound(problem.limits)
        if bound is not None:
            ratios[fam.name] = fam.ratio(values[:, fam.columns], bound)
    return ratios


def reference_torques(problem: PlanProblem, z: FloatArray, zdot: FloatArray) -> FloatArray:
    """Motor-side torques (K, 2) from eq. (15) on sampled states and their derivatives."""
    robot = problem.robot
    M = wheel_torques_for(robot, z[:, :5], zdot[:, 3:5])
    return M / (robot.gear_efficiency * robot.gear_ratio)


def sampled(problem: PlanProblem, sol: Solution, t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(z, zdot) at ``t`` from the polynomials; at t = 0 zdot comes from eq. (9)."""

    def f(z: FloatArray) -> FloatArray:
        return state_derivative(problem.robot, z[:, :5], z[:, 5:7])

    return sol.evaluate_consistent(t, f)


@dataclass(frozen=True)
class SampleGrid:
    """A solution on its output grid, evaluated once for every check that reads it: the
    sample times t (K,) of :func:`sample_times` and (z, zdot) (K, 7) there (:func:`sampled`)."""

    t: FloatArray
    z: FloatArray
    zdot: FloatArray

    @classmethod
    def of(cls, problem: PlanProblem, sol: Solution) -> SampleGrid:
        t = sample_times(sol.duration, problem.sample_period)
        z, zdot = sampled(problem, sol, t)
        return cls(t, z, zdot)


def row_families() -> tuple[PointFamily, ...]:
    """The point families the NLP holds by rows of g at the path points only (the three
    Radau points and the midpoint of each interval): ``motor_power`` and
    ``lateral_acceleration``. Between those points their polynomials are bounded by nothing
    (the families of simple bounds and hulls are bounded at every instant), so they are the
    ones :func:`planners.solve` may tighten where refining the mesh did not hold them."""
    return tuple(f for f in POINT_FAMILIES if f.path_rows_per_point() > 0)


@dataclass(frozen=True)
class DenseCheck:
    """The limits on a dense grid: ``ratios`` max |row| / limit by limit name, ``bad`` the
    segments where some limit is exceeded beyond DENSE_TOLERANCE, ``segment_ratios`` the
    ratio per segment (S,) of each row family whose limit is given (:func:`row_families`,
    by name), ``others`` the segments of ``bad`` where a limit other than a row
    family's is exceeded, and ``reverse`` the largest backward speed [m/s] of a
    forward-only plan (:meth:`planners.constraints.Speed.reverse`; no ratio shows it)."""

    ratios: dict[str, float]
    bad: set[int]
    segment_ratios: dict[str, FloatArray]
    others: set[int]
    reverse: float = 0.0


def dense_check(
    problem: PlanProblem, sol: Solution, grid: SampleGrid | None = None
) -> tuple[dict[str, float], set[int]]:
    """(ratios, bad) of :func:`dense_limits`."""
    out = dense_limits(problem, sol, grid)
    return out.ratios, out.bad


def dense_limits(problem: PlanProblem, sol: Solution, grid: SampleGrid | None = None) -> DenseCheck:
    """Dense limit ratios and the segments where a limit is exceeded beyond tolerance.

    The grid is 12 points per mesh interval and the output sample times (``grid``, when
    the caller has evaluated them already: :class:`SampleGrid`). The
    torque is eq. (15) on the state polynomials, which involves their time derivative; an
    LGR polynomial is collocated at its interval's Radau points and its end, not at its
    start, so over the first TORQUE_EDGE of an interval its derivative carries the
    discretisation's jump at the mesh point (up to 0.9 % of the torque limit on random
    warehouse routes, at tau ~ 0.001) rather than the plan: the torque is not judged there
    (the references integrate over it, :func:`torque_samples`; states and the other limits
    are judged everywhere)."""
    grid = grid or SampleGrid.of(problem, sol)
    td = sol.dense_times()
    zd, zdd = sampled(problem, sol, td)
    t = np.concatenate([td, grid.t])
    z, zdot = np.vstack([zd, grid.z]), np.vstack([zdd, grid.zdot])
    vals = limit_values(problem, z)
    torque = MOTOR_TORQUE.columns
    vals[:, torque] = reference_torques(problem, z, zdot)
    # the interval evaluate() uses for each time (a mesh point belongs to the one it ends)
    je = np.clip(np.searchsorted(sol.t_start, t, side="left") - 1, 0, sol.h.size - 1)
    tau = (t - sol.t_start[je]) / sol.h[je]
    # the first dense point of an interval sits at tau = TORQUE_EDGE itself: judged whichever
    # way its tau rounds
    vals[(tau < TORQUE_EDGE * (1.0 - 1e-9)) & (t > 0.0), torque] = 0.0
    ratios = limit_ratios(problem, vals)
    seg = segment_at(sol, t)
    by_rows = row_families()
    others: set[int] = set()
    for fam in POINT_FAMILIES:
        if fam not in by_rows:
            over = fam.exceeded(problem, vals[:, fam.columns], DENSE_TOLERANCE)
            others.update(int(s) for s in np.unique(seg[over]))
    # the row families' ratio per segment, and from it where they exceed
    rows: set[int] = set()
    per_segment: dict[str, FloatArray] = {}
    for fam in by_rows:
        bound = fam.bound(problem.limits)
        if bound is not None:
            r = np.zeros(sol.layout.n_segments)
            np.maximum.at(r, seg, fam.magnitude(t, z, vals) / bound)
            per_segment[fam.name] = r
            rows.update(int(s) for s in np.flatnonzero(r > 1.0 + DENSE_TOLERANCE))
    lanes = problem.lanes()
    if lanes is not None:
        used = lane_ratios(problem, z[:, 0:2], seg, lanes)
        ratios[CORRIDOR.name] = float(np.max(used))
        others.update(int(s) for s in np.unique(seg[used > 1 + DENSE_TOLERANCE]))
    reverse = SPEED.reverse(problem, vals[:, SPEED.columns])
    return DenseCheck(ratios, rows | others, per_segment, others, reverse)


def segment_at(sol: Solution, t: FloatArray) -> np.ndarray:
    """The segment of each time ``t`` (K,) of ``sol`` (a mesh point belongs to the interval
    it starts), shape (K,)."""
    j = np.clip(np.searchsorted(sol.t_start, t, side="right") - 1, 0, sol.h.size - 1)
    out: np.ndarray = sol.layout.segment_of_interval()[j]
    return out


def lane_excess(problem: PlanProblem, sol: Solution, first: int = 0) -> dict[str, float]:
    """Where a solution leaves the corridor list of ``problem``: ``corridor[k].left`` (or
    ``.right``, or ``corridor[k]`` for a symmetric half-width) -> the largest offset [m]
    to that side on segment k, for every side exceeded on the dense grid (segment numbers
    counted from the route's waypoint ``first``)."""
    lanes = problem.lanes()
    if lanes is None:
        return {}
    t = sol.dense_times(4)
    z, _ = sol.evaluate(t)
    seg = segment_at(sol, t)
    lat = lateral_offsets(problem, z[:, 0:2], seg)
    out: dict[str, float] = {}
    entries = problem.corridor if isinstance(problem.corridor, list) else None
    for k in np.unique(seg):
        on = seg == k
        for side, col, offset in (("left", 0, lat[on].max()), ("right", 1, -lat[on].min())):
            if offset > lanes[k, col] * (1 + DENSE_TOLERANCE):
                symmetric = entries is None or not hasattr(entries[k], "left")
                name = f"corridor[{first + k}]" + ("" if symmetric else f".{side}")
                out[name] = max(out.get(name, 0.0), float(offset))
    return out


def lateral_offsets(problem: PlanProblem, xy: FloatArray, seg: np.ndarray) -> FloatArray:
    """Signed offset e x (P - W_k) [m] of each point ``xy`` (K, 2) from the line of its
    segment ``seg`` (K,) (unit direction e from W_k to W_k+1): positive to the left."""
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    d = pts[seg + 1] - pts[seg]
    e = d / np.linalg.norm(d, axis=1, keepdims=True)
    rel = xy - pts[seg]
    out: FloatArray = e[:, 0] * rel[:, 1] - e[:, 1] * rel[:, 0]
    return out


def lane_ratios(
    problem: PlanProblem, xy: FloatArray, seg: np.ndarray, lanes: FloatArray
) -> FloatArray:
    """Share of its lane each point uses (K,): the offset of :func:`lateral_offsets` over
    the lane's width on that side (``lanes`` (S, 2) = (left, right) [m]; 0 where a
    segment has no corridor)."""
    lat = lateral_offsets(problem, xy, seg)
    width = np.where(lat >= 0.0, lanes[seg, 0], lanes[seg, 1])
    out: FloatArray = np.abs(lat) / width
    return out


def sample_times(duration: float, period: float) -> FloatArray:
    """0, period, 2 period, ... and exactly ``duration`` last (shape (K,))."""
    n = math.floor(duration / period + 1e-9)
    t: FloatArray = np.arange(n + 1, dtype=float) * period
    if duration - t[-1] > 1e-9 * max(1.0, duration):
        t = np.append(t, duration)
    else:
        t[-1] = duration
    return t


def torque_bounds(problem: PlanProblem, z: FloatArray) -> FloatArray:
    """The largest |T| [N m] each motor may hold at states ``z`` (K, >= 5), shape (K, 2):
    the torque limit, and where a power limit P is given also P / |omega_m| (the power row
    |T omega_m| <= P of :class:`planners.constraints.MotorPower` solved for the torque)."""
    lim = problem.limits
    out = np.full((z.shape[0], 2), float(lim.motor_torque))
    if lim.motor_power is not None:
        robot = problem.robot
        wm = np.column_stack(
            motor_speeds(z[:, 3], z[:, 4], robot.gear_ratio, robot.wheel_radius, robot.half_track)
        )
        with np.errstate(divide="ignore"):
            out = np.minimum(out, float(lim.motor_power) / np.abs(wm))
    return out


@cache
def _gauss_legendre(n: int) -> tuple[FloatArray, FloatArray]:
    """Nodes and weights (n,) of n-point Gauss-Legendre quadrature on [-1, 1] (numpy's
    ``leggauss`` solves an eigenproblem each call: 0.25 ms)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def torque_samples(
    problem: PlanProblem, sol: Solution, t: FloatArray, z: FloatArray | None = None
) -> FloatArray:
    """Motor torque references (K, 2) on the grid ``t``: eq. (15) on the polynomials,
    projected onto linear interpolation within the torque limits (:mod:`planners.references`):
    the torque limit, and the power limit at the states ``z`` (K, 7) of the samples
    (:func:`torque_bounds`; evaluated here when not given).

    The projection's loads integral T phi_i dt are taken piece by piece between the union of
    the output samples and the mesh points (where T is smooth), by Gauss-Legendre
    quadrature of REFERENCE_GAUSS_POINTS nodes (exact to degree 2 x 2 - 1 = 3; three nodes
    re-simulated the same to 3 micrometres on the suite). With a start state
    (:attr:`PlanProblem.start`) the first sample is its torques."""
    breaks = np.union1d(t, np.concatenate([sol.t_start, [sol.duration]]))
    breaks = breaks[(breaks >= t[0]) & (breaks <= t[-1])]
    x, wx = _gauss_legendre(REFERENCE_GAUSS_POINTS)
    a, L = breaks[:-1], np.diff(breaks)
    tq = (a[:, None] + L[:, None] * (x[None, :] + 1.0) / 2.0).ravel()
    wq = (L[:, None] * wx[None, :] / 2.0).ravel()
    zq, zdotq = sampled(problem, sol, tq)
    loads = quadrature_loads(t, tq, wq, reference_torques(problem, zq, zdotq))
    if problem.limits.motor_power is not None and z is None:
        z = sampled(problem, sol, t)[0]
    bound = (
        torque_bounds(problem, z)
        if z is not None
        else np.full((t.size, 2), float(problem.limits.motor_torque))
    )
    out = np.column_stack([bounded_projection(t, loads[:, c], bound[:, c]) for c in range(2)])
    z0 = problem.start_vector()
    if z0 is not None:
        # a moving start: the references begin at the torques the motors hold now (the
        # projection's first sample differs from them by the collocation error at t = 0)
        out[0] = z0[5:7]
    return out


def drift_contributions(problem: PlanProblem, sol: Solution) -> FloatArray:
    """Each interval's estimated contribution [m] to the open-loop drift at the goal, (N,).

    Interval j is integrated exactly (CVODES) from its collocated start state with its
    linear torque; the local error e_j = (exact - collocated) end state gives

        d_j = |e_xy| + |e_psi| s_rem + |e_V| t_rem,

    with s_rem and t_rem the path length and time still to go: a heading error turns into
    a lateral error proportional to the distance left, a speed error into an along-track
    error proportional to the time left.
    """
    Z, h = sol.Z, sol.h
    starts, ends = Z[0:-1:3], Z[3::3]
    exact = interval_end_states(problem.robot, starts[:, :5], starts[:, 5:7], ends[:, 5:7], h)
    err = exact - ends[:, :5]
    t_end = sol.t_start + h
    pts = Z[3::3, 0:2]
    seg_len = np.linalg.norm(np.diff(np.vstack([Z[:1, 0:2], pts]), axis=0), axis=1)
    s_rem = np.sum(seg_len) - np.cumsum(seg_len)
    t_rem = sol.duration - t_end
    d: FloatArray = (
        np.linalg.norm(err[:, 0:2], axis=1) + np.abs(err[:, 2]) * s_rem + np.abs(err[:, 3]) * t_rem
    )
    return d


def inconsistent_segments(
    problem: PlanProblem, sol: Solution, grid: SampleGrid | None = None
) -> set[int]:
    """Segments where the output samples disagree with the plan's own kinematics.

    On the output grid (``problem.sample_period``), the positions are compared with the
    integral of the plan's V (cos psi, sin psi) over every window of CONSISTENCY_WINDOW
    seconds (:func:`model.kinematics.window_inconsistency`). Collocation enforces the
    kinematics only at the collocation points; between them the polynomials may drift apart
    by more than a tracking controller can hide. The segments overlapping a window whose
    disagreement exceeds CONSISTENCY_TOLERANCE are returned (``grid``: the output grid
    already evaluated, :class:`SampleGrid`).
    """
    grid = grid or SampleGrid.of(problem, sol)
    t, z = grid.t, grid.z
    if t.size < 3:
        return set()
    starts, d = window_inconsistency(t, z[:, 0], z[:, 1], z[:, 2], z[:, 3], CONSISTENCY_WINDOW)
    over = starts[d > CONSISTENCY_TOLERANCE]
    if over.size == 0:
        return set()
    wpt = np.asarray(sol.waypoint_times, dtype=float)
    n_seg = sol.layout.n_segments
    first = np.clip(np.searchsorted(wpt, over, side="right") - 1, 0, n_seg - 1)
    last = np.clip(np.searchsorted(wpt, over + CONSISTENCY_WINDOW, side="right") - 1, 0, n_seg - 1)
    return {int(k) for a, b in zip(first, last, strict=True) for k in range(a, b + 1)}


def path_length(problem: PlanProblem) -> float:
    """Sum of the chord lengths between consecutive waypoints [m]."""
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def drift_tolerance(problem: PlanProblem) -> float:
    """DRIFT_TOLERANCE [m], scaled up for routes longer than DRIFT_LENGTH_SCALE."""
    return DRIFT_TOLERANCE * max(1.0, path_length(problem) / DRIFT_LENGTH_SCALE)


def open_loop_drift(problem: PlanProblem, sol: Solution) -> float:
    """Largest distance [m] at the waypoints between the plan and the robot of eq. (9) driven
    open loop from the plan's start state by the plan's own torques (linear on each mesh
    interval): the discretisation error that an open-loop run of the plan accumulates
    (fixed-step RK4 of :func:`model.direct.simulate_fixed_step`, steps <= DRIFT_MAX_STEP)."""
    t_mesh = np.concatenate([[0.0], np.cumsum(sol.h)])
    T_mesh = sol.Z[::3, 5:7]
    wpt = np.clip(sol.waypoint_times, 0.0, t_mesh[-1])
    sim = simulate_fixed_step(
        problem.robot, sol.Z[0, :5], t_mesh, T_mesh, t_out=wpt, max_step=DRIFT_MAX_STEP
    )
    planned = sol.Z[sol.layout.boundary_points(), 0:2]
    return float(np.max(np.linalg.norm(sim.states[:, 0:2] - planned, axis=1)))

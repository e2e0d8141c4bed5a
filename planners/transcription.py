"""Direct collocation transcription of the multi-phase planning problem, cached by structure.

Phases: one per waypoint segment k = 0..S-1 with its own free duration tau_k, split into
N_k mesh intervals. The interval lengths h_j are decision variables (a moving mesh), so the
solver can put mesh points where the torques switch; tau_k = sum of its h_j, and each h_j is
kept within [H_MIN_FRACTION, H_MAX_FRACTION] x phi_j tau_k by linear rows, phi_j a nominal
mesh graded towards the segment ends (:meth:`Layout.nominal_fractions`). Each interval
carries the LGR degree-3 collocation of :mod:`planners.collocation` for

    sdot = f(s, T, p),   s = (x, y, psi, V, omega),

with f the corrected eq. (9) of :mod:`model.dynamics` (motor-side torques T = (T_L, T_R)).
The torques are linear on each interval, T(t_j + tau h_j) = (1 - tau) T_j + tau T_j+1, so
they are decision variables at the mesh points only and their values at the Radau points
are those interpolants; the torque rate u_j = (T_j+1 - T_j) / h_j is constant per interval
and |u_j| <= R is imposed as the linear rows

    (T_j+1 - T_j) / u_scale - (R / u_scale) h_j <= 0,
    (T_j+1 - T_j) / u_scale + (R / u_scale) h_j >= 0,

so |T| <= T_max at the mesh points and |dT/dt| <= R hold at every instant. (Equivalent to
torques as collocated states with piecewise-constant rates as controls, with 6 fewer
variables and defects per interval.) States are shared at interval and phase boundaries
(continuity is structural).

Decision vector ``w = (vec S [5 x P], vec T [2 x (N + 1)], h [N], tau [S])`` with
P = 1 + 3 N points; the segment durations tau are explicit variables tied by one row each
to their h_j, which keeps the mesh rows and the mesh term sparse.
Parameter vector ``q = (robot p [NP], waypoints [2 (S+1)], T_scale, w_time, w_energy,
w_reg, u_scale, R, w_mesh, tau_ref [S])``.

Objective:  w_time sum tau_k + w_energy int (T_L^2 + T_R^2) / T_scale^2 dt
            + w_reg int (u_L^2 + u_R^2) / u_scale^2 dt   (exact: Radau quadrature, and
                                                          h u^2 = (T_j+1 - T_j)^2 / h)
            + w_mesh mean_j ((h_j - phi_j tau_k) / (phi_j tau_ref,k))^2.

The mesh term is a convex quadratic in (h, tau) (tau_ref,k, a reference duration of segment
k, is a parameter, see :func:`planners.bounds.nlp_parameters`). It makes the mesh unique
where the solution does not care where its points are and, being convex, it gives IPOPT
positive curvature along the mesh directions that the bilinear terms h_j f(z) of the defects
lack: the cached solves of the scenario suite take 13-22 iterations, against 32-99 with
the earlier non-convex 1e-2 mean_j (h_j / (phi_j tau_k) - 1)^2 (``bench/README.md``). Its price is a
bias: the mesh moves less than it would for free, worth 0.05-0.25 % of the duration; the
refinement's gain estimate (:func:`planners.mesh.mesh_limited_segments`) counts its pull.

Constraints g, in order: collocation defects (5 x 3 per interval, = 0); per point the
active general limit rows (those of :data:`planners.constraints.G_ROWS` whose limit is given)
and, with a corridor, the two corridor offsets of its segment; the same rows at every
interval's midpoint (tau = 1/2, where a product such as T omega_m of a linear T and a cubic
omega_m is least watched by the points); the mesh-ratio rows (2 per interval); the
torque-rate rows (4 per interval); tau_k - sum h_j = 0 (one per segment); the total
duration sum tau_k.
Waypoint positions, headings, stops and the simple limits are bounds on w, and every
limit's magnitude is a bound, so one built NLP serves every request with the same
per-segment interval counts and the same set of active limit families: only bounds and q
change.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from threading import Lock
from typing import Any

import casadi as ca
import numpy as np

from model.dynamics import NP, functions
from planners.collocation import (
    DEGREE,
    derivative_matrix,
    interpolation_matrix,
    quadrature_weights,
    radau_points,
)
from planners.constraints import G_ROWS, NZ, corridor_offsets, limit_function

NU = 2  #: torques per point (T_L, T_R)
NS = NZ - NU  #: vehicle states per point (x, y, psi, V, omega)
N_QEXTRA = 7  # T_scale, w_time, w_energy, w_reg, u_scale, rate, w_mesh
ROWS_PER_POINT = len(G_ROWS) + 2
CACHE_SIZE = 32
HINTS_SIZE = 256
H_MIN_FRACTION = 0.5
H_MAX_FRACTION = 2.0
#: depth of the nominal mesh grading towards both ends of a segment (see
#: :meth:`Layout.nominal_fractions`), where torques ramp at starts, stops and corners
GRADING = 0.6
#: largest weight w_mesh [s] of the convex mesh term of the objective (see the module
#: docstring; the weight of one request comes from :func:`planners.bounds.mesh_weight`)
MESH_WEIGHT = 1.0
#: smallest weight, for torques that may jump (no effective rate limit)
MESH_WEIGHT_MIN = 0.1
#: the wall-clock deadline is checked every this many IPOPT iterations (a Python callback
#: on every iteration cost 5 % of a cached docking solve; 5 iterations are 10-100 ms)
DEADLINE_CHECK_EVERY = 5
#: optional constraint families that add rows to g when present
FAMILIES: tuple[str, ...] = ("motor_speed", "motor_power", "lateral_acceleration", "corridor")
FAMILY_ROWS: dict[str, tuple[int, ...]] = {
    "motor_speed": (4, 5),
    "motor_power": (6, 7),
    "lateral_acceleration": (8,),
}


@dataclass
class Layout:
    """Index bookkeeping of one structure (mesh ``intervals`` per segment, active families)."""

    intervals: tuple[int, ...]
    families: tuple[str, ...] = ()

    @property
    def key(self) -> tuple[tuple[int, ...], tuple[str, ...]]:
        return self.intervals, self.families

    @property
    def rows_per_point(self) -> int:
        n = sum(len(FAMILY_ROWS[f]) for f in self.families if f in FAMILY_ROWS)
        return n + (2 if "corridor" in self.families else 0)

    @property
    def n_segments(self) -> int:
        return len(self.intervals)

    @property
    def n_intervals(self) -> int:
        return sum(self.intervals)

    @property
    def n_points(self) -> int:
        return 1 + DEGREE * self.n_intervals

    @property
    def n_w(self) -> int:
        return NS * self.n_points + NU * (self.n_intervals + 1) + self.n_intervals + self.n_segments

    @property
    def n_q(self) -> int:
        return NP + 2 * (self.n_segments + 1) + N_QEXTRA + self.n_segments

    def mesh_parameters(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """(w_mesh [s], tau_ref [S] [s]) of the mesh term from a parameter vector."""
        q = np.asarray(q, dtype=float).reshape(-1)
        s = NP + 2 * (self.n_segments + 1) + N_QEXTRA
        return float(q[s - 1]), q[s : s + self.n_segments].copy()

    @property
    def n_defects(self) -> int:
        return NS * DEGREE * self.n_intervals

    def nominal_fractions(self) -> np.ndarray:
        """phi_j, the nominal share of its segment's duration of each interval, shape (N,).

        phi_j proportional to 1 - GRADING cos(2 pi (j + 1/2) / N_k) within each segment
        (summing to one there): intervals near a segment's ends are (1 - GRADING) / (1 +
        GRADING) times those in its middle. The solver moves each h_j within
        [H_MIN_FRACTION, H_MAX_FRACTION] x phi_j tau_k.
        """
        parts = []
        for nk in self.intervals:
            j = np.arange(nk)
            raw = 1.0 - GRADING * np.cos(2 * np.pi * (j + 0.5) / nk) if nk > 2 else np.ones(nk)
            parts.append(raw / raw.sum())
        return np.concatenate(parts)

    def segment_of_interval(self) -> np.ndarray:
        """Segment index of each interval, shape (N,)."""
        return np.repeat(np.arange(self.n_segments), self.intervals)

    def segment_of_point(self) -> np.ndarray:
        """Segment index of each point, shape (P,) (a boundary point counts to the earlier)."""
        seg = self.segment_of_interval()
        return np.concatenate([[0], np.repeat(seg, DEGREE)])

    def boundary_points(self) -> np.ndarray:
        """Point index of each waypoint, shape (S + 1,)."""
        return np.concatenate([[0], DEGREE * np.cumsum(self.intervals)])

    def mesh_row_slice(self) -> slice:
        """Rows of g holding the mesh-ratio rows, 2 per interval (minimum row first)."""
        s = self.n_defects + self.rows_per_point * (self.n_points + self.n_intervals)
        return slice(s, s + 2 * self.n_intervals)

    def rate_row_slice(self) -> slice:
        """Rows of g holding the torque-rate rows, 4 per interval (see the module docstring)."""
        s = self.mesh_row_slice().stop
        return slice(s, s + 2 * NU * self.n_intervals)

    # slices into w
    def s_slice(self) -> slice:
        """The states (x, y, psi, V, omega) at every point, 5 x P."""
        return slice(0, NS * self.n_points)

    def torque_slice(self) -> slice:
        """The torques (T_L, T_R) at the mesh points, 2 x (N + 1)."""
        s = NS * self.n_points
        return slice(s, s + NU * (self.n_intervals + 1))

    def h_slice(self) -> slice:
        s = self.torque_slice().stop
        return slice(s, s + self.n_intervals)

    def tau_slice(self) -> slice:
        s = self.h_slice().stop
        return slice(s, s + self.n_segments)

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Z [P, 7], U [N, 2], h [N]) from a decision vector: the full collocation state at
        every point (torques linear on each interval) and the torque rate of each interval."""
        w = np.asarray(w, dtype=float).reshape(-1)
        N = self.n_intervals
        states = w[self.s_slice()].reshape(self.n_points, NS)
        TM = w[self.torque_slice()].reshape(N + 1, NU)
        h = w[self.h_slice()].copy()
        c = radau_points()
        inner = TM[:-1, None, :] * (1.0 - c[None, 1:, None]) + TM[1:, None, :] * c[None, 1:, None]
        T = np.concatenate([TM[:1], inner.reshape(DEGREE * N, NU)])
        U = (TM[1:] - TM[:-1]) / h[:, None]
        return np.column_stack([states, T]), U, h

    def pack(self, Z: np.ndarray, h: np.ndarray, tau: np.ndarray | None = None) -> np.ndarray:
        """Decision vector from Z [P, 7] (its torques are taken at the mesh points) and h
        [N]; ``tau`` defaults to the per-segment sums of ``h``."""
        if tau is None:
            tau = np.bincount(self.segment_of_interval(), weights=h, minlength=self.n_segments)
        Z = np.asarray(Z, dtype=float)
        TM = Z[::DEGREE, NS:NZ]
        return np.concatenate([np.ravel(Z[:, :NS]), np.ravel(TM), np.ravel(h), np.ravel(tau)])


@dataclass
class Transcription:
    """A built NLP solver for one structure, plus its layout and build time."""

    layout: Layout
    solver: ca.Function
    build_seconds: float
    solves: int = 0
    deadline: list[float] = field(default_factory=lambda: [float("inf")])


class _DeadlineCallback(ca.Callback):
    """IPOPT iteration callback that asks IPOPT to stop once a wall-clock deadline passes."""

    def __init__(self, name: str, n_w: int, n_g: int, n_q: int, deadline: list[float]) -> None:
        ca.Callback.__init__(self)
        self._sizes = {"x": n_w, "f": 1, "g": n_g, "lam_x": n_w, "lam_g": n_g, "lam_p": n_q}
        self._deadline = deadline
        self.construct(name, {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        n = ca.nlpsol_out(i)
        return (
            ca.Sparsity.dense(self._sizes.get(n, 0), 1) if n in self._sizes else ca.Sparsity(0, 0)
        )

    def eval(self, arg: Sequence[ca.DM]) -> list[ca.DM]:
        return [ca.DM(1 if time.perf_counter() > self._deadline[0] else 0)]


def _build_expressions(layout: Layout) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """(w, q, f, g) SX expressions of the NLP for ``layout``."""
    S, N, P = layout.n_segments, layout.n_intervals, layout.n_points
    w = ca.SX.sym("w", layout.n_w)
    q = ca.SX.sym("q", layout.n_q)
    St = ca.reshape(w[layout.s_slice()], NS, P)
    TM = ca.reshape(w[layout.torque_slice()], NU, N + 1)
    hv = w[layout.h_slice()]
    tv = w[layout.tau_slice()]
    p = q[:NP]
    wp = ca.reshape(q[NP : NP + 2 * (S + 1)], 2, S + 1)
    extra = NP + 2 * (S + 1)
    T_scale, w_time, w_energy, w_reg, u_scale, rate, w_mesh = (
        q[extra + i] for i in range(N_QEXTRA)
    )
    tau_ref = q[extra + N_QEXTRA :]

    f_motor = functions()["f_motor"]
    limits = limit_function()
    D = derivative_matrix()
    B = quadrature_weights()

    c = radau_points()
    # the torques are linear on each interval: T(tau) = (1 - tau) T_j + tau T_j+1
    cols = [ca.vertcat(St[:, 0], TM[:, 0])]
    for j in range(N):
        for r in range(1, DEGREE + 1):
            T_r = (1.0 - c[r]) * TM[:, j] + c[r] * TM[:, j + 1]
            cols.append(ca.vertcat(St[:, DEGREE * j + r], T_r))
    Z = ca.horzcat(*cols)  # (7, P), the full collocation state at every point

    # one interval's defects and quadratures as a Function, inlined per interval
    si = ca.SX.sym("si", NS, DEGREE + 1)
    t0 = ca.SX.sym("t0", NU)
    t1 = ca.SX.sym("t1", NU)
    hi = ca.SX.sym("hi")
    pi = ca.SX.sym("pi", NP)
    defects = []
    energy: ca.SX = ca.SX(0)
    for i in range(1, DEGREE + 1):
        T_i = (1.0 - c[i]) * t0 + c[i] * t1
        poly_d = sum(D[i, r] * si[:, r] for r in range(DEGREE + 1))
        defects.append(poly_d - hi * f_motor(si[:, i], T_i, pi))
        energy += B[i - 1] * hi * ca.sumsqr(T_i)
    interval = ca.Function(
        "interval",
        [si, t0, t1, hi, pi],
        [ca.vertcat(*defects), energy, ca.sumsqr(t1 - t0) / hi],
    )

    seg_of_int = layout.segment_of_interval()
    seg_of_pt = layout.segment_of_point()
    g_def = []
    g_rate = []
    energy_total: ca.SX = ca.SX(0)
    reg_total: ca.SX = ca.SX(0)
    for j in range(N):
        s_j = St[:, DEGREE * j : DEGREE * j + DEGREE + 1]
        dj, ej, rj = interval(s_j, TM[:, j], TM[:, j + 1], hv[j], p)
        g_def.append(dj)
        energy_total += ej
        reg_total += rj
        # |T_j+1 - T_j| <= R h_j as two linear rows per torque, scaled by u_scale
        dT = (TM[:, j + 1] - TM[:, j]) / u_scale
        g_rate.append(ca.vertcat(dT - rate / u_scale * hv[j], dT + rate / u_scale * hv[j]))
    rows = [r for fam in layout.families for r in FAMILY_ROWS.get(fam, ())]
    g_path = []
    for i in range(P):
        k = int(seg_of_pt[i])
        if rows:
            lv = limits(Z[:, i], p)
            g_path.append(ca.vertcat(*[lv[r] for r in rows]))
        if "corridor" in layout.families:
            g_path.append(corridor_offsets(Z[:, i], wp[:, k], wp[:, k + 1]))
    # the same rows at every interval's midpoint (tau = 1/2 of the state polynomial)
    mid = interpolation_matrix(np.array([0.5]))[0]
    for j in range(N):
        k = int(seg_of_int[j])
        zm = sum(mid[r] * Z[:, DEGREE * j + r] for r in range(DEGREE + 1))
        if rows:
            lv = limits(zm, p)
            g_path.append(ca.vertcat(*[lv[r] for r in rows]))
        if "corridor" in layout.families:
            g_path.append(corridor_offsets(zm, wp[:, k], wp[:, k + 1]))
    # mesh-ratio rows: h_j - H_MIN phi_j tau_k >= 0 and h_j - H_MAX phi_j tau_k <= 0
    g_mesh = []
    mesh_pen: ca.SX = ca.SX(0)
    starts = np.concatenate([[0], np.cumsum(layout.intervals)])
    phi = layout.nominal_fractions()
    g_tau = [tv[k] - ca.sum1(hv[int(starts[k]) : int(starts[k + 1])]) for k in range(S)]
    for j in range(N):
        k = int(seg_of_int[j])
        tau_k = tv[k]
        g_mesh.append(
            ca.vertcat(
                hv[j] - H_MIN_FRACTION * phi[j] * tau_k, hv[j] - H_MAX_FRACTION * phi[j] * tau_k
            )
        )
        mesh_pen += ((hv[j] - phi[j] * tau_k) / (phi[j] * tau_ref[k])) ** 2
    f = (
        w_time * ca.sum1(tv)
        + w_energy * energy_total / T_scale**2
        + w_reg * reg_total / u_scale**2
        + w_mesh * mesh_pen / N
    )
    g = ca.vertcat(*g_def, *g_path, *g_mesh, *g_rate, *g_tau, ca.sum1(tv))
    return w, q, f, g


IPOPT_OPTIONS: dict[str, Any] = {
    "tol": 1e-6,
    "acceptable_tol": 1e-4,
    "acceptable_iter": 5,
    "max_iter": 3000,
    "linear_solver": "mumps",
    # monotone barrier from mu = 1e-3 (the initial guess is a feasible-looking time scaling,
    # not an arbitrary point): the adaptive rule's quality-function search cost more per
    # iteration than it saved, and mu_init 0.1 / 0.01 took 7 / 3 % more iterations on the
    # scenario suite
    "mu_strategy": "monotone",
    "mu_init": 1e-3,
    # keep fixed variables (waypoint positions, start state) in the problem with their
    # bounds relaxed by bound_relax_factor (1e-8) instead of removing them: 8-37 % fewer
    # iterations on square-4m and long-route-30 (bench/README.md)
    "fixed_variable_treatment": "relax_bounds",
    # MUMPS's QAMD ordering: 10-40 % less time per factorisation than its automatic choice
    # on these KKT systems (bench/README.md)
    "mumps_pivot_order": 6,
    "print_level": 0,
    "sb": "yes",
    "max_wall_time": 600.0,
}


def build(layout: Layout) -> Transcription:
    """Build the IPOPT solver for ``layout`` (expanded SX, exact Hessian)."""
    t0 = time.perf_counter()
    w, q, f, g = _build_expressions(layout)
    deadline = [float("inf")]
    cb = _DeadlineCallback(
        f"deadline_{id(layout)}", layout.n_w, int(g.numel()), layout.n_q, deadline
    )
    opts: dict[str, Any] = {
        "ipopt": dict(IPOPT_OPTIONS),
        "print_time": False,
        "error_on_fail": False,
        "iteration_callback": cb,
        "iteration_callback_step": DEADLINE_CHECK_EVERY,
        "iteration_callback_ignore_errors": False,
    }
    solver = ca.nlpsol("planner", "ipopt", {"x": w, "p": q, "f": f, "g": g}, opts)
    tr = Transcription(layout, solver, time.perf_counter() - t0, deadline=deadline)
    tr._callback = cb  # type: ignore[attr-defined]  # keep the callback alive
    return tr


class TranscriptionCache:
    """LRU cache of built solvers keyed by :attr:`Layout.key` (thread-safe)."""

    def __init__(self, size: int = CACHE_SIZE) -> None:
        self._size = size
        self._items: OrderedDict[tuple[tuple[int, ...], tuple[str, ...]], Transcription] = (
            OrderedDict()
        )
        self._lock = Lock()
        self.builds = 0
        #: refined mesh of a request (keyed by the problem's JSON): the same request again
        #: starts there and does not pay the refinement solves a second time
        self._hints: OrderedDict[str, tuple[int, ...]] = OrderedDict()

    def get(self, layout: Layout) -> tuple[Transcription, bool]:
        """(transcription, was_cached) for ``layout``."""
        key = layout.key
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key], True
        tr = build(layout)
        with self._lock:
            self.builds += 1
            self._items[key] = tr
            while len(self._items) > self._size:
                self._items.popitem(last=False)
        return tr, False

    def mesh_hint(self, key: str) -> tuple[int, ...] | None:
        """The refined mesh remembered for ``key``, if any."""
        with self._lock:
            return self._hints.get(key)

    def remember_mesh(self, key: str, intervals: tuple[int, ...]) -> None:
        """Remember the refined mesh of a request (bounded LRU of HINTS_SIZE entries)."""
        with self._lock:
            self._hints[key] = intervals
            self._hints.move_to_end(key)
            while len(self._hints) > HINTS_SIZE:
                self._hints.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self._hints.clear()


DEFAULT_CACHE = TranscriptionCache()

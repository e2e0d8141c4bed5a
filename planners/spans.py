"""One NLP solve over a span of consecutive segments, with its boundary conditions and checks.

The planner (:mod:`planners.solve`) builds a plan from spans: the whole route at once, or
windows of a long route one after the other, and local repairs of a few segments. A span
covers waypoints ``first .. last`` of the route. It starts at the route's start at rest or
in a given state (x, y, psi, V, omega, T_L, T_R) at its first waypoint, and ends at the goal
at rest, at a stop (V = omega = 0, torques free) or in a given state at its last waypoint;
its duration is free (minimum time) or given (a fixed-duration request, or a repair of a part
of one). Every span is the same cached NLP of :mod:`planners.transcription`, so a span costs
what its intervals cost, whatever the route around it. A span whose corridor lanes run along
a grid turned by theta (:func:`planners.constraints.lane_grid_angle`) is solved in the
grid's frame, where the lanes run along the axes and the corridor is a box
(:class:`planners.constraints.BoxCorridor`), and its solution turned back.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from model.dynamics import FloatArray
from planners.bounds import guess_energy, initial_decision, nlp_bounds, nlp_parameters
from planners.checks import SampleGrid, dense_check, inconsistent_segments
from planners.constraints import NZ, lane_grid_angle
from planners.guess import PathGuess
from planners.mesh import active_families, fit_to_bucket, interval_need, mesh_gains
from planners.problem import PlanProblem
from planners.result import PlanStatus
from planners.sampling import Solution
from planners.transcription import Layout, Transcription, TranscriptionCache, WarmStart

_STATUS = {
    "Solve_Succeeded": PlanStatus.optimal,
    "Solved_To_Acceptable_Level": PlanStatus.acceptable,
    "Infeasible_Problem_Detected": PlanStatus.infeasible,
    "Maximum_Iterations_Exceeded": PlanStatus.iteration_limit,
    "Maximum_WallTime_Exceeded": PlanStatus.time_limit,
    "Maximum_CpuTime_Exceeded": PlanStatus.time_limit,
}

#: an end condition: "goal" (at rest), "stop" (V = omega = 0, torques free) or a state (7,)
End = FloatArray | str


@dataclass
class Run:
    """One IPOPT call: status, IPOPT's own status, the decision vector, its objective,
    iterations and wall time [s], and the constraint multipliers."""

    status: PlanStatus
    return_status: str
    w: FloatArray
    f: float
    iterations: int
    seconds: float
    lam_g: FloatArray | None = None
    lam_x: FloatArray | None = None


@dataclass
class Counters:
    """What the solves of one plan cost: solves, IPOPT iterations and seconds, build
    seconds, and whether every structure came from the cache."""

    solves: int = 0
    iterations: int = 0
    solve_seconds: float = 0.0
    build_seconds: float = 0.0
    cached: bool = True

    def add(self, run: Run, build_seconds: float, cached: bool) -> None:
        self.solves += 1
        self.iterations += run.iterations
        self.solve_seconds += run.seconds
        self.build_seconds += build_seconds
        self.cached &= cached

    def merge(self, other: Counters) -> None:
        """Add what ``other`` counted (the solves of a helper process)."""
        self.solves += other.solves
        self.iterations += other.iterations
        self.solve_seconds += other.solve_seconds
        self.build_seconds += other.build_seconds
        self.cached &= other.cached


@dataclass
class Span:
    """A span of the route: waypoints ``first .. last``, its boundary conditions, its mesh
    (intervals per segment) and, for fixed-duration plans, its duration [s]."""

    first: int
    last: int
    intervals: tuple[int, ...]
    start: FloatArray | None = None  #: None: the route's start at rest
    end: End = "goal"
    duration: float | None = None
    #: add intervals to reach one of a few totals (:func:`planners.mesh.fit_to_bucket`)
    fit: bool = True
    #: the factor per segment of the span (last - first,) on the bounds of a family with
    #: path rows, by family name (``tighten`` of :func:`planners.bounds.nlp_bounds`)
    tighten: dict[str, FloatArray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.intervals) != self.last - self.first:
            raise ValueError("a span needs one interval count per segment")


@dataclass
class SpanOutcome:
    """A span solved: the run, its solution (None unless the run converged) and the mesh
    gain predicted per segment (:func:`planners.mesh.mesh_gains`); with ``problem`` (the
    span's own, :func:`subproblem`) also, evaluated when first read, the dense limit ratios
    and the span's segments (0-based within the span) failing a required check. Only an
    optional refinement reads them (:func:`planners.solve._repair`); every other solve's
    plan is checked whole once it is assembled, so a span's own checks would be work done
    twice (3 ms of a 10-waypoint route's 0.1 s)."""

    span: Span
    run: Run
    sol: Solution | None
    gains: FloatArray = field(default_factory=lambda: np.zeros(0))
    problem: PlanProblem | None = None

    @property
    def ok(self) -> bool:
        return self.run.status.ok and self.sol is not None

    @cached_property
    def _checked(self) -> tuple[dict[str, float], set[int]]:
        if self.sol is None or self.problem is None:
            return {}, set()
        grid = SampleGrid.of(self.problem, self.sol)
        dense, bad = dense_check(self.problem, self.sol, grid)
        return dense, bad | inconsistent_segments(self.problem, self.sol, grid)

    @property
    def dense(self) -> dict[str, float]:
        """Dense limit ratios of the span's plan (:func:`planners.checks.dense_check`)."""
        return self._checked[0]

    @property
    def bad(self) -> set[int]:
        """The span's segments failing the dense limits or the kinematic consistency."""
        return self._checked[1]


def subproblem(problem: PlanProblem, first: int, last: int) -> PlanProblem:
    """``problem`` restricted to waypoints ``first .. last`` (:meth:`PlanProblem.restricted`)."""
    return problem.restricted(first, last)


def _solve_once(
    tr: Transcription, w0: FloatArray, lbw: FloatArray, ubw: FloatArray,
    lbg: FloatArray, ubg: FloatArray, q: FloatArray, deadline: float,
    warm: WarmStart | None = None, max_iterations: int | None = None,
) -> Run:  # fmt: skip
    tr.deadline[0] = deadline
    tr.deadline[1] = float("inf") if max_iterations is None else float(max_iterations)
    tr.deadline[2] = 0.0
    t0 = time.perf_counter()
    if warm is None:
        res = tr.solver(x0=w0, p=q, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
    else:
        res = tr.solver(
            x0=warm.w, lam_x0=warm.lam_x, lam_g0=warm.lam_g,
            p=q, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg,
        )  # fmt: skip
    seconds = time.perf_counter() - t0
    tr.solves += 1
    stats = tr.solver.stats()
    rs = str(stats.get("return_status", "unknown"))
    status = _STATUS.get(rs, PlanStatus.solver_failure)
    if rs == "User_Requested_Stop":
        # the callback stopped it: the deadline, or else this solve's iteration cap
        past = time.perf_counter() > deadline
        status = PlanStatus.time_limit if past else PlanStatus.iteration_limit
    w = np.asarray(res["x"], dtype=float).ravel()
    if status.ok and not np.all(np.isfinite(w)):
        status = PlanStatus.solver_failure
    lam_g = np.asarray(res["lam_g"], dtype=float).ravel()
    lam_x = np.asarray(res["lam_x"], dtype=float).ravel()
    iters = int(stats.get("iter_count", 0))
    return Run(status, rs, w, float(res["f"]), iters, seconds, lam_g, lam_x)


def solve_span(
    problem: PlanProblem,
    guess: PathGuess,
    span: Span,
    *,
    w_time: float,
    w_energy: float,
    deadline: float,
    cache: TranscriptionCache,
    counters: Counters,
    tau_ref: FloatArray | None = None,
    energy_ref: float | None = None,
    use_corridor: bool = True,
    torque_scale: float = 1.0,
    check: bool = True,
    warm: WarmStart | None = None,
    max_iterations: int | None = None,
) -> SpanOutcome:
    """Solve ``span`` of ``problem`` from ``guess`` (the span's own, its clock at 0).

    ``tau_ref`` (segment durations scaling the mesh term) and ``energy_ref`` default to the
    guess's own. With ``check`` the mesh gains are estimated and the outcome can give the
    dense limit check and the kinematic consistency check of the span's plan
    (:mod:`planners.checks`; evaluated when read, :class:`SpanOutcome`). ``warm``:
    start from this converged point of the same NLP (a repeat) instead of the guess.
    ``max_iterations``: stop IPOPT after about this many iterations (a multiple of
    :data:`planners.transcription.DEADLINE_CHECK_EVERY`; status ``iteration_limit``).
    """
    sub = subproblem(problem, span.first, span.last)
    fixed = span.duration is not None or problem.duration is not None
    use_duration = fixed and w_time == 0.0
    # lanes along a grid turned by theta: the NLP is solved in the grid's frame, where they
    # run along the axes (BoxCorridor); its points are turned back into the problem's
    theta = lane_grid_angle(sub) if use_corridor else None
    turn = -theta if theta else 0.0
    nlp = sub.turned(turn) if turn else sub
    families = active_families(nlp, use_corridor=use_corridor)
    intervals = fit_to_bucket(span.intervals, interval_need(sub)) if span.fit else span.intervals
    layout = Layout(intervals, (*families, "duration") if use_duration else families)
    if warm is not None and warm.key != layout.key:
        warm = None
    tr, cached = cache.get(layout, warm=warm is not None)
    if tau_ref is None:
        tau_ref = np.diff(guess.waypoint_times)
    if energy_ref is None:
        energy_ref = guess_energy(sub, guess)
    q = nlp_parameters(nlp, layout, w_time, w_energy, tau_ref, energy_ref)
    psi_wp = np.interp(guess.waypoint_times, guess.t, guess.psi) + turn
    b = nlp_bounds(
        nlp,
        layout,
        psi_wp,
        use_duration=use_duration,
        use_corridor=use_corridor,
        torque_scale=torque_scale,
        start=None if span.start is None else turned_state(span.start, turn),
        end=span.end if isinstance(span.end, str) else turned_state(span.end, turn),
        duration=span.duration,
        tighten=span.tighten or None,
    )
    w0 = initial_decision(layout, guess)
    w0 = np.clip(turned_decision(layout, w0, turn) if turn else w0, b.lbw, b.ubw)
    run = _solve_once(tr, w0, b.lbw, b.ubw, b.lbg, b.ubg, q, deadline, warm, max_iterations)
    counters.add(run, 0.0 if cached else tr.build_seconds, cached)
    sol = None
    if run.status.ok:
        w = run.w
        if turn:
            w = turned_decision(layout, w, -turn)
            # the waypoints exactly where the problem puts them, not a rounding away
            at = layout.state_index[layout.boundary_points()]
            w[at[:, 0]] = [p.x for p in sub.waypoints]
            w[at[:, 1]] = [p.y for p in sub.waypoints]
        sol = Solution.from_w(layout, w)
    out = SpanOutcome(span, run, sol, problem=sub if check else None)
    if sol is not None and check and run.lam_g is not None:
        out.gains = mesh_gains(layout, run.lam_g, run.w, q, b.ubg)
    return out


def turned_state(z: FloatArray, angle: float) -> FloatArray:
    """States (x, y, psi, ...) turned by ``angle`` [rad] about the origin (as
    :meth:`PlanProblem.turned`): (x, y) rotated, psi + angle, the rest unchanged; ``z`` of
    shape (..., k), k >= 3 (a collocation state (7,), or every point's states (P, 5))."""
    out = np.array(z, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    x, y = out[..., 0].copy(), out[..., 1].copy()
    out[..., 0], out[..., 1] = c * x - s * y, s * x + c * y
    out[..., 2] += angle
    return out


def turned_decision(layout: Layout, w: FloatArray, angle: float) -> FloatArray:
    """The decision vector ``w`` (layout.n_w,) with every point's state turned by ``angle``
    [rad] (:func:`turned_state`); the torques, times and bookkeeping do not change."""
    out = np.array(w, dtype=float)
    si = layout.state_index
    full = si[:, 0] >= 0  # the points whose positions are variables
    out[si[full]] = turned_state(out[si[full]], angle)
    out[si[~full, 2]] += angle  # the others' positions follow their states (Layout.unpack)
    return out


def guess_from_solution(sol: Solution) -> PathGuess:
    """A guess sampled from a solution (four points per interval)."""
    t = sol.dense_times(4)
    z, _ = sol.evaluate(t)
    c = [z[:, i] for i in range(NZ)]
    return PathGuess(t, c[0], c[1], c[2], c[3], c[4], c[5], c[6], sol.waypoint_times)

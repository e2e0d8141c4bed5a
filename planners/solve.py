"""Plan a torque-bounded optimal trajectory through waypoints (the planner's entry point).

Steps:

1. **Guess and mesh.** The initial guess (:mod:`planners.guess`) and the intervals per
   segment (:func:`planners.mesh.mesh_intervals`).
2. **First plan.** A route whose mesh has at most ``WINDOW_INTERVALS`` intervals (or any
   fixed-duration request) is one NLP (:mod:`planners.spans`). A longer one is planned in
   windows one after the other (receding horizon): each window of about ``WINDOW_INTERVALS``
   intervals starts in the state its predecessor reached and ends at rest at its last
   waypoint (or at the goal); its first segments are kept, the last ``overlap`` segments
   (at least ``OVERLAP_SEGMENTS`` and ``OVERLAP_SECONDS`` of the guess, which covers the
   braking the stop at the window's end asks for) are planned again by the next window.
   Every window is feasible when its predecessor was (it may do what the predecessor
   planned: reach its stop and go on from rest), the work grows linearly with the route, and
   the kept part is the optimum wherever the stop at the window's end is beyond the horizon
   that decides it.
3. **Checks and local repairs.** The whole plan is checked: every limit on a dense grid
   between the mesh points, the kinematic consistency of its samples and its open-loop drift
   (:mod:`planners.checks`); segments that fail, and (optionally) those whose mesh holds the
   objective back (:func:`planners.mesh.mesh_gains`), get their intervals doubled and are
   planned again with one segment either side, from the plan's own state at the repaired
   span's first waypoint to its state at the last, so the rest of the plan stands. Up to
   ``MAX_REFINEMENTS`` rounds; an optional repair that does not pay is discarded, a long
   span is planned in overlapping pieces and a repair solve is capped in iterations. Then,
   where the power or the lateral acceleration (bounded at the path points only) still
   passes its limit between the points, one more round with its bounds tightened there
   (:func:`_tighten`).
4. **Result.** Sampling, torque references (eq. 15) and their open-loop re-simulation
   (:mod:`planners.output`).

Infeasible requests are diagnosed by solving the failing span again with one constraint
family relaxed at a time.
"""

from __future__ import annotations

import os
import time
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from model.direct import compiled_chains
from model.dynamics import FloatArray
from planners.checks import (
    DENSE_TOLERANCE,
    DenseCheck,
    SampleGrid,
    dense_limits,
    drift_contributions,
    drift_tolerance,
    inconsistent_segments,
    lane_excess,
)
from planners.constraints import CORRIDOR, SPEED
from planners.fallback import stop_and_turn
from planners.forked import Helper, can_fork, idle_cores
from planners.guess import PathGuess, initial_guess
from planners.heap import RESIDENT_BYTES, keep_heap
from planners.mesh import (
    MAX_INTERVALS,
    bucket,
    mesh_intervals,
    mesh_limited_segments,
    segments_holding_half,
    total_buckets,
)
from planners.output import PlanSamples, build_result, energy_value, sample_plan
from planners.problem import PlanProblem
from planners.result import Diagnosis, PlanResult, PlanStatus, SolverInfo
from planners.sampling import Solution
from planners.spans import (
    Counters,
    Span,
    SpanOutcome,
    guess_from_solution,
    solve_span,
    subproblem,
)
from planners.time_scaling import slowed_down
from planners.transcription import (
    DEFAULT_CACHE,
    MeshHint,
    TranscriptionCache,
    WarmStart,
    layout_family_sets,
    load_interval_functions,
    prebuild,
)

MAX_REFINEMENTS = 3
#: a repair's span is cut into pieces of at most this many intervals (after doubling),
#: planned one after the other, so that a repair costs what windows cost: linear in the
#: route (general route 711, 50 waypoints: one repair NLP of 494 intervals took 108
#: iterations at 57 ms; in pieces its whole plan took 8 s instead of 31; bench/README.md)
REPAIR_MAX_INTERVALS = 240
#: segments a piece of a cut repair reaches past its cut (:func:`_repair_spans`)
REPAIR_OVERLAP_SEGMENTS = 2
#: a repair's IPOPT solve stops after this many iterations (status iteration_limit; the
#: plan keeps its old part): successful repairs take 15-110, while a repair whose fixed
#: end states leave no feasible plan took up to 713 before IPOPT declared it infeasible
REPAIR_MAX_ITERATIONS = 150
DEFAULT_TIME_LIMIT = 60.0
#: a route whose mesh has more intervals is planned in windows of about this many
WINDOW_INTERVALS = 120
#: a window's kept part ends at least this many segments, and this much of the guess's
#: time [s], before the window's end
OVERLAP_SEGMENTS = 2
OVERLAP_SECONDS = 2.0
#: a repeat of a request whose final mesh has at most this many intervals solves the whole
#: route as one NLP on it (and keeps its converged point for the next repeat)
REPEAT_WHOLE_INTERVALS = 400
#: :func:`warm_up` builds the NLPs of every span total up to this many intervals
PREBUILT_INTERVALS = 2 * WINDOW_INTERVALS
#: a window has at least this many segments (unless the route is shorter)
MIN_WINDOW_SEGMENTS = 3
#: and at least this much of the guess's time [s], so that the part it keeps (all but the
#: last ``OVERLAP_SECONDS``) is most of it also where the waypoints are dense (200 waypoints
#: 0.1 m apart on a line: 120 intervals are 1.8 s of the guess, and each window kept one
#: or two segments: 80 windows and 6 s for a 14 s plan)
MIN_WINDOW_SECONDS = 3 * OVERLAP_SECONDS
#: ... as long as the window stays within this many intervals (waypoints 5 cm apart)
MAX_WINDOW_INTERVALS = 4 * WINDOW_INTERVALS
#: typical cost of one interval in a solve [s] (IPOPT's ~25 iterations); the optimisation
#: is not started when the time left is under a quarter of it
SECONDS_PER_INTERVAL = 4e-3
#: the parallel first plan (:func:`_parallel_first_plan`) is tried only with at least this
#: much time left per interval of the route [s]: a quarter of the typical cost, as
#: :func:`_hopeless` judges a window (the whole parallel plan of 200 waypoints, about 2400
#: intervals, took 1.7-2.0 s, 0.8 ms per interval). Tried and cut short, it answers with what
#: its first chain reached, about what one chain alone would have reached by then; it was
#: tried only with 16 ms per interval left (38 s for 200 waypoints) when a cut parallel plan
#: left only stop-and-turn from the start
PARALLEL_MIN_SECONDS_PER_INTERVAL = SECONDS_PER_INTERVAL / 4
#: how long after the optimisation's deadline a helper's answers are still waited for [s]
HELPER_GRACE_SECONDS = 0.5
#: time kept for the result: a constant and a cost per output sample [s]
RESERVE_SECONDS = 0.03
RESERVE_SECONDS_PER_SAMPLE = 4e-6
#: plans :func:`_cut_short` checks at most: the part reached, an earlier window's stop
#: before the first segment that exceeds a limit, the fallback from the start
CUT_SHORT_ATTEMPTS = 3
#: a plan still over a limit between its mesh points after refinement (or when the time
#: limit stopped the repairs) is slowed down uniformly by at most this factor until every
#: limit holds (:func:`_slowed`), in at most SLOW_DOWN_ATTEMPTS checked steps, each by the
#: largest ratio found times 1 + SLOW_DOWN_MARGIN
MAX_SLOW_DOWN = 1.05
SLOW_DOWN_ATTEMPTS = 3
SLOW_DOWN_MARGIN = 1e-4


@dataclass
class _Context:
    problem: PlanProblem
    guess: PathGuess
    cache: TranscriptionCache
    deadline: float
    w_time: float
    w_energy: float
    counters: Counters = field(default_factory=Counters)
    last_status: str = ""
    #: a second guess for the span at the route's start (a moving start: see
    #: :func:`_solve_first`)
    alt_guess: PathGuess | None = None

    @property
    def fixed(self) -> bool:
        return self.problem.duration is not None

    def merit(self, sol: Solution) -> float:
        """The objective proper: the duration, or the torque-squared integral."""
        return energy_value(self.problem, sol) if self.fixed else sol.duration

    def solve(self, span: Span, guess: PathGuess, **kw: Any) -> SpanOutcome:
        ref = self.guess.restrict(span.first, span.last)
        kw.setdefault("w_time", self.w_time)
        kw.setdefault("w_energy", self.w_energy)
        out = solve_span(
            self.problem,
            guess,
            span,
            deadline=self.deadline,
            cache=self.cache,
            counters=self.counters,
            tau_ref=np.diff(ref.waypoint_times),
            **kw,
        )
        self.last_status = out.run.return_status
        return out


@dataclass
class _Assembly:
    """The plan so far: the whole route's solution, the worst status of the solves it is
    made of, the mesh gain predicted per segment and the segments whose refinement for it
    failed or did not pay (not tried again)."""

    sol: Solution
    status: PlanStatus
    gains: FloatArray
    gain_tried: set[int] = field(default_factory=set)
    refinements: int = 0
    cut_short: bool = False
    #: factors (S,) on the bounds of the families with path rows, by name, where refining
    #: did not hold them between the points (:func:`_tighten`)
    tighten: dict[str, FloatArray] = field(default_factory=dict)
    #: repairs that failed (first, last, intervals, tightening), not tried again
    failed: set[tuple[Any, ...]] = field(default_factory=set)


def _worse(a: PlanStatus, b: PlanStatus) -> PlanStatus:
    return PlanStatus.acceptable if PlanStatus.acceptable in (a, b) else a


def _window_end(mesh: tuple[int, ...], first: int, times: FloatArray) -> int:
    """Last waypoint of the window starting at waypoint ``first``: at least
    ``WINDOW_INTERVALS`` intervals and ``MIN_WINDOW_SEGMENTS`` segments, and at least
    ``MIN_WINDOW_SECONDS`` of the guess's time (``times``, (S + 1,) [s] at the waypoints)
    unless that would take it past ``MAX_WINDOW_INTERVALS`` intervals."""
    S = len(mesh)
    total = 0
    last = first
    while last < S and (
        total < WINDOW_INTERVALS
        or last - first < MIN_WINDOW_SEGMENTS
        or (
            times[last] - times[first] < MIN_WINDOW_SECONDS
            and total + mesh[last] <= MAX_WINDOW_INTERVALS
        )
    ):
        total += mesh[last]
        last += 1
    # do not leave a short remainder for a last window of its own
    if last < S and sum(mesh[last:]) < WINDOW_INTERVALS // 2:
        last = S
    return last


def _kept_end(ctx: _Context, first: int, last: int) -> int:
    """Last waypoint of the part of window ``first .. last`` that is kept."""
    wt = ctx.guess.waypoint_times
    kept = last - OVERLAP_SEGMENTS
    while kept > first + 1 and wt[last] - wt[kept] < OVERLAP_SECONDS:
        kept -= 1
    return max(kept, first + 1)


@dataclass
class _Cut:
    """The time limit stopped the first plan: the plan from the start to waypoint ``at``,
    where it is at rest (None if no window was solved), and the same for every window
    solved before the last one, ``earlier`` (latest first: the pieces that make up the
    plan from the start to that window's stop, and the stop's waypoint). The windows' plans
    have not been checked between the mesh points yet: where the last one fails, an
    earlier stop may still give a plan that holds (:func:`_cut_short`)."""

    reached: Solution | None
    at: int
    earlier: list[tuple[tuple[Solution, ...], int]] = field(default_factory=list)

    def options(self) -> list[tuple[tuple[Solution, ...], int]]:
        """Every plan to a stop this cut offers as its pieces (joined only for the ones
        tried), latest first, then none at waypoint 0 (none of the optimisation kept: the
        fallback from the start)."""
        out = [((self.reached,), self.at)] if self.reached is not None else []
        return [*out, *self.earlier, ((), 0)]


def _first_plan(
    ctx: _Context, mesh: tuple[int, ...], fit: bool = True
) -> _Assembly | SpanOutcome | _Cut:
    """The whole route in one span, or in windows (module docstring); a failed span's
    outcome when one fails, what was reached when the time limit stopped it. ``fit=False``
    keeps ``mesh`` as it is (a remembered mesh) instead of fitting spans to a bucket."""
    S = len(mesh)
    if ctx.fixed or sum(mesh) <= WINDOW_INTERVALS:
        if _hopeless(ctx, sum(mesh)):
            return _Cut(None, 0)
        whole = _solve_first(ctx, Span(0, S, mesh, fit=fit), ctx.guess)
        if whole.run.status is PlanStatus.time_limit:
            return _Cut(None, 0)
        if not whole.ok:
            return whole
        assert whole.sol is not None
        return _Assembly(whole.sol, whole.run.status, whole.gains)
    chain = _chain(ctx, mesh, _windows(ctx, mesh), 0, None, fit)
    if chain.failed is not None:
        return chain.failed
    if chain.cut:
        return chain.as_cut()
    return _Assembly(Solution.concatenate(chain.parts), chain.status, np.concatenate(chain.gains))


def window_processes() -> int:
    """Processes that solve a long route's windows: ``PLANNER_WINDOW_PROCESSES`` is ``1``
    (this one alone), ``2`` (this one and a forked helper) or ``auto``, the default: 2 when
    a core is idle at the time of the plan (:func:`planners.forked.idle_cores`), else 1.
    So a service whose workers all solve keeps one process per request (the helper's
    overlapping windows and joins would cost each request about 30 % more work), and a
    request alone on the machine gets the second core. Anything else counts as 1."""
    value = os.environ.get("PLANNER_WINDOW_PROCESSES", "auto").strip().lower()
    if value == "auto":
        return 2 if idle_cores() >= 1 else 1
    return 2 if value == "2" else 1


def _windows(ctx: _Context, mesh: tuple[int, ...]) -> list[tuple[int, int, int]]:
    """The windows of a long route's first plan, (first, last, kept end) each: the next
    window begins where its predecessor's kept part ends, the last one's is the goal (S).
    They depend on the mesh and the guess only, so both :func:`_first_plan` and the
    parallel plan's chains (:func:`_chain`) walk the same ones."""
    S = len(mesh)
    out: list[tuple[int, int, int]] = []
    first = 0
    while True:
        last = _window_end(mesh, first, ctx.guess.waypoint_times)
        if last == S:
            out.append((first, S, S))
            return out
        kept = _kept_end(ctx, first, last)
        out.append((first, last, kept))
        first = kept


def _front(ctx: _Context, first: int) -> int:
    """First waypoint of a window whose kept part begins at waypoint ``first`` when it starts
    at rest (the parallel first plan): at least ``OVERLAP_SEGMENTS`` and
    ``OVERLAP_SECONDS`` of the guess before it, the mirror image of :func:`_kept_end`."""
    wt = ctx.guess.waypoint_times
    front = first - OVERLAP_SEGMENTS
    while front > 0 and wt[first] - wt[front] < OVERLAP_SECONDS:
        front -= 1
    return max(front, 0)


def _junction(sol: Solution, J: int, wide: int, fit: bool) -> Span:
    """The span that stitches the plan at waypoint ``J``: ``wide`` segments either side,
    from the plan's state there to its state there."""
    S = sol.layout.n_segments
    a, b = J - wide, J + wide
    return Span(
        a,
        b,
        sol.layout.intervals[a:b],
        start=None if a == 0 else sol.boundary_state(a),
        end="goal" if b == S else sol.boundary_state(b),
        fit=fit,
    )


@dataclass
class _Chain:
    """Windows ``lo .. hi - 1`` of a first plan solved one after the other: their kept parts,
    the mesh gains on them and the worst status; for every window that ends at a stop before
    the route's goal, the plan from the chain's first kept part to that stop (its pieces)
    and the stop's waypoint, in order; whether the time limit stopped the chain before its
    last window (``cut``), and the outcome of a window that did not converge (``failed``)."""

    parts: list[Solution]
    gains: list[FloatArray]
    status: PlanStatus
    stops: list[tuple[tuple[Solution, ...], int]] = field(default_factory=list)
    cut: bool = False
    failed: SpanOutcome | None = None

    def as_cut(self) -> _Cut:
        """What a chain from the route's start reached, as :func:`_cut_short` takes it: the
        plan to its latest stop, the earlier ones as the alternatives."""
        if not self.stops:
            return _Cut(None, 0)
        (pieces, at), earlier = self.stops[-1], self.stops[-2::-1]
        return _Cut(Solution.concatenate(list(pieces)), at, earlier)


def _chain(
    ctx: _Context,
    mesh: tuple[int, ...],
    windows: list[tuple[int, int, int]],
    lo: int,
    hi: int | None,
    fit: bool,
) -> _Chain:
    """Solve windows ``lo .. hi - 1`` (:func:`_windows`; ``hi`` None: to the last) one after
    the other, each from the state its predecessor reached; the first from the route's start,
    or (``lo`` > 0) from rest at :func:`_front` of its first waypoint. A window is not started
    when the time left cannot solve it (:func:`_hopeless`), and the chain stops there, or
    where the time limit stopped a window, as ``cut``; it stops at a window that does not
    converge with that window's outcome as ``failed``."""
    S = len(mesh)
    chain = _Chain([], [], PlanStatus.optimal)
    start: FloatArray | None = None
    for i in range(lo, len(windows) if hi is None else hi):
        first, last, kept = windows[i]
        front = _front(ctx, first) if i == lo and lo > 0 else first
        if _hopeless(ctx, sum(mesh[front:last])):
            chain.cut = True
            return chain
        end = "goal" if last == S else "stop"
        span = Span(front, last, mesh[front:last], start=start, end=end, fit=fit)
        out = _solve_first(ctx, span, ctx.guess.restrict(front, last))
        if out.run.status is PlanStatus.time_limit:
            chain.cut = True
            return chain
        if not out.ok:
            chain.failed = out
            return chain
        assert out.sol is not None
        chain.parts.append(out.sol.segments(first - front, kept - front))
        chain.gains.append(out.gains[first - front : kept - front])
        chain.status = _worse(chain.status, out.run.status)
        if kept < last:
            tail = out.sol.segments(kept - front, last - front)
            chain.stops.append(((*chain.parts, tail), last))
        start = out.sol.boundary_state(kept - front)
    return chain


def _helper_chain(ctx: _Context, *args: Any) -> tuple[_Chain | None, Counters]:
    """The helper's task: :func:`_chain` on its copy of ``ctx`` (None unless it solved every
    window; without the plans to its stops, which only a chain from the start can use),
    and what its solves cost."""
    ctx.counters = Counters()
    chain = _chain(ctx, *args)
    done = not chain.cut and chain.failed is None
    return (replace(chain, stops=[]) if done else None), ctx.counters


def _split(ctx: _Context, mesh: tuple[int, ...], windows: list[tuple[int, int, int]]) -> int:
    """The window where the second chain of :func:`_parallel_first_plan` begins: the one
    that balances the intervals the two chains solve (the second's first window longer by
    its front)."""
    size = [sum(mesh[first:last]) for first, last, _ in windows]
    best, best_cost = 1, float("inf")
    for k in range(1, len(windows)):
        extra = sum(mesh[_front(ctx, windows[k][0]) : windows[k][0]])
        cost = max(sum(size[:k]), extra + sum(size[k:]))
        if cost < best_cost:
            best, best_cost = k, cost
    return best


def _parallel_first_plan(
    ctx: _Context, mesh: tuple[int, ...], fit: bool, processes: int | None
) -> _Assembly | _Cut | None:
    """The first plan of a long route in two chains of windows solved at the same time,
    this process and a forked helper (:mod:`planners.forked`); None where it does not apply
    or fails with time left, and the caller plans every window one after the other
    (:func:`_first_plan`). When the time limit stops it, what this process's chain reached
    (:class:`_Cut`: the helper's windows begin mid-route and cannot be used without it).

    The windows and their kept parts are those of :func:`_first_plan`, which starts each
    window in the state its predecessor reached; so a chain of windows cannot be split
    without a start for the second chain. That chain's first window, whose kept part begins
    at waypoint J, is planned from rest ``OVERLAP_SEGMENTS`` and ``OVERLAP_SECONDS`` of the
    guess before J (:func:`_front`: the start at rest is as far from the kept part as the
    stop at a window's end, which the windows already trust to be beyond the horizon that
    decides the kept part); every other window is the one-after-the-other plan's. J is
    chosen to balance the two chains (:func:`_split`). Where they meet, the states differ a
    little: the segments J - 1 .. J + 1 are planned again from the plan's state at J - 1 to
    its state at J + 1 (J - 2 .. J + 2 if that fails). The plan then gets the checks and
    repairs of every plan. ``processes``: as :func:`plan`'s (None: :func:`window_processes`,
    read only for a route that has windows)."""
    S = len(mesh)
    if ctx.fixed or sum(mesh) <= WINDOW_INTERVALS:
        return None  # planned whole (:func:`_first_plan`)
    if processes is None and window_processes() < 2:
        return None
    windows = _windows(ctx, mesh)
    if len(windows) < 2:
        return None
    if ctx.deadline - time.perf_counter() < PARALLEL_MIN_SECONDS_PER_INTERVAL * sum(mesh):
        return None  # too little time for the two chains: one goes as far as it can
    k = _split(ctx, mesh, windows)
    J = windows[k][0]
    with Helper(lambda _: _helper_chain(ctx, mesh, windows, k, len(windows), fit)) as helper:
        helper.submit("chain")
        ours = _chain(ctx, mesh, windows, 0, k, fit)
        done = not ours.cut and ours.failed is None
        got = helper.results(ctx.deadline + HELPER_GRACE_SECONDS) if done else None
    if ours.cut:
        return ours.as_cut()

    def given_up() -> _Cut | None:
        # out of time: what this process's chain reached; else the windows one after the other
        return ours.as_cut() if time.perf_counter() >= ctx.deadline else None

    if ours.failed is not None or got is None:
        return None if ours.failed is not None else given_up()
    theirs, spent = got[0]
    ctx.counters.merge(spent)
    if theirs is None:
        return given_up()
    joined = Solution.concatenate([*ours.parts, *theirs.parts])
    status = _worse(ours.status, theirs.status)
    gain = np.concatenate([*ours.gains, *theirs.gains])
    for wide in (w for w in (1, 2) if J - w >= 0 and J + w <= S):
        span = _junction(joined, J, wide, fit)
        out = ctx.solve(span, guess_from_solution(joined.segments(span.first, span.last)))
        if out.ok:
            break
    else:
        return given_up()
    assert out.sol is not None
    pieces = [joined.segments(0, span.first)] if span.first > 0 else []
    pieces.append(out.sol)
    if span.last < S:
        pieces.append(joined.segments(span.last, S))
    gain[span.first : span.last] = out.gains
    return _Assembly(Solution.concatenate(pieces), _worse(status, out.run.status), gain)


def _solve_first(ctx: _Context, span: Span, guess: PathGuess) -> SpanOutcome:
    """Solve ``span`` from ``guess``; the span at the route's start also from
    ``ctx.alt_guess`` when there is one, keeping the converged outcome of smaller merit.

    Why two guesses for a moving start: the NLP's optimum from a fast, turning state is
    reached from a guess that keeps the robot's speed (``coast``) in some routes and only from
    one that slows for the path's caps in others; from the wrong one IPOPT converged to a
    local optimum up to 19 % slower (a loop back to the next waypoint), reported optimal
    (bench/replan_bench.py, 2026-12-18). Only this first span pays the second solve."""
    out = ctx.solve(span, guess)
    if ctx.alt_guess is None or span.first != 0:
        return out
    other = ctx.solve(span, ctx.alt_guess.restrict(span.first, span.last))
    if not other.ok or other.sol is None:
        return out
    if not out.ok or out.sol is None or ctx.merit(other.sol) < ctx.merit(out.sol):
        return other
    return out


def _hopeless(ctx: _Context, intervals: int) -> bool:
    """Whether the time left cannot possibly solve an NLP of ``intervals`` intervals (a
    quarter of its typical cost, SECONDS_PER_INTERVAL each)."""
    left = ctx.deadline - time.perf_counter()
    return left < 0.25 * SECONDS_PER_INTERVAL * intervals


def _drifting_segments(problem: PlanProblem, sol: Solution, samples: PlanSamples) -> set[int]:
    """Segments to refine when the open-loop re-simulation of the plan's torque references
    misses a waypoint by more than :func:`planners.checks.drift_tolerance`: the largest
    contributors to the drift (the local errors of :func:`planners.checks.
    drift_contributions`) that together hold at least half of it."""
    worst = float(np.max(samples.resim_errors))
    if worst <= drift_tolerance(problem):
        return set()
    if not np.isfinite(worst):
        return set(range(sol.layout.n_segments))
    d = drift_contributions(problem, sol)
    per_seg = np.bincount(
        sol.layout.segment_of_interval(), weights=d, minlength=sol.layout.n_segments
    )
    return segments_holding_half(per_seg, 0.0)


@dataclass(frozen=True)
class _Checked:
    """A plan's checks: the dense limits (:class:`planners.checks.DenseCheck`), every
    segment failing a required check, those failing one other than a row family's limit
    between the points, and the samples."""

    dense: DenseCheck
    bad: set[int]
    others: set[int]
    samples: PlanSamples

    @property
    def holds(self) -> bool:
        """Every limit within DENSE_TOLERANCE on the dense grid and a finite re-simulation:
        what a plan that was not optimised to the end must meet to be answered."""
        worst = max(self.dense.ratios.values(), default=0.0)
        return worst <= 1 + DENSE_TOLERANCE and bool(np.isfinite(self.samples.resim_errors).all())


def _checks(problem: PlanProblem, sol: Solution) -> _Checked:
    """Dense limits, the segments failing a required check, and the samples."""
    grid = SampleGrid.of(problem, sol)
    dense = dense_limits(problem, sol, grid)
    others = dense.others | inconsistent_segments(problem, sol, grid)
    samples = sample_plan(problem, sol, grid)
    others |= _drifting_segments(problem, sol, samples)
    return _Checked(dense, dense.bad | others, others, samples)


def _clusters(segments: set[int], n_segments: int) -> list[tuple[int, int]]:
    """Spans (first, last waypoint) covering each segment with one neighbour either side,
    overlapping ones merged."""
    out: list[tuple[int, int]] = []
    for k in sorted(segments):
        a, b = max(0, k - 1), min(n_segments, k + 2)
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def _repair_spans(
    spans: list[tuple[int, int]], intervals: tuple[int, ...], targets: AbstractSet[int]
) -> list[tuple[int, int]]:
    """``spans`` (first, last waypoint) cut into pieces of at most REPAIR_MAX_INTERVALS of
    their ``intervals`` (the new count of each of the route's segments; a single segment
    over it is a piece of its own). Consecutive pieces overlap by REPAIR_OVERLAP_SEGMENTS
    (fewer where a piece has fewer segments): a piece reaches that far past the waypoint
    where the next one begins, so that the next one starts from a state it optimised (as
    the windows of the first plan do). That waypoint is the last one, among those the
    overlap allows, whose segments either side are not ``targets``, where there is one.
    The pieces are planned one after the other, each from the plan's state at its first
    waypoint to its state at its last, as the spans are."""
    out: list[tuple[int, int]] = []
    for first, last in spans:
        a = first
        while True:
            # the longest piece from a within the cap (at least one segment)
            e, total = a, 0
            while e < last and (e == a or total + intervals[e] <= REPAIR_MAX_INTERVALS):
                total += intervals[e]
                e += 1
            if e == last:
                out.append((a, last))
                break
            overlap = min(REPAIR_OVERLAP_SEGMENTS, e - a - 1)
            cut = e - overlap
            for c in range(e - overlap, a, -1):
                if c - 1 not in targets and c not in targets:
                    cut = c
                    break
            out.append((a, cut + overlap))
            a = cut
    return out


def _repair(
    ctx: _Context,
    asm: _Assembly,
    targets: set[int],
    optional: bool,
    keep: AbstractSet[int] = frozenset(),
) -> None:
    """Plan the spans around ``targets`` again with their intervals doubled (in place),
    except the segments of ``keep``, planned again on their own intervals with the bounds
    :func:`_tighten` just tightened. A fixed-duration plan is planned again whole: its
    objective trades time between all the segments, which a span of fixed duration could
    not. Spans longer than REPAIR_MAX_INTERVALS are planned in pieces
    (:func:`_repair_spans`); each solve stops after REPAIR_MAX_ITERATIONS, and a repair that
    failed is not tried again."""
    S = asm.sol.layout.n_segments
    new = tuple(
        bucket(min(2 * n, MAX_INTERVALS)) if k in targets - keep else n
        for k, n in enumerate(asm.sol.layout.intervals)
    )
    spans = [(0, S)] if ctx.fixed else _repair_spans(_clusters(targets, S), new, targets)
    for first, last in spans:
        if time.perf_counter() > ctx.deadline:
            asm.cut_short = True
            return
        tried = {k for k in targets if first <= k < last}
        done = _repair_span(ctx, asm, first, last, new, tried, optional, keep)
        retry = time.perf_counter() < ctx.deadline and not ctx.fixed
        if done is False and retry and (first > 0 or last < S):
            # its fixed end states may leave the span no room (REPAIR_MAX_ITERATIONS spent):
            # once more with a segment more on each side, on their own intervals
            wider = (max(first - 1, 0), min(last + 1, S))
            _repair_span(ctx, asm, *wider, new, tried, optional, keep)


def _repair_span(
    ctx: _Context,
    asm: _Assembly,
    first: int,
    last: int,
    new: tuple[int, ...],
    tried: set[int],
    optional: bool,
    keep: AbstractSet[int],
) -> bool | None:
    """Plan segments ``first`` .. ``last - 1`` again on the intervals ``new[first:last]``
    (one span of :func:`_repair`); True if the plan took the result, False if the solve
    failed, None if there was nothing to do or the result was not taken."""
    S = asm.sol.layout.n_segments
    sol = asm.sol
    old = sol.layout.intervals[first:last]
    intervals = new[first:last]
    tighten = {name: f[first:last] for name, f in asm.tighten.items()}
    key = (first, last, intervals, tuple((k, v.tobytes()) for k, v in sorted(tighten.items())))
    if (intervals == old and not tried & keep) or key in asm.failed:
        asm.gain_tried |= tried
        return None
    part = sol.segments(first, last)
    span = Span(
        first,
        last,
        intervals,
        start=None if first == 0 else sol.boundary_state(first),
        end="goal" if last == S else sol.boundary_state(last),
        duration=part.duration if ctx.fixed and (first, last) != (0, S) else None,
        tighten=tighten,
    )
    kept_status = ctx.last_status
    out = ctx.solve(span, guess_from_solution(part), max_iterations=REPAIR_MAX_ITERATIONS)
    if not out.ok:
        # the plan keeps its old part: the answer reports the solver status of what it holds
        ctx.last_status = kept_status
        asm.gain_tried |= tried
        asm.failed.add(key)
        return False
    assert out.sol is not None
    if optional and (out.bad or ctx.merit(out.sol) >= ctx.merit(part)):
        # an optional refinement that does not pay is not tried again
        asm.gain_tried |= tried
        return None
    pieces = [sol.segments(0, first)] if first > 0 else []
    pieces.append(out.sol)
    if last < S:
        pieces.append(sol.segments(last, S))
    asm.sol = Solution.concatenate(pieces)
    asm.gains = np.concatenate([asm.gains[:first], out.gains, asm.gains[last:]])
    asm.status = _worse(asm.status, out.run.status)
    return True


def _tighten(asm: _Assembly, checked: _Checked) -> set[int]:
    """Tighten the bounds of each row family (:func:`planners.checks.row_families`) by its
    ratio r_s on every segment s where its polynomial still passes the limit between the
    points beyond DENSE_TOLERANCE (the factor f_s of ``asm.tighten`` becomes f_s / r_s);
    return the segments tightened.

    Why: the power and the lateral acceleration are bounded at the path points only, and
    where a time-optimal plan drives one to a short peak, the NLP puts the peak between
    two points and passes the limit there. Refining the mesh shrinks the gap between the
    points, but the peak can sharpen with it: a random request (lateral acceleration 0.77
    m/s^2, an S-bend into a stop) passed it by 1.47, 2.15, 0.18 and 0.13 % on 6, 12, 24
    and 48 intervals of its segment. Holding the points at f_s = 1 / r_s of the bound
    lowers the peak by about the same factor, at a cost in duration of at most r_s - 1 of
    the time the segment rides that limit (bench/README.md)."""
    out: set[int] = set()
    S = asm.sol.layout.n_segments
    for name, r in checked.dense.segment_ratios.items():
        over = r > 1.0 + DENSE_TOLERANCE
        if np.any(over):
            f = asm.tighten.setdefault(name, np.ones(S))
            f[over] /= r[over]
            out.update(int(k) for k in np.flatnonzero(over))
    return out


def _refine(ctx: _Context, asm: _Assembly, refine_gain: bool) -> tuple[DenseCheck, PlanSamples]:
    """Checks and local repairs (module docstring, step 3); the final dense check and
    samples. When the rounds are spent and a row family still passes its limit between the
    points, one more round plans those segments again on their own mesh with its bounds
    tightened there (:func:`_tighten`)."""
    problem = ctx.problem
    for _ in range(MAX_REFINEMENTS):
        checked = _checks(problem, asm.sol)
        bad = checked.bad
        optional = False
        if not bad and refine_gain:
            gains = asm.gains.copy()
            gains[sorted(asm.gain_tried)] = 0.0
            bad = mesh_limited_segments(gains, ctx.merit(asm.sol))
            optional = True
        if not bad:
            return checked.dense, checked.samples
        if time.perf_counter() > ctx.deadline:
            asm.cut_short = True
            return checked.dense, checked.samples
        asm.refinements += 1
        _repair(ctx, asm, bad, optional)
        if asm.cut_short:
            break
    checked = _checks(problem, asm.sol)
    if asm.cut_short or time.perf_counter() > ctx.deadline:
        return checked.dense, checked.samples
    tightened = _tighten(asm, checked)
    if not tightened:
        return checked.dense, checked.samples
    asm.refinements += 1
    # a tightened segment that fails another check too gets its intervals doubled as well
    _repair(ctx, asm, tightened, False, keep=tightened - checked.others)
    checked = _checks(problem, asm.sol)
    return checked.dense, checked.samples


def _diagnose(ctx: _Context, failed: SpanOutcome) -> Diagnosis:
    """Re-solve the failed span with one constraint family relaxed at a time; report what
    restores feasibility."""
    problem = ctx.problem
    span = failed.span
    guess = ctx.guess.restrict(span.first, span.last)
    culprits: list[str] = []
    sugg: dict[str, str] = {}

    def relaxed(**kw: Any) -> SpanOutcome:
        return ctx.solve(kw.pop("span", span), guess, check=False, **kw)

    whole = span.first == 0 and span.last == len(problem.waypoints) - 1
    if problem.duration is not None and whole:
        out = relaxed(w_time=1.0, w_energy=0.0)
        if out.ok and out.sol is not None:
            tmin = out.sol.duration
            if tmin > problem.duration:
                culprits.append("duration")
                sugg["duration"] = (
                    f"the minimum time with these limits is {tmin:.4g} s; "
                    f"the requested duration {problem.duration:.4g} s is too short"
                )
    z0 = problem.start_vector()
    if z0 is not None and span.first == 0:
        rest = z0.copy()
        rest[3:] = 0.0
        out = relaxed(span=replace(span, start=rest))
        if out.ok:
            start = problem.start
            assert start is not None
            name = "start.v" if start.v != 0.0 else "start.omega"
            culprits.append(name)
            sugg[name] = (
                f"feasible from rest at the first waypoint: the start state (v = "
                f"{start.v:.4g} m/s, omega = {start.omega:.4g} rad/s) cannot meet the next "
                "waypoints' stops, headings or corridor within the limits"
            )
    if problem.lanes() is not None:
        out = relaxed(use_corridor=False)
        if out.ok and out.sol is not None:
            if isinstance(problem.corridor, list):
                sub = subproblem(problem, span.first, span.last)
                over = lane_excess(sub, out.sol, first=span.first)
                names = sorted(over) or ["corridor"]
                for name in names:
                    culprits.append(name)
                    sugg[name] = (
                        f"feasible without the corridor; that plan goes "
                        f"{over[name]:.4g} m to this side"
                        if name in over
                        else "feasible without the corridor"
                    )
            else:
                culprits.append("corridor")
                sugg["corridor"] = (
                    f"feasible without the corridor of {problem.corridor:.4g} m; that plan "
                    "needs a wider corridor or a longer duration"
                )
    for scale in (2.0, 4.0):
        out = relaxed(torque_scale=scale)
        if out.ok:
            culprits.append("limits.motor_torque")
            sugg["limits.motor_torque"] = (
                f"feasible with motor_torque x{scale:g} "
                f"= {problem.limits.motor_torque * scale:.4g} N m"
            )
            break
    where = "" if whole else f" (between waypoints {span.first} and {span.last})"
    if culprits:
        msg = (
            "infeasible: relaxing " + " or ".join(culprits) + " makes the request feasible" + where
        )
    else:
        msg = (
            "infeasible: no single relaxation of start, duration, corridor or torque restored "
            "feasibility" + where
        )
    return Diagnosis(message=msg, culprits=culprits, suggestions=sugg)


def _guess_from_result(prev: PlanResult) -> PathGuess | None:
    tr, tq = prev.trajectory, prev.torques
    if tr is None or tq is None or prev.waypoint_times is None:
        return None
    return PathGuess(
        tr.t,
        tr.x,
        tr.y,
        tr.heading,
        tr.v,
        tr.omega,
        tq.left,
        tq.right,
        waypoint_times=np.asarray(prev.waypoint_times),
    )


def _solver_info(ctx: _Context, refinements: int) -> SolverInfo:
    c = ctx.counters
    return SolverInfo(
        name="ipopt",
        return_status=ctx.last_status or "not_run",
        iterations=c.iterations,
        build_seconds=c.build_seconds,
        solve_seconds=c.solve_seconds,
        cached=c.cached,
        solves=c.solves,
        refinements=refinements,
    )


def solve_on_mesh(
    problem: PlanProblem,
    guess: PathGuess,
    intervals: tuple[int, ...],
    *,
    deadline: float,
    cache: TranscriptionCache,
) -> SpanOutcome:
    """One NLP solve of the whole route on ``intervals``, without refinement (for
    references on a given mesh, e.g. a finer one). Minimum time, or minimum energy over a
    fixed duration, as ``plan`` does."""
    fixed = problem.duration is not None
    ctx = _Context(
        problem.resolved(), guess, cache, deadline, *((0.0, 1.0) if fixed else (1.0, 0.0))
    )
    return ctx.solve(Span(0, len(intervals), intervals), guess)


def plan(
    problem: PlanProblem,
    *,
    time_limit: float = DEFAULT_TIME_LIMIT,
    warm_start: PlanResult | None = None,
    cache: TranscriptionCache | None = None,
    diagnose: bool = True,
    processes: int | None = None,
) -> PlanResult:
    """Solve ``problem``; never raises for "no solution" (see :class:`PlanResult`).

    Args:
        problem: validated planning problem.
        time_limit: wall-time limit for all solves of this call [s].
        warm_start: a previous result whose trajectory seeds the initial guess.
        cache: solver cache (the process-wide default when None).
        diagnose: on failure, spend extra solves to find the constraint to relax.
        processes: how many processes solve a long route's windows (1: this one; 2: this
            one and a forked helper, :func:`_parallel_first_plan`); default
            :func:`window_processes`.
    """
    cache = cache or DEFAULT_CACHE
    deadline = time.perf_counter() + time_limit
    problem = problem.resolved()
    guess = (_guess_from_result(warm_start) if warm_start is not None else None) or initial_guess(
        problem
    )
    hint_key = problem.model_dump_json()
    remembered = cache.mesh_hint(hint_key)
    hint = remembered.intervals if remembered is not None else None
    #: the bounds the refinement of the same request tightened (:func:`_tighten`)
    tighten = {k: np.array(v) for k, v in remembered.tighten.items()} if remembered else {}
    mesh = hint or mesh_intervals(problem)
    fixed = problem.duration is not None
    # the optimisation stops early enough to leave the result its own time
    reserve = _reserve(problem, guess)
    ctx = _Context(
        problem, guess, cache, deadline - reserve, *((0.0, 1.0) if fixed else (1.0, 0.0))
    )
    if warm_start is None and problem.start is not None and problem.start.v > 0.0:
        ctx.alt_guess = initial_guess(problem, coast=False)
    warm = cache.warm_start(hint_key) if hint is not None else None
    whole: SpanOutcome | None = None
    first: _Assembly | SpanOutcome | _Cut | None = None
    if hint is not None and (warm is not None or sum(hint) <= REPEAT_WHOLE_INTERVALS):
        # a repeat: the whole route as one NLP on the mesh the first call ended on, from
        # the converged point of the last repeat when there is one
        span = Span(0, len(hint), hint, fit=False, tighten=tighten)
        whole = ctx.solve(span, guess, warm=warm)
        if whole.ok:
            assert whole.sol is not None
            first = _Assembly(whole.sol, whole.run.status, whole.gains, tighten=tighten)
        else:
            whole = None
    if first is None and processes != 1 and can_fork():
        first = _parallel_first_plan(ctx, mesh, hint is None, processes)
    if first is None:
        first = _first_plan(ctx, mesh, fit=hint is None)
    if isinstance(first, _Cut):
        return _cut_short(ctx, first, time_limit, mesh)
    if isinstance(first, SpanOutcome):
        return _failure(ctx, first, mesh, diagnose)
    asm = first
    # a remembered mesh is where the same request's refinement ended: do not try again the
    # optional refinements for optimality that it already settled
    checked_dense, samples = _refine(ctx, asm, refine_gain=hint is None)
    dense = checked_dense.ratios
    cache.remember_mesh(
        hint_key,
        MeshHint(
            asm.sol.layout.intervals,
            {k: tuple(float(x) for x in f) for k, f in asm.tighten.items()},
        ),
    )
    if whole is not None and asm.refinements == 0 and whole.run.lam_x is not None:
        assert whole.run.lam_g is not None and whole.sol is not None
        key = whole.sol.layout.key
        cache.remember_warm_start(
            hint_key, WarmStart(key, whole.run.w, whole.run.lam_x, whole.run.lam_g)
        )
    status = asm.status
    drift = _drift_note(problem, samples)
    msg = (
        "optimal"
        if status is PlanStatus.optimal
        else "IPOPT stopped at its acceptable tolerance (1e-4 instead of 1e-5) on a part of "
        "the route; " + ("every check of the plan passed" if drift is None else drift)
    )
    over = [f"{k} x{v:.4f}" for k, v in sorted(dense.items()) if v > 1 + DENSE_TOLERANCE]
    if checked_dense.reverse > SPEED.reverse_tolerance(problem, DENSE_TOLERANCE):
        # V >= 0 is no ratio: a forward-only plan that still dips below zero says by how much
        over.append(f"the forward-only bound V >= 0 by {checked_dense.reverse * 1e3:.3g} mm/s")
    sol = asm.sol
    if over:
        worst = ", ".join(over)
        msg = f"between mesh points after refinement the plan still exceeds: {worst}"
        slow = _slowed(problem, sol, checked_dense)
        if slow is not None:
            k, sol, slowed = slow
            dense, samples = slowed.dense.ratios, slowed.samples
            drift = _drift_note(problem, samples)
            msg = (
                f"between mesh points after refinement the optimised plan exceeds: {worst}; "
                f"the answer is that plan driven {100 * (k - 1):.2g} % slower (every time "
                f"x{k:.5g}), within every limit"
            )
        msg += "" if drift is None else "; " + drift
        status = PlanStatus.acceptable
    elif drift is not None and status is PlanStatus.optimal:
        msg, status = drift, PlanStatus.acceptable
    if asm.cut_short:
        msg = f"the time limit of {time_limit:.4g} s cut the refinement short; " + msg
        status = PlanStatus.acceptable
    info = _solver_info(ctx, asm.refinements)
    return build_result(problem, sol, status, msg, info, dense, samples)


def _slowed(
    problem: PlanProblem, sol: Solution, dense: DenseCheck
) -> tuple[float, Solution, _Checked] | None:
    """The plan ``sol``, which ``dense`` finds over a limit between its mesh points, slowed
    down uniformly until every limit holds (:func:`planners.time_scaling.slowed_down`): the
    factor k, the plan and its checks; None where slowing down cannot help (a fixed
    duration, a start state other than rest, the corridor or the forward-only bound
    exceeded: the path and the sign of V stay) or would need k > MAX_SLOW_DOWN. Each attempt
    multiplies k by the largest limit ratio still found (the speed limits' fall as 1/k, the
    torque's about as 1/k^2), SLOW_DOWN_ATTEMPTS at most, each checked like every plan."""
    unscalable = dense.ratios.get(CORRIDOR.name, 0.0) > 1 + DENSE_TOLERANCE  # the path stays
    if problem.duration is not None or problem.start_vector() is not None or unscalable:
        return None  # (a start state's speeds and torques would be scaled too)
    if dense.reverse > SPEED.reverse_tolerance(problem, DENSE_TOLERANCE):
        return None
    k, ratios = 1.0, dense.ratios
    for _ in range(SLOW_DOWN_ATTEMPTS):
        k *= max(ratios.values()) * (1.0 + SLOW_DOWN_MARGIN)
        if k > MAX_SLOW_DOWN:
            return None
        slowed = slowed_down(problem, sol, k)
        checked = _checks(problem, slowed)
        if checked.holds:
            return k, slowed, checked
        ratios = checked.dense.ratios
    return None


def _drift_note(problem: PlanProblem, samples: PlanSamples) -> str | None:
    """None when the open-loop re-simulation of the plan's torque references meets every
    waypoint within :func:`planners.checks.drift_tolerance`, else what the answer says.

    After the refinement, a plan that still drifts open loop is one whose robot amplifies
    small errors: eq. 9 has omegadot = a54 V omega + m5 (M_R' - M_L') with a54 = -m1 a / J,
    positive when the centre of mass lies behind the wheel axle (com_offset a < 0), so on a
    straight line a yaw-rate error grows like exp(a54 V t): the default robot with a = -0.1 m
    at 1.5 m/s, e^1.8 per second (warehouse-aisles: 55 m off at a waypoint). The plan holds
    every limit; only a closed loop follows it."""
    worst = float(np.max(samples.resim_errors)) if samples.resim_errors.size else 0.0
    tol = drift_tolerance(problem)
    if worst <= tol:
        return None
    a54 = problem.robot.a54
    why = (
        f"this robot amplifies small errors: its centre of mass lies behind its wheel axle "
        f"(eq. 9's a54 = {a54:.3g} 1/m > 0)"
        if a54 > 0.0
        else "the error did not fall below it as the mesh was refined"
    )
    return (
        f"driven open loop, the torque references miss a waypoint by {worst:.3g} m in "
        f"re-simulation (tolerance {tol:.3g} m) after refinement; {why}; follow the plan "
        "with closed-loop tracking (ask for 'gains')"
    )


def _reserve(problem: PlanProblem, guess: PathGuess) -> float:
    """Seconds kept for building the result (sampling, references, re-simulation, checks),
    from the number of samples of a plan as long as the guess's and a half."""
    samples = 1.5 * float(guess.waypoint_times[-1]) / problem.sample_period
    return RESERVE_SECONDS + RESERVE_SECONDS_PER_SAMPLE * samples


def _cut_short(ctx: _Context, cut: _Cut, time_limit: float, mesh: tuple[int, ...]) -> PlanResult:
    """The answer when the time limit stopped the first plan: what was reached, then
    :func:`planners.fallback.stop_and_turn` to the goal, checked like every plan; the
    ``time_limit`` status only if not even that holds.

    The windows' plans are not yet refined, so the part reached may exceed a limit between
    its mesh points. Then the plan is the fallback from the latest earlier window's stop
    before the first segment that failed, and at last the fallback from the start: at most
    CUT_SHORT_ATTEMPTS plans are checked."""
    problem = ctx.problem
    S = len(problem.waypoints) - 1
    failed = PlanResult(
        status=PlanStatus.time_limit,
        message=f"the time limit of {time_limit:.4g} s left no time to optimise, and no plan "
        "that stops at every waypoint holds this request's limits and duration",
        solver=_solver_info(ctx, 0),
        mesh=list(mesh),
        problem=problem,
    )
    options = cut.options()
    if problem.start_vector() is not None:
        # the fallback starts at rest: it cannot begin in a moving start state
        options = [o for o in options if o[0]]
    below = S + 1  # the first segment of a reached part known to exceed a limit
    for attempt in range(CUT_SHORT_ATTEMPTS):
        last_try = attempt == CUT_SHORT_ATTEMPTS - 1
        viable = [o for o in options if o[1] <= below]
        if not viable:
            return failed
        pieces, at = viable[-1] if last_try else viable[0]
        options = [o for o in options if o[1] < at]
        try:
            if not pieces:
                sol = stop_and_turn(problem, duration=problem.duration)
                where = "before it had a first plan; the plan"
            else:
                reached = pieces[0] if len(pieces) == 1 else Solution.concatenate(list(pieces))
                psi = float(reached.boundary_state(at)[2])
                rest = stop_and_turn(subproblem(problem, at, S), start_heading=psi)
                sol = Solution.concatenate([reached, rest])
                where = f"at waypoint {at} of {S}; from there the plan"
            checked = _checks(problem, sol)
        except (ValueError, ArithmeticError):
            continue
        if checked.holds:
            break
        over = [k for k in checked.dense.bad if k < at]
        below = min(over, default=0)  # a failure in the fallback's part: only the start's
    else:
        return failed
    dense, bad, samples = checked.dense.ratios, checked.bad, checked.samples
    guess_s = float(ctx.guess.waypoint_times[-1])
    gain = max(0.0, 1.0 - guess_s / sol.duration)
    msg = (
        f"the time limit of {time_limit:.4g} s cut the optimisation short {where} drives "
        f"each leg straight, stops and turns on the spot; it takes {sol.duration:.4g} s, "
        f"the initial guess's time scaling (which the optimisation improves on) "
        f"{guess_s:.4g} s: the duration may still improve by at least {100 * gain:.0f} %"
    )
    if bad:
        msg += "; a check between the mesh points still fails where the optimisation stopped"
    info = _solver_info(ctx, 0)
    return build_result(problem, sol, PlanStatus.acceptable, msg, info, dense, samples)


def _failure(
    ctx: _Context, failed: SpanOutcome, mesh: tuple[int, ...], diagnose: bool
) -> PlanResult:
    """The result of a plan whose first solve of some span did not converge."""
    status = failed.run.status
    diagnosis = None
    if status in (PlanStatus.infeasible, PlanStatus.solver_failure) and diagnose:
        diagnosis = _diagnose(ctx, failed)
        status = PlanStatus.infeasible if diagnosis.culprits else status
    ctx.last_status = failed.run.return_status
    return PlanResult(
        status=status,
        message=diagnosis.message if diagnosis else f"solver stopped: {failed.run.return_status}",
        solver=_solver_info(ctx, 0),
        mesh=list(mesh),
        problem=ctx.problem,
        diagnosis=diagnosis,
    )


def warm_up(
    cache: TranscriptionCache | None = None, *, resident_bytes: int = RESIDENT_BYTES
) -> int:
    """Build the NLPs of every span size the planner uses for the common families (interval
    totals up to ``PREBUILT_INTERVALS``, :func:`planners.transcription.prebuild`), so that
    later requests only solve: what a service worker does before it takes requests (about
    120 NLPs for the three common family sets, 1-2 s), and load the compiled interval
    functions of every other family set (:func:`planners.transcription.
    load_interval_functions`, about 2 s). Then keep the C heap's pages between
    plans and touch ``resident_bytes`` of it (:func:`planners.heap.keep_heap`; this changes
    the process's glibc malloc thresholds). Returns the number of NLPs built."""
    compiled_chains()  # the re-simulation's compiled RK4 (model.native), loaded or compiled
    built = prebuild(cache or DEFAULT_CACHE, total_buckets(PREBUILT_INTERVALS))
    # every other family set's compiled interval functions, where compiled (about 2 s): a
    # request with rarer limits then only builds its NLP
    load_interval_functions(layout_family_sets())
    keep_heap(resident_bytes)
    return built


__all__ = [
    "DEFAULT_TIME_LIMIT",
    "MAX_REFINEMENTS",
    "plan",
    "solve_on_mesh",
    "subproblem",
    "warm_up",
    "window_processes",
]

"""The local repairs' bounds on their own cost (:mod:`planners.solve`): a long repair span is
planned in overlapping pieces (:func:`planners.solve._repair_spans`), each repair solve
stops after REPAIR_MAX_ITERATIONS (the iteration cap of :func:`planners.spans.solve_span`),
and a repair that failed is not tried again.

Why: on random general routes of 50 waypoints (``bench/general_bench.py --n 50``) half the
segments of the first plan could fail a check; their repair spans merged into NLPs of up to
494 intervals (108 iterations at 57 ms), and repairs whose fixed end states left no plan ran
713 iterations before IPOPT declared them infeasible, twice over (seed 711: 40 s; seed 707
stopped at the 60 s time limit with the torque passed by 0.65 %).
"""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from examples.general_routes import general_route
from planners import PlanProblem, PlanStatus, plan
from planners.checks import DENSE_TOLERANCE
from planners.guess import initial_guess
from planners.mesh import mesh_intervals
from planners.solve import (
    REPAIR_MAX_INTERVALS,
    REPAIR_OVERLAP_SEGMENTS,
    _repair_spans,
)
from planners.spans import Counters, Span, SpanOutcome, solve_span
from planners.transcription import DEADLINE_CHECK_EVERY, TranscriptionCache


def test_a_short_span_is_not_cut() -> None:
    intervals = (40,) * 10
    assert _repair_spans([(2, 7)], intervals, {3, 4, 5}) == [(2, 7)]


def test_a_long_span_is_cut_into_overlapping_pieces_within_the_cap() -> None:
    """Pieces cover the span, each within REPAIR_MAX_INTERVALS, each starting at a waypoint
    the last one reaches REPAIR_OVERLAP_SEGMENTS past."""
    rng = np.random.default_rng(3)
    intervals = tuple(int(n) for n in rng.integers(8, 129, size=40))
    targets = {int(k) for k in rng.choice(40, size=25, replace=False)}
    pieces = _repair_spans([(0, 40)], intervals, targets)
    assert len(pieces) > 1
    assert pieces[0][0] == 0 and pieces[-1][1] == 40
    for a, b in pieces:
        assert sum(intervals[a:b]) <= REPAIR_MAX_INTERVALS
    for (a, b), (c, d) in itertools.pairwise(pieces):
        assert a < c < b <= d
        assert b - c == min(REPAIR_OVERLAP_SEGMENTS, b - a - 1)


def test_a_cut_prefers_a_waypoint_between_two_quiet_segments() -> None:
    """60 intervals a segment: a piece holds 4 segments, so the next starts at waypoint 2
    at the latest; waypoint 2 has target segment 2 after it, waypoint 1 neither side: the
    next piece starts at waypoint 1 and this one reaches two segments past it."""
    intervals = (60,) * 8
    pieces = _repair_spans([(0, 8)], intervals, {2, 3, 6})
    assert pieces[0] == (0, 1 + REPAIR_OVERLAP_SEGMENTS)
    assert pieces[1][0] == 1


def test_a_segment_over_the_cap_is_a_piece_of_its_own() -> None:
    intervals = (128, 128, 128)
    assert _repair_spans([(0, 3)], intervals, {0, 1, 2}) == [(0, 1), (1, 2), (2, 3)]


def test_solve_span_stops_at_its_iteration_cap() -> None:
    """A cap below what the solve needs stops IPOPT there with status iteration_limit (not
    the time limit: the deadline is far); the same solve without it converges."""
    problem = PlanProblem.from_request(general_route(10, 14))
    guess = initial_guess(problem)
    span = Span(0, len(problem.waypoints) - 1, mesh_intervals(problem))
    cache = TranscriptionCache()
    deadline = time.perf_counter() + 120.0

    def solve(cap: int | None = None) -> SpanOutcome:
        return solve_span(
            problem,
            guess,
            span,
            w_time=1.0,
            w_energy=0.0,
            deadline=deadline,
            cache=cache,
            counters=Counters(),
            max_iterations=cap,
        )

    free = solve()
    assert free.run.status is PlanStatus.optimal
    cap = 2 * DEADLINE_CHECK_EVERY
    assert free.run.iterations > 2 * cap
    capped = solve(cap)
    assert capped.run.status is PlanStatus.iteration_limit
    assert capped.run.iterations == pytest.approx(cap, abs=DEADLINE_CHECK_EVERY)
    # the cap is the solve's own: the next one on the same structure runs free again
    again = solve()
    assert again.run.status is PlanStatus.optimal
    assert again.run.iterations == free.run.iterations


def test_a_long_general_route_ends_optimal() -> None:
    """General route seed 711 (50 waypoints, five stops, a 0.75 m corridor, no speed limit:
    7.5 m/s on its long legs): the windows of its first plan pass the corridor by up to
    1.5 % and the torque by up to 0.6 % between the points, on about half their segments.
    Before the pieces and the cap its repairs took 40 s and it ended ``acceptable``, the
    corridor passed by 0.30 %; now the plan is ``optimal`` within the dense tolerance."""
    problem = PlanProblem.from_request(general_route(50, 711))
    result = plan(problem, cache=TranscriptionCache(), processes=1)
    assert result.status is PlanStatus.optimal, result.message
    assert result.verification is not None
    assert max(result.verification.dense_limit_ratios.values()) <= 1.0 + DENSE_TOLERANCE

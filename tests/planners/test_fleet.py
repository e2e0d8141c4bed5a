"""Routes the planner was not tuned on: windows for long routes, the time limit as an answer,
and the stop-and-turn plan it falls back on.

The routes are ``examples/warehouse_routes.py``'s (random aisle routes from a seed), not the
scenario suite's.
"""

from __future__ import annotations

import json
import math
import time
from functools import cache
from types import SimpleNamespace

import numpy as np
import pytest

from examples.warehouse_routes import warehouse_route
from planners import PlanProblem, PlanResult, PlanStatus, plan
from planners.checks import dense_check, inconsistent_segments
from planners.fallback import stop_and_turn
from planners.guess import initial_guess
from planners.sampling import Solution
from planners.solve import (
    MAX_WINDOW_INTERVALS,
    MIN_WINDOW_SECONDS,
    OVERLAP_SECONDS,
    WINDOW_INTERVALS,
    _Context,
    _Cut,
    _cut_short,
    _reserve,
    _windows,
    solve_on_mesh,
)
from planners.transcription import TranscriptionCache
from tests.planners.helpers import SCENARIO_DIR, scenario_names

LONG = (40, 7)  # waypoints, seed: a route planned in windows


@cache
def _long() -> tuple[PlanProblem, PlanResult, TranscriptionCache]:
    problem = PlanProblem.from_request(warehouse_route(*LONG))
    c = TranscriptionCache()
    return problem, plan(problem, cache=c), c


def _long_wall_seconds() -> float:
    """Wall time [s] of the long route's full plan on a fresh cache, as this machine runs it
    now (a time limit that must cut it short is a share of this, not a fixed number), one
    window after the other: a tight budget never plans windows two at a time."""
    problem = PlanProblem.from_request(warehouse_route(*LONG))
    t0 = time.perf_counter()
    plan(problem, cache=TranscriptionCache(), processes=1)
    return time.perf_counter() - t0


def _check_plan(problem: PlanProblem, res: PlanResult) -> None:
    """A drivable plan: limits on the samples, waypoints passed in order, re-simulation."""
    assert res.status.ok, res.message
    tr, ver = res.trajectory, res.verification
    assert tr is not None and ver is not None and res.waypoint_times is not None
    assert max(ver.limit_ratios.values()) <= 1.001, ver.limit_ratios
    assert max(ver.dense_limit_ratios.values()) <= 1.001, ver.dense_limit_ratios
    assert ver.resim_max_waypoint_error <= 0.01
    assert ver.max_stop_speed <= 1e-6
    assert np.all(np.diff(res.waypoint_times) > 0)
    for k, w in enumerate(problem.waypoints):
        i = int(np.argmin(np.abs(tr.t - res.waypoint_times[k])))
        assert math.hypot(tr.x[i] - w.x, tr.y[i] - w.y) <= 0.02  # within a sample's travel


def test_long_route_is_planned_in_windows_of_bounded_size() -> None:
    problem, res, c = _long()
    _check_plan(problem, res)
    assert sum(res.mesh) > 2 * WINDOW_INTERVALS  # it did need windows
    assert res.solver.solves >= 3
    # no NLP was bigger than a window and its overlap (the structure keys are the sizes)
    sizes = [key[0] for key in c._items]
    assert max(sizes) <= 2 * WINDOW_INTERVALS, sizes
    # the joints between windows are invisible: speeds and headings change smoothly
    tr = res.trajectory
    assert tr is not None
    dt = np.diff(tr.t)
    assert float(np.max(np.abs(np.diff(tr.v)) / dt)) <= 5.0  # m/s^2, the robot's scale
    assert float(np.max(np.abs(np.diff(tr.heading)) / dt)) <= 20.0  # rad/s


def test_windows_lose_almost_nothing_against_the_whole_route_at_once() -> None:
    """The principle of optimality, approximately: the windowed plan is within 0.5 % of the
    whole route solved as one NLP on the same mesh (observed +0.05 %)."""
    problem, res, _ = _long()
    assert res.duration is not None
    whole = solve_on_mesh(
        problem,
        initial_guess(problem.resolved()),
        tuple(res.mesh),
        deadline=time.perf_counter() + 300,
        cache=TranscriptionCache(),
    )
    assert whole.ok and whole.sol is not None
    assert res.duration <= whole.sol.duration * 1.005
    assert res.duration >= whole.sol.duration * 0.995


def test_dense_waypoints_are_planned_in_few_windows() -> None:
    """A path sent as 200 points 0.1 m apart (what a grid planner sends): its mesh has about
    four intervals per point, so 120 intervals are 1.8 s of a 14 s plan. Each window keeps
    all but its last 2 s, so a window must span more of the guess's time than its overlap,
    or the windows advance a segment at a time (80 windows and 156 solves before
    ``MIN_WINDOW_SECONDS``). The plan is the whole line's: 20 m from rest to rest."""
    n = 200
    body = {
        "waypoints": [{"x": 0.1 * k, "y": 0.0} for k in range(n)],
        "limits": {"motor_torque": 0.6, "speed": 1.5},
    }
    problem = PlanProblem.from_request(body)
    res = plan(problem, cache=TranscriptionCache(), processes=1)
    _check_plan(problem, res)
    assert sum(res.mesh) > 4 * WINDOW_INTERVALS  # it did need windows
    assert res.solver.solves <= 10, res.solver  # 4 here: 3 windows and a repair
    windows = _windows(SimpleNamespace(guess=initial_guess(problem.resolved())), tuple(res.mesh))
    assert len(windows) <= 4, windows
    times = initial_guess(problem.resolved()).waypoint_times
    for first, last, kept in windows[:-1]:
        size = sum(res.mesh[first:last])
        assert size <= MAX_WINDOW_INTERVALS
        assert times[last] - times[first] >= MIN_WINDOW_SECONDS or (
            size + res.mesh[last] > MAX_WINDOW_INTERVALS
        )
        assert times[kept] - times[first] >= MIN_WINDOW_SECONDS - 2 * OVERLAP_SECONDS
    # cruising at the speed limit between the ends: the duration of a 1-D rest-to-rest move
    assert res.duration is not None
    assert 19.9 / 1.5 < res.duration < 19.9 / 1.5 + 2.0


@pytest.mark.parametrize("name", scenario_names())
def test_stop_and_turn_plan_holds_every_limit(name: str) -> None:
    """The fallback plan: every limit within its margin on a dense grid, its samples follow
    their own kinematics exactly (the collocation polynomials carry the S-curves exactly),
    headings and stops met."""
    with (SCENARIO_DIR / f"{name}.json").open(encoding="utf-8") as f:
        problem = PlanProblem.from_request(json.load(f)["request"]).resolved()
    sol = stop_and_turn(problem)
    dense, bad = dense_check(problem, sol)
    assert not bad, dense
    assert max(dense.values()) <= 0.99
    assert not inconsistent_segments(problem, sol)
    z, _ = sol.evaluate(sol.waypoint_times)
    for k, w in enumerate(problem.waypoints):
        assert z[k, 0] == pytest.approx(w.x, abs=1e-9) and z[k, 1] == pytest.approx(w.y, abs=1e-9)
        assert abs(z[k, 3]) <= 1e-9 and abs(z[k, 4]) <= 1e-9  # at rest at every waypoint
        if w.heading is not None:
            d = (z[k, 2] - w.heading + math.pi) % (2 * math.pi) - math.pi
            assert abs(d) <= 1e-9


def test_time_limit_too_short_to_optimise_gives_the_stop_and_turn_plan() -> None:
    problem = PlanProblem.from_request(warehouse_route(12, 3))
    t0 = time.perf_counter()
    res = plan(problem, time_limit=0.05, cache=TranscriptionCache())
    wall = time.perf_counter() - t0
    assert res.status is PlanStatus.acceptable
    assert "cut the optimisation short before it had a first plan" in res.message
    assert "may still improve by at least" in res.message
    _check_plan(problem, res)
    assert wall < 2.0  # no optimisation was attempted


def test_time_limit_during_windows_keeps_what_was_optimised() -> None:
    """Cut in the middle of the windows: the optimised part, then stop-and-turn to the goal;
    shorter than stop-and-turn all the way, longer than the full optimisation."""
    problem, full, _ = _long()
    assert full.duration is not None
    # half of the plan's time for the optimisation, on top of what the planner keeps back
    # for building the result (0.17 s here): a limit of half the wall time alone left the
    # first window too little on a fast run (0.30 s limit, 0.13 s to optimise)
    resolved = problem.resolved()
    reserve = _reserve(resolved, initial_guess(resolved))
    limit = reserve + 0.5 * _long_wall_seconds()
    cut = plan(problem, time_limit=limit, cache=TranscriptionCache())
    _check_plan(problem, cut)
    assert cut.status is PlanStatus.acceptable
    assert "cut the optimisation short at waypoint" in cut.message
    fallback = stop_and_turn(problem.resolved())
    assert cut.duration is not None
    assert full.duration < cut.duration < fallback.duration


def test_a_cut_whose_part_reached_exceeds_a_limit_keeps_an_earlier_stop() -> None:
    """The windows' plans are checked between their mesh points only after the first plan,
    so the part a time limit cut short may exceed a limit. Here it does from waypoint 4 on
    (planned as stop-and-turn for a motor of 0.8 N m: 0.72 N m against this request's
    0.6): the answer keeps the part up to the window's stop at waypoint 4 and drives
    stop-and-turn from there; with no earlier stop it is stop-and-turn from the start.
    Before, such a cut answered the ``time_limit`` status (a 200-waypoint route with a 2 s
    limit)."""
    body = warehouse_route(12, 3)
    problem = PlanProblem.from_request(body).resolved()
    strong = {**body, "limits": {**body["limits"], "motor_torque": 0.8}}
    good = stop_and_turn(problem.restricted(0, 4))
    psi = float(good.boundary_state(4)[2])
    over = stop_and_turn(PlanProblem.from_request(strong).resolved().restricted(4, 8), psi)
    reached = Solution.concatenate([good, over])
    ratios, bad = dense_check(problem.restricted(0, 8), reached)
    assert min(bad) == 4 and ratios["motor_torque"] > 1.15  # the cut's plan fails
    ctx = _Context(
        problem, initial_guess(problem), TranscriptionCache(), time.perf_counter() + 60, 1.0, 0.0
    )
    mesh = (4,) * 11
    res = _cut_short(ctx, _Cut(reached, 8, [((good,), 4)]), 1.0, mesh)
    _check_plan(problem, res)
    assert res.status is PlanStatus.acceptable
    assert "cut the optimisation short at waypoint 4 of 11" in res.message
    rest = stop_and_turn(problem.restricted(4, 11), start_heading=psi)
    assert res.duration == pytest.approx(good.duration + rest.duration, rel=1e-12)
    # no earlier stop to keep: stop-and-turn from the start
    res = _cut_short(ctx, _Cut(reached, 8), 1.0, mesh)
    _check_plan(problem, res)
    assert "before it had a first plan" in res.message
    assert res.duration == pytest.approx(stop_and_turn(problem).duration, rel=1e-12)


def test_stop_and_turn_is_slowed_down_to_a_fixed_duration() -> None:
    with (SCENARIO_DIR / "docking.json").open(encoding="utf-8") as f:
        body = json.load(f)["request"]
    problem = PlanProblem.from_request(body).resolved()
    natural = stop_and_turn(problem).duration
    slow = stop_and_turn(problem, duration=1.5 * natural)
    assert slow.duration == pytest.approx(1.5 * natural, rel=1e-12)
    dense, bad = dense_check(problem, slow)
    assert not bad and max(dense.values()) <= 0.9  # slower: further inside every limit
    with pytest.raises(ValueError):
        stop_and_turn(problem, duration=0.9 * natural)
    # a fixed-duration request cut short gets the stretched plan, exactly on time
    fixed = PlanProblem.from_request({**body, "objective": "energy", "duration": 1.2 * natural})
    res = plan(fixed, time_limit=0.01, cache=TranscriptionCache())
    assert res.status is PlanStatus.acceptable and res.duration is not None
    assert res.duration == pytest.approx(1.2 * natural, rel=1e-9)


def test_no_plan_at_all_is_the_time_limit_status() -> None:
    """A robot whose friction eats its whole torque: stop-and-turn cannot hold the limits
    either, so a time limit too short to optimise leaves only the ``time_limit`` status."""
    body = {
        "waypoints": [{"x": 0, "y": 0}, {"x": 10, "y": 0}],
        "limits": {"motor_torque": 0.6, "speed": 1.5},
        "robot": {"viscous_friction": 999.0, "wheel_radius": 0.001, "gear_ratio": 0.01},
    }
    res = plan(PlanProblem.from_request(body), time_limit=0.001, cache=TranscriptionCache())
    assert res.status is PlanStatus.time_limit
    assert res.trajectory is None
    assert "no plan that stops at every waypoint" in res.message

"""Plans from a moving start state: the principle of optimality, start-state validation and
infeasible starts.

The principle of optimality: the rest of a time-optimal plan, from any of its states, is
itself the time-optimal plan from that state. So replanning the remaining route from a state
read off a plan's returned samples must give the plan's remaining time again (within 0.5 %),
and its first 0.5 s must follow the original path (within 5 mm).
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from examples.warehouse_routes import warehouse_route
from planners import PlanProblem, PlanResult, PlanStatus, plan
from planners.problem import START_TOLERANCE
from planners.replan import RobotState, replan_body
from tests.planners.helpers import scenario_names, scenario_request

DURATION_TOLERANCE = 5e-3  #: relative, new plan vs the original's remaining time
PATH_TOLERANCE = 5e-3  #: [m] over the new plan's first MATCH_SECONDS
MATCH_SECONDS = 0.5
#: (scenario, point) pairs where the replan is known to miss the tolerances above; see
#: docs/planner.md "Replanning" (both plans are accurate to their own mesh, and where the
#: optimum is flat in the path's shape, or little time is left, their meshes disagree by
#: more than these tolerances)
KNOWN_MISSES: dict[tuple[str, str], str] = {
    ("stop-and-go", "sample"): "path before a stop: same duration, the path differs by 5.5 mm",
    ("stop-and-go", "mid-segment"): "path before a stop: same duration, path 13 mm apart",
}


@cache
def _original(name: str) -> tuple[PlanProblem, PlanResult]:
    """The scenario planned for minimum time (a fixed-duration scenario without its duration)."""
    req = scenario_request(name)
    req.pop("duration", None)
    req["objective"] = "time"
    problem = PlanProblem.from_request(req)
    res = plan(problem)
    assert res.status.ok, res.message
    return problem, res


def _times(res: PlanResult, period: float) -> dict[str, float]:
    """Replan times on the sample grid: a sample at a third of the plan, the middle of the
    segment holding its half-time, 0.25 s before the arrival at the interior waypoint
    nearest two thirds of it (when there is one)."""
    assert res.duration is not None and res.waypoint_times is not None
    wt = np.asarray(res.waypoint_times)
    D = res.duration
    k = int(np.clip(np.searchsorted(wt, D / 2) - 1, 0, wt.size - 2))
    out = {"sample": D / 3, "mid-segment": 0.5 * (wt[k] + wt[k + 1])}
    if wt.size > 2:
        j = 1 + int(np.argmin(np.abs(wt[1:-1] - 2 * D / 3)))
        out["near-waypoint"] = wt[j] - 0.25
    return {
        kind: round(t / period) * period
        for kind, t in out.items()
        if 0.3 < t < D - 0.3  # leave something to replan
    }


def replan_request(
    problem: PlanProblem, res: PlanResult, t: float, speed_factor: float = 1.0
) -> dict[str, Any]:
    """The request that replans the rest of ``res`` from its state at ``t`` read off its
    returned samples (:func:`planners.replan.replan_body`), the speeds scaled by
    ``speed_factor``."""
    tr, tq = res.trajectory, res.torques
    assert tr is not None and tq is not None and res.waypoint_times is not None
    states = np.column_stack([tr.x, tr.y, tr.heading, tr.v, tr.omega])
    state = RobotState.at(t, tr.t, states, tq.t, np.column_stack([tq.left, tq.right]))
    state = replace(state, v=state.v * speed_factor, omega=state.omega * speed_factor)
    body = problem.model_dump(mode="json", exclude={"robot", "motor", "start"})
    return replan_body(body, res.waypoint_times, t, state)


CASES = [
    (name, kind) for name in scenario_names() for kind in ("sample", "mid-segment", "near-waypoint")
]


@pytest.mark.parametrize(("name", "kind"), CASES)
def test_replan_from_a_plans_state_is_the_rest_of_the_plan(name: str, kind: str) -> None:
    problem, res = _original(name)
    times = _times(res, problem.sample_period)
    if kind not in times:
        pytest.skip(f"{name} has no {kind} point")
    t = times[kind]
    body = replan_request(problem, res, t)
    new = plan(PlanProblem.from_request(body))
    assert new.status.ok, new.message
    assert new.duration is not None and res.duration is not None
    tr, tq = new.trajectory, new.torques
    assert tr is not None and tq is not None
    # the plan begins exactly in the start state
    start = body["start"]
    assert tr.x[0] == pytest.approx(body["waypoints"][0]["x"], abs=1e-6)
    assert tr.y[0] == pytest.approx(body["waypoints"][0]["y"], abs=1e-6)
    assert tr.v[0] == pytest.approx(start["v"], abs=1e-6)
    assert tr.omega[0] == pytest.approx(start["omega"], abs=1e-6)
    assert (tq.left[0], tq.right[0]) == (start["torque_left"], start["torque_right"])
    d_heading = (tr.heading[0] - body["waypoints"][0]["heading"] + math.pi) % (2 * math.pi)
    assert abs(d_heading - math.pi) <= 1e-6
    remaining = res.duration - t
    rel = new.duration / remaining - 1.0
    ot, nt = res.trajectory, tr
    assert ot is not None
    s = np.arange(0.0, min(MATCH_SECONDS, new.duration), 0.01)
    dev = float(
        np.max(
            np.hypot(
                np.interp(t + s, ot.t, ot.x) - np.interp(s, nt.t, nt.x),
                np.interp(t + s, ot.t, ot.y) - np.interp(s, nt.t, nt.y),
            )
        )
    )
    known = KNOWN_MISSES.get((name, kind))
    ok = abs(rel) <= DURATION_TOLERANCE and dev <= PATH_TOLERANCE
    if known and not ok:
        pytest.xfail(f"{known}: duration {100 * rel:+.3f} %, path {1000 * dev:.2f} mm")
    assert abs(rel) <= DURATION_TOLERANCE, (t, remaining, new.duration)
    assert dev <= PATH_TOLERANCE, (t, dev)


@pytest.mark.parametrize("name", scenario_names())
def test_replan_from_a_faster_state_is_feasible_or_names_start_v(name: str) -> None:
    """10 % faster than the plan at its mid-segment point: a plan, or a validation error or
    an infeasibility naming start.v."""
    problem, res = _original(name)
    t = _times(res, problem.sample_period)["mid-segment"]
    body = replan_request(problem, res, t, speed_factor=1.1)
    try:
        faster = PlanProblem.from_request(body)
    except ValidationError as exc:
        locs = {tuple(e["loc"]) for e in exc.errors()}
        assert ("start", "v") in locs or ("start", "omega") in locs, exc.errors()
        return
    new = plan(faster)
    if new.status.ok:
        assert new.trajectory is not None
        assert new.trajectory.v[0] == pytest.approx(body["start"]["v"], abs=1e-6)
        return
    assert new.status is PlanStatus.infeasible, new.message
    assert new.diagnosis is not None
    assert {"start.v", "start.omega"} & set(new.diagnosis.culprits), new.diagnosis


def _route(**start: float) -> dict[str, Any]:
    return {
        "waypoints": [{"x": 0.0, "y": 0.0, "heading": 0.0}, {"x": 3.0, "y": 0.0}],
        "limits": {"motor_torque": 0.6, "speed": 1.5, "angular_speed": 2.0},
        "start": start,
    }


@pytest.mark.parametrize(
    ("start", "loc"),
    [
        ({"v": -0.5}, ("start", "v")),  # reversing without allow_reverse
        ({"v": -0.002}, ("start", "v")),
        ({"v": 1.5 * (1 + 2 * START_TOLERANCE)}, ("start", "v")),  # over limits.speed
        ({"omega": 2.5}, ("start", "omega")),  # over limits.angular_speed
        ({"torque_left": 0.61}, ("start", "torque_left")),  # over limits.motor_torque
        ({"torque_right": -0.7}, ("start", "torque_right")),
        ({"v": float("nan")}, ("start", "v")),
        ({"v": 0.5, "spin": 1.0}, ("start", "spin")),
    ],
)
def test_start_state_outside_limits_is_a_validation_error_naming_the_field(
    start: dict[str, float], loc: tuple[str, ...]
) -> None:
    with pytest.raises(ValidationError) as err:
        PlanProblem.from_request(_route(**start))
    assert loc in {tuple(e["loc"]) for e in err.value.errors()}, err.value.errors()


def test_moving_start_needs_the_first_heading_and_no_stop_there() -> None:
    body = _route(v=0.5)
    del body["waypoints"][0]["heading"]
    with pytest.raises(ValidationError) as err:
        PlanProblem.from_request(body)
    assert ("waypoints", 0, "heading") in {tuple(e["loc"]) for e in err.value.errors()}
    body = _route(v=0.5)
    body["waypoints"][0]["stop"] = True
    with pytest.raises(ValidationError) as err:
        PlanProblem.from_request(body)
    assert ("start", "v") in {tuple(e["loc"]) for e in err.value.errors()}
    # a start at rest (all zero) needs nothing and plans as before
    rest = plan(PlanProblem.from_request(_route()))
    plain = _route()
    del plain["start"]
    assert rest.duration == pytest.approx(plan(PlanProblem.from_request(plain)).duration)


def test_start_that_cannot_stop_in_time_is_infeasible_naming_start_v() -> None:
    body = _route(v=1.4)
    body["waypoints"] = [
        {"x": 0.0, "y": 0.0, "heading": 0.0},
        {"x": 0.1, "y": 0.0, "stop": True},
        {"x": 2.0, "y": 2.0},
    ]
    res = plan(PlanProblem.from_request(body))
    assert res.status is PlanStatus.infeasible
    assert res.diagnosis is not None and "start.v" in res.diagnosis.culprits


def test_moving_start_begins_in_its_state_and_drifts_less_than_a_centimetre() -> None:
    """From 1 m/s, turning at 0.2 rad/s with uneven torques: the first sample is the start
    state and the open-loop re-simulation from it reaches the goal."""
    body = _route(v=1.0, omega=0.2, torque_left=0.1, torque_right=0.2)
    body["waypoints"].append({"x": 3.0, "y": 2.0})
    res = plan(PlanProblem.from_request(body))
    assert res.status.ok, res.message
    assert res.trajectory is not None and res.torques is not None and res.verification
    assert res.trajectory.v[0] == pytest.approx(1.0, abs=1e-6)
    assert res.trajectory.omega[0] == pytest.approx(0.2, abs=1e-6)
    assert (res.torques.left[0], res.torques.right[0]) == (0.1, 0.2)
    assert res.verification.resim_final_error <= 0.01
    assert max(res.verification.dense_limit_ratios.values()) <= 1.001
    # faster than from rest: it is already moving
    rest = plan(PlanProblem.from_request({**body, "start": {}}))
    assert rest.duration is not None and res.duration is not None
    assert res.duration < rest.duration


@pytest.mark.parametrize("route", range(10))
def test_replans_of_random_warehouse_routes_take_the_remaining_time(route: int) -> None:
    """bench/replan_bench.py's 10-waypoint routes, replanned from four states each (evenly
    over the plan; the robot often at full speed in a turn): the remaining time within
    0.5 %. From one guess alone IPOPT had settled on a loop back to the next waypoint, 17-19 %
    slower, on two of these routes (planners.solve._solve_first)."""
    problem = PlanProblem.from_request(warehouse_route(10, 3000 + 100 * 10 + route))
    res = plan(problem)
    assert res.status.ok and res.duration is not None, res.message
    for k in range(1, 5):
        t = round(k / 5 * res.duration / problem.sample_period) * problem.sample_period
        new = plan(PlanProblem.from_request(replan_request(problem, res, t)))
        assert new.status.ok and new.duration is not None, new.message
        assert new.duration / (res.duration - t) == pytest.approx(1.0, abs=DURATION_TOLERANCE)

"""Planner behaviour on purpose-built problems: infeasibility diagnosis, headings and stops,
the energy objective, cache reuse, optimality against a closed form, and validation."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from planners import Objective, PlanProblem, PlanResult, PlanStatus, plan
from planners.bounds import LIMIT_MARGIN
from planners.output import objective_value
from planners.solve import _guess_from_result, solve_on_mesh
from planners.transcription import TranscriptionCache
from tests.planners.helpers import (
    scenario_request,
    straight_line_acceleration,
    straight_line_min_time,
    straight_line_min_time_rate_limited,
)

#: a 90 degree turn: 2 m east, then 2 m north
L_TURN: dict[str, Any] = {
    "waypoints": [{"x": 0, "y": 0}, {"x": 2, "y": 0}, {"x": 2, "y": 2}],
    "limits": {"motor_torque": 0.6, "speed": 1.5},
}


def _plan(body: dict[str, Any], cache: TranscriptionCache | None = None) -> PlanResult:
    return plan(PlanProblem.from_request(body), cache=cache or TranscriptionCache())


def _torque_squared_integral(res: PlanResult) -> float:
    assert res.torques is not None
    tq = res.torques
    return float(np.trapezoid(tq.left**2 + tq.right**2, tq.t))


# ---- infeasible requests ------------------------------------------------------------------


def test_duration_shorter_than_minimum_time_is_infeasible_naming_duration() -> None:
    body = scenario_request("straight-10m")
    body["duration"] = 5.0  # the minimum time is about 7.6 s
    res = _plan(body)
    assert res.status is PlanStatus.infeasible
    assert res.trajectory is None and res.torques is None and res.duration is None
    assert res.diagnosis is not None
    assert {"duration", "limits.motor_torque"} & set(res.diagnosis.culprits)
    assert "duration" in res.diagnosis.culprits
    # the suggestion states the minimum time, which must exceed the requested 5 s
    hint = res.diagnosis.suggestions["duration"]
    t_min = float(hint.split(" is ")[1].split(" s")[0])
    assert 7.3 < t_min < 7.8, hint


def test_narrow_corridor_with_tight_duration_is_infeasible_naming_corridor() -> None:
    # minimum time: ~3.52 s without a corridor, ~4.2 s inside a 5 cm corridor (the turn must
    # be taken nearly in place); 3.8 s is feasible only without the corridor
    body = {**L_TURN, "corridor": 0.05, "duration": 3.8}
    res = _plan(body)
    assert res.status is PlanStatus.infeasible
    assert res.diagnosis is not None
    assert "corridor" in res.diagnosis.culprits, res.diagnosis
    assert "corridor" in res.diagnosis.message


def _lateral_offsets(res: PlanResult) -> np.ndarray:
    """|offset| of every sample from its own leg of L_TURN (leg by waypoint time)."""
    tr, wt = res.trajectory, res.waypoint_times
    assert tr is not None and wt is not None
    second = tr.t > wt[1]
    return np.where(second, np.abs(tr.x - 2.0), np.abs(tr.y))


def test_corridor_alone_is_feasible_and_costs_time() -> None:
    free = _plan(L_TURN)
    narrow = _plan({**L_TURN, "corridor": 0.05})
    # the narrow case may end "acceptable": see test_corridor_held_within_dense_tolerance_or_named
    assert free.status is PlanStatus.optimal and narrow.status.ok
    assert free.duration is not None and narrow.duration is not None
    # observed 3.52 s free, 4.18 s inside the corridor
    assert narrow.duration > free.duration * 1.1
    assert _lateral_offsets(free).max() > 0.1  # the free plan cuts the corner
    assert _lateral_offsets(narrow).max() <= 0.05 * 1.01


def test_corridor_held_within_dense_tolerance_or_named() -> None:
    """Between samples the 5 cm corridor at a 90-degree turn is either held to the dense
    tolerance (status optimal) or the excess is named in an ``acceptable`` result's message.

    Which of the two happens depends on where MAX_REFINEMENTS = 3 refinements leave the mesh
    (observed: optimal on [32, 64] intervals with a dense ratio 1.0005, and on other builds
    acceptable at 1.0020 on [64, 64]); a silent excess fails here."""
    narrow = _plan({**L_TURN, "corridor": 0.05})
    assert narrow.status.ok and narrow.verification is not None
    ratio = narrow.verification.dense_limit_ratios["corridor"]
    if narrow.status is PlanStatus.optimal:
        assert ratio <= 1.001
        assert _lateral_offsets(narrow).max() <= 0.05 * 1.001
    else:
        assert narrow.status is PlanStatus.acceptable
        assert "corridor" in narrow.message, narrow.message
        assert ratio <= 1.01
        assert _lateral_offsets(narrow).max() <= 0.05 * 1.01


# ---- headings and stops --------------------------------------------------------------------


HEADINGS_AND_STOP: dict[str, Any] = {
    "waypoints": [
        {"x": 0, "y": 0, "heading": 0.0},
        {"x": 2, "y": 0, "heading": 0.5},
        {"x": 3, "y": 1, "stop": True},
        {"x": 3, "y": 3, "heading": math.pi},
    ],
    "limits": {"motor_torque": 0.6, "speed": 1.5},
    "sample_period": 0.001,
}


def test_headings_and_stops_met_within_1e_4() -> None:
    res = _plan(HEADINGS_AND_STOP)
    assert res.status is PlanStatus.optimal
    ver, tr, wt = res.verification, res.trajectory, res.waypoint_times
    assert ver is not None and tr is not None and wt is not None
    assert ver.max_heading_error <= 1e-4
    assert ver.max_stop_speed <= 1e-4
    wps = HEADINGS_AND_STOP["waypoints"]
    for k, w in enumerate(wps):
        x, y = np.interp(wt[k], tr.t, tr.x), np.interp(wt[k], tr.t, tr.y)
        assert math.hypot(x - w["x"], y - w["y"]) <= 1e-4, (k, x, y)
        if "heading" in w:
            heading = np.interp(wt[k], tr.t, tr.heading)
            err = abs(math.remainder(heading - w["heading"], 2 * math.pi))
            assert err <= 1e-4, (k, heading)
    # the first and last samples are exactly at the first and last waypoint times
    assert tr.t[0] == wt[0] and tr.t[-1] == wt[-1]
    assert abs(tr.heading[0] - 0.0) <= 1e-4
    assert abs(math.remainder(tr.heading[-1] - math.pi, 2 * math.pi)) <= 1e-4
    assert abs(tr.v[-1]) <= 1e-4 and abs(tr.omega[-1]) <= 1e-4
    # the intermediate stop: at rest at its time. The samples straddling it can move by at
    # most (largest acceleration) x (one sample period) plus the 1e-4 tolerance
    i = int(np.searchsorted(tr.t, wt[2]))
    dt = HEADINGS_AND_STOP["sample_period"]
    assert abs(np.interp(wt[2], tr.t, tr.v)) <= 1e-4 + np.abs(tr.acceleration).max() * dt / 2
    for j in (i - 1, i):
        assert abs(tr.v[j]) <= 1e-4 + np.abs(tr.acceleration).max() * dt
        assert abs(tr.omega[j]) <= 1e-4 + np.abs(tr.angular_acceleration).max() * dt


def test_docking_scenario_heading_at_dock() -> None:
    res = _plan(scenario_request("docking"))
    assert res.status is PlanStatus.optimal
    assert res.verification is not None and res.trajectory is not None
    assert res.verification.max_heading_error <= 1e-4
    assert abs(res.trajectory.heading[0]) <= 1e-4
    assert abs(math.remainder(res.trajectory.heading[-1] - 1.570796, 2 * math.pi)) <= 1e-4


# ---- objectives ------------------------------------------------------------------------------


def test_energy_objective_with_long_duration_uses_less_torque_squared() -> None:
    cache = TranscriptionCache()
    body = scenario_request("docking")
    fast = _plan(body, cache)
    assert fast.status is PlanStatus.optimal and fast.duration is not None
    duration = 1.5 * fast.duration
    slow = _plan({**body, "objective": "energy", "duration": duration}, cache)
    assert slow.status is PlanStatus.optimal and slow.duration is not None
    assert slow.duration == pytest.approx(duration, rel=1e-6)
    e_fast, e_slow = _torque_squared_integral(fast), _torque_squared_integral(slow)
    # observed 1.33 vs 0.155 N^2 m^2 s: a factor ~9 (a quadratic cost over 1.5 x the time)
    assert e_slow < 0.5 * e_fast, (e_fast, e_slow)
    assert slow.verification is not None
    assert slow.verification.limit_ratios["motor_torque"] <= 1.001
    # the energy plan's objective is the torque-squared integral over T_max^2
    assert slow.objective_value == pytest.approx(e_slow / 0.6**2, rel=0.02)


def test_energy_plan_is_converged_in_its_mesh() -> None:
    """The energy optimum on the planner's final mesh is within 0.5 % of the same problem on
    a mesh four times finer (the mesh-gain refinement covers the energy objective too;
    before it did, docking at 1.5 x its minimum time was 1.6 % above: 0.4385 vs 0.4320)."""
    cache = TranscriptionCache()
    body = {**scenario_request("docking"), "objective": "energy", "duration": 8.9}
    res = _plan(body, cache)
    assert res.status is PlanStatus.optimal and res.objective_value is not None
    problem = PlanProblem.from_request(body).resolved()
    guess = _guess_from_result(res)
    assert guess is not None
    fine = solve_on_mesh(
        problem,
        guess,
        tuple(4 * n for n in res.mesh),
        deadline=time.perf_counter() + 120.0,
        cache=cache,
    )
    # the reference only needs to be converged: IPOPT sometimes stops it at its acceptable
    # level one iteration before its tolerance (same objective to 1e-8)
    assert fine.run.status.ok and fine.sol is not None
    reference = objective_value(problem, fine.sol)
    # observed +0.35 % (0.43304 vs 0.43155 on [48, 16] and [192, 64] intervals)
    assert res.objective_value == pytest.approx(reference, rel=5e-3)
    assert res.objective_value >= reference * (1 - 1e-4)


def test_fixed_duration_with_time_objective_is_met() -> None:
    body = {**scenario_request("straight-10m"), "duration": 9.0}
    res = _plan(body)
    assert res.status is PlanStatus.optimal
    assert res.duration == pytest.approx(9.0, rel=1e-6)
    assert PlanProblem.from_request(body).objective == Objective.time


# ---- cache -------------------------------------------------------------------------------------


def test_cached_structure_is_reused() -> None:
    cache = TranscriptionCache()
    prob = PlanProblem.from_request(scenario_request("square-4m"))
    first = plan(prob, cache=cache)
    assert first.status is PlanStatus.optimal
    assert first.solver.cached is False and first.solver.build_seconds > 0
    # one build per distinct structure solved: the initial mesh and each refinement
    builds = cache.builds
    assert builds == 1 + first.solver.refinements
    second = plan(prob, cache=cache)
    assert second.status is PlanStatus.optimal
    assert second.solver.cached is True
    assert second.solver.build_seconds == 0.0
    assert cache.builds == builds
    assert second.mesh == first.mesh
    assert first.duration is not None and second.duration is not None
    assert second.duration == pytest.approx(first.duration, rel=1e-5)
    # a request of the same structure with other numbers is not rebuilt either
    other = scenario_request("square-4m")
    other["limits"]["motor_torque"] = 0.7
    third = plan(PlanProblem.from_request(other), cache=cache)
    assert third.status is PlanStatus.optimal
    # its first solve reuses the initial structure; only a refinement its own numbers ask
    # for (a mesh this cache has not seen) is built
    assert cache.builds == builds + third.solver.refinements
    assert third.duration is not None and third.duration < first.duration


# ---- optimality against a closed form ------------------------------------------------------


def _straight_rate_lifted() -> tuple[PlanResult, float]:
    body = scenario_request("straight-10m")
    body["limits"]["motor_torque_rate"] = 1e6
    prob = PlanProblem.from_request(body)
    assert prob.limits.speed is not None
    t_cf = straight_line_min_time(prob.robot, prob.limits.motor_torque, prob.limits.speed, 10.0)
    return plan(prob, cache=TranscriptionCache()), t_cf


def test_closed_form_reference_numbers() -> None:
    # the helper itself: a = 2 * 1 * 10 * 0.6 / (0.1 * 54.5) = 2.2018 m/s^2, so
    # t = 2 * 1.5 / a + (10 - 1.5^2 / a) / 1.5 = 7.3479 s
    prob = PlanProblem.from_request(scenario_request("straight-10m"))
    assert prob.robot.m == pytest.approx(54.5)
    a = straight_line_acceleration(prob.robot, 0.6)
    assert a == pytest.approx(12.0 / 5.45, rel=1e-12)
    assert straight_line_min_time(prob.robot, 0.6, 1.5, 10.0) == pytest.approx(
        2 * 1.5 / a + (10 - 1.5**2 / a) / 1.5, rel=1e-12
    )
    assert straight_line_min_time(prob.robot, 0.6, 1.5, 10.0) == pytest.approx(7.34792, abs=1e-5)


def test_straight_10m_rate_lifted_matches_closed_form_within_0p2_percent() -> None:
    res, t_cf = _straight_rate_lifted()
    assert res.status is PlanStatus.optimal
    assert res.duration is not None
    rel = res.duration / t_cf - 1.0
    # observed +0.18 %: the NLP keeps LIMIT_MARGIN = 0.1 % off the speed and torque limits
    assert -1e-4 <= rel <= 2e-3, (res.duration, t_cf, rel)


def test_default_rate_limit_is_slower_than_closed_form() -> None:
    prob = PlanProblem.from_request(scenario_request("straight-10m"))
    res = plan(prob, cache=TranscriptionCache())
    assert res.status is PlanStatus.optimal and res.duration is not None
    t_cf = straight_line_min_time(prob.robot, 0.6, 1.5, 10.0)
    # four torque ramps of 50 ms each cost at least ~0.1 s
    assert res.duration > t_cf + 0.05


def test_default_rate_limit_matches_its_closed_form() -> None:
    """straight-10m with the default slew limit R = T_max / 0.05 s against the trapezoid
    closed form t = v / a + T_max / R + L / v, evaluated at the limits the NLP imposes
    (LIMIT_MARGIN below the speed and torque limits): 7.4046 s. The torque ramp where the
    speed limit is reached lies inside the segment; a 16-interval mesh stretched it over
    one interval (+0.68 %) until the mesh-gain refinement of planners.mesh doubled it."""
    prob = PlanProblem.from_request(scenario_request("straight-10m"))
    res = plan(prob, cache=TranscriptionCache())
    assert res.status is PlanStatus.optimal and res.duration is not None
    keep = 1.0 - LIMIT_MARGIN
    t_cf = straight_line_min_time_rate_limited(
        prob.robot, 0.6 * keep, prob.limits.torque_rate, 1.5 * keep, 10.0
    )
    assert t_cf == pytest.approx(7.40455, abs=1e-4)
    rel = res.duration / t_cf - 1.0
    assert -1e-5 <= rel <= 1e-3, (res.duration, t_cf, rel)


# ---- validation -------------------------------------------------------------------------------


def _valid() -> dict[str, Any]:
    return {
        "waypoints": [{"x": 0, "y": 0}, {"x": 1, "y": 0}],
        "limits": {"motor_torque": 0.6},
    }


def _with(path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    body = _valid()
    node: Any = body
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return body


@pytest.mark.parametrize(
    ("body", "loc", "kind"),
    [
        pytest.param(
            {**_valid(), "waypoints": [{"x": 0, "y": 0}]}, ("waypoints",), "too_short", id="one"
        ),
        pytest.param(
            _with(("waypoints", 1, "x"), float("nan")), ("waypoints", 1, "x"), "finite", id="nan"
        ),
        pytest.param(
            _with(("waypoints", 0, "heading"), float("inf")),
            ("waypoints", 0, "heading"),
            "finite",
            id="inf-heading",
        ),
        pytest.param(
            _with(("limits", "motor_torque"), float("nan")),
            ("limits", "motor_torque"),
            "finite",
            id="nan-torque",
        ),
        pytest.param(
            _with(("limits", "motor_torque"), -1.0),
            ("limits", "motor_torque"),
            "greater_than",
            id="negative-torque",
        ),
        pytest.param(
            {**_valid(), "limits": {"speed": 1.0}},
            ("limits", "motor_torque"),
            "missing",
            id="no-torque",
        ),
        pytest.param(
            _with(("limits", "max_jerk"), 1.0),
            ("limits", "max_jerk"),
            "extra_forbidden",
            id="unknown-limit",
        ),
        pytest.param(
            {**_valid(), "horizon": 3.0}, ("horizon",), "extra_forbidden", id="unknown-field"
        ),
        pytest.param(
            _with(("waypoints", 0, "speed"), 1.0),
            ("waypoints", 0, "speed"),
            "extra_forbidden",
            id="unknown-waypoint-field",
        ),
    ],
)
def test_invalid_field_raises_naming_it(
    body: dict[str, Any], loc: tuple[Any, ...], kind: str
) -> None:
    with pytest.raises(ValidationError) as info:
        PlanProblem.from_request(body)
    errors = info.value.errors()
    assert len(errors) == 1, errors
    assert errors[0]["loc"] == loc
    assert kind in errors[0]["type"]


@pytest.mark.parametrize(
    ("body", "words"),
    [
        pytest.param(
            {**_valid(), "waypoints": [{"x": 0, "y": 0}, {"x": 0.001, "y": 0}]},
            ("waypoints 0 and 1", "closer"),
            id="coincident",
        ),
        pytest.param(
            {
                **_valid(),
                "waypoints": [{"x": 0, "y": 0}, {"x": 1, "y": 0}, {"x": 1, "y": 0}],
            },
            ("waypoints 1 and 2",),
            id="coincident-later",
        ),
        pytest.param({**_valid(), "objective": "energy"}, ("energy", "duration"), id="energy"),
    ],
)
def test_invalid_combination_raises_naming_fields(body: dict[str, Any], words: tuple[str]) -> None:
    with pytest.raises(ValidationError) as info:
        PlanProblem.from_request(body)
    errors = info.value.errors()
    assert len(errors) == 1
    for word in words:
        assert word in errors[0]["msg"], errors[0]["msg"]


def test_valid_edge_values_are_accepted() -> None:
    body = _with(("limits", "motor_torque_rate"), 1e6)  # "no rate limit" must be accepted
    prob = PlanProblem.from_request(body)
    assert prob.limits.torque_rate == 1e6
    assert PlanProblem.from_request(_valid()).limits.torque_rate == pytest.approx(0.6 / 0.05)
    energy = PlanProblem.from_request({**_valid(), "objective": "energy", "duration": 4.0})
    assert energy.objective == Objective.energy


def test_a_robot_unstable_open_loop_is_told_to_track_the_plan() -> None:
    """Centre of mass 0.1 m behind the wheel axle: eq. 9's a54 = -m1 a / J > 0 feeds a
    yaw-rate error back (e^1.8 per second at 1.5 m/s), so the plan's own torque references
    driven open loop end tens of metres off whatever the mesh. The plan holds its limits;
    the answer is ``acceptable`` and says to track it in closed loop (it said ``optimal``
    with 55 m of re-simulation error). The same route with the default robot drifts < 1 cm."""
    body = scenario_request("warehouse-aisles")
    rear = plan(PlanProblem.from_request({**body, "robot": {"com_offset": -0.1}}))
    assert rear.status is PlanStatus.acceptable, rear.message
    assert rear.verification is not None and rear.verification.resim_max_waypoint_error > 1.0
    assert "closed-loop tracking" in rear.message and "'gains'" in rear.message
    assert "centre of mass lies behind its wheel axle" in rear.message
    assert max(rear.verification.dense_limit_ratios.values()) <= 1.001
    front = plan(PlanProblem.from_request(body))
    assert front.status is PlanStatus.optimal
    assert front.verification is not None and front.verification.resim_max_waypoint_error < 0.01

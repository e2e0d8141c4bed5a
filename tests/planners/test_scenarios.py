"""Every public scenario of ``examples/scenarios/`` solves to ``optimal`` within its limits.

Each scenario is solved once per test session (fresh solver cache, so the result does not
depend on what else ran before) and shared by the checks below. Known shortfalls against the
planner's targets (docs/planner.md) are strict xfails whose reason states the observed
number: if the planner improves, the xfail turns into a failure and should be removed.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from model.kinematics import window_inconsistency
from planners import PlanProblem, PlanResult, PlanStatus, plan
from planners.checks import CONSISTENCY_TOLERANCE, CONSISTENCY_WINDOW
from planners.transcription import TranscriptionCache
from tests.planners.helpers import scenario_names, scenario_request

TORQUE_RATIO_MAX = 1.001  # returned torque samples within 1.001 x limit
RESIM_ERROR_MAX = 0.01  # m, open-loop re-simulation at waypoints and goal
SLOW = {"long-route-30"}

#: observed on 2026-12-12 against planners/ at commit a8a89f3, see the reasons
KNOWN_TORQUE: dict[str, str] = {}
KNOWN_DENSE_TORQUE: dict[str, str] = {}
KNOWN_REPEAT: dict[str, str] = {}
KNOWN_RESIM: dict[str, str] = {}


def _params(known: dict[str, str]) -> list[object]:
    out: list[object] = []
    for name in scenario_names():
        marks: list[pytest.MarkDecorator] = []
        if name in SLOW:
            marks.append(pytest.mark.slow)
        if name in known:
            marks.append(pytest.mark.xfail(reason=known[name], strict=True))
        out.append(pytest.param(name, marks=marks, id=name))
    return out


@cache
def _problem(name: str) -> PlanProblem:
    return PlanProblem.from_request(scenario_request(name))


@cache
def _cache(name: str) -> TranscriptionCache:
    return TranscriptionCache()


@cache
def _solved(name: str) -> PlanResult:
    return plan(_problem(name), cache=_cache(name))


def test_scenario_suite_is_complete() -> None:
    assert len(scenario_names()) == 8
    assert "straight-10m" in scenario_names()


@pytest.mark.parametrize("name", _params({}))
def test_scenario_solves_to_optimal(name: str) -> None:
    res = _solved(name)
    assert res.status is PlanStatus.optimal, (res.status, res.message)
    assert res.diagnosis is None
    assert res.duration is not None and res.duration > 0
    assert res.trajectory is not None and res.torques is not None
    assert res.verification is not None
    assert len(res.mesh) == len(_problem(name).waypoints) - 1
    assert res.solver.iterations > 0


@pytest.mark.parametrize("name", _params(KNOWN_TORQUE))
def test_scenario_torque_within_limit(name: str) -> None:
    res = _solved(name)
    assert res.verification is not None and res.torques is not None
    ratio = res.verification.limit_ratios["motor_torque"]
    assert ratio <= TORQUE_RATIO_MAX, ratio
    # the verification reports what the torque samples themselves show
    tmax = _problem(name).limits.motor_torque
    own = max(np.abs(res.torques.left).max(), np.abs(res.torques.right).max()) / tmax
    assert own == pytest.approx(ratio, rel=1e-12)


@pytest.mark.parametrize("name", _params(KNOWN_DENSE_TORQUE))
def test_scenario_dense_torque_within_limit(name: str) -> None:
    # the returned samples are projected within the limit by construction: eq. (15) on the
    # collocation polynomials between mesh points is the check that can fail
    res = _solved(name)
    assert res.verification is not None
    ratio = res.verification.dense_limit_ratios["motor_torque"]
    assert ratio <= TORQUE_RATIO_MAX, ratio


@pytest.mark.parametrize("name", _params({}))
def test_scenario_other_limits_within_limit(name: str) -> None:
    res = _solved(name)
    assert res.verification is not None and res.trajectory is not None
    ratios = res.verification.limit_ratios
    assert "speed" in ratios  # every scenario sets a speed limit
    for field, ratio in ratios.items():
        if field != "motor_torque":  # checked (and known to fail once) above
            assert ratio <= TORQUE_RATIO_MAX, (field, ratio)
    v_max = _problem(name).limits.speed
    assert v_max is not None
    assert np.abs(res.trajectory.v).max() <= v_max * TORQUE_RATIO_MAX


@pytest.mark.parametrize("name", _params(KNOWN_RESIM))
def test_scenario_resimulation_within_1cm(name: str) -> None:
    res = _solved(name)
    assert res.verification is not None
    assert res.verification.resim_max_waypoint_error <= RESIM_ERROR_MAX
    assert res.verification.resim_final_error <= RESIM_ERROR_MAX


@pytest.mark.parametrize("name", _params({}))
def test_scenario_trajectory_samples_are_consistent(name: str) -> None:
    res = _solved(name)
    prob = _problem(name)
    tr, tq = res.trajectory, res.torques
    assert tr is not None and tq is not None and res.waypoint_times is not None
    assert res.duration is not None
    # sampled at the default 0.01 s period, the last sample exactly at the end
    assert tr.t[0] == 0.0 and tr.t[-1] == res.duration
    assert np.all(np.diff(tr.t) <= prob.sample_period * (1 + 1e-9))
    assert np.all(np.diff(tr.t) > 0)
    np.testing.assert_array_equal(tq.t, tr.t)
    # starts and ends at rest at the first and last waypoint
    start, goal = prob.waypoints[0], prob.waypoints[-1]
    assert math.hypot(tr.x[0] - start.x, tr.y[0] - start.y) <= 1e-6
    assert math.hypot(tr.x[-1] - goal.x, tr.y[-1] - goal.y) <= 1e-6
    assert abs(tr.v[0]) <= 1e-6 and abs(tr.v[-1]) <= 1e-6
    # waypoint times increase and the path passes every waypoint at its time
    wt = np.asarray(res.waypoint_times)
    assert wt[0] == 0.0 and wt[-1] == pytest.approx(res.duration, rel=1e-12)
    assert np.all(np.diff(wt) > 0)
    for k, w in enumerate(prob.waypoints):
        x = np.interp(wt[k], tr.t, tr.x)
        y = np.interp(wt[k], tr.t, tr.y)
        # linear interpolation between 0.01 s samples: at most v^2 kappa dt^2 / 8 ~ 1e-4 m
        assert math.hypot(x - w.x, y - w.y) <= 2e-3, (k, x, y)
    # motor speeds are the gear ratio times the wheel speeds
    n = prob.robot.gear_ratio
    np.testing.assert_allclose(tr.motor_speed_left, n * tr.wheel_speed_left, rtol=1e-12)
    np.testing.assert_allclose(tr.motor_speed_right, n * tr.wheel_speed_right, rtol=1e-12)


@pytest.mark.parametrize("name", _params({}))
def test_scenario_samples_follow_their_own_kinematics(name: str) -> None:
    """Positions agree with the integral of the plan's own V (cos psi, sin psi) to 1.5 mm
    over every 0.5 s (what a tracking controller can reach at best; the tracking bound is 2 mm)."""
    tr = _solved(name).trajectory
    assert tr is not None
    _, d = window_inconsistency(tr.t, tr.x, tr.y, tr.heading, tr.v, CONSISTENCY_WINDOW)
    assert float(d.max()) <= CONSISTENCY_TOLERANCE * (1 + 1e-6), float(d.max())


@pytest.mark.parametrize("name", _params(KNOWN_REPEAT))
def test_scenario_repeat_is_served_from_the_cache(name: str) -> None:
    first = _solved(name)
    builds = _cache(name).builds
    assert builds <= first.solver.solves
    # the repeat solves the whole route as one NLP on the mesh the first call ended on; a
    # first call that refined locally never built that NLP, so the first repeat may build
    # it, and the second the same NLP's warm-start solver; later repeats only solve, from
    # the previous repeat's converged point (1-2 IPOPT iterations)
    again = plan(_problem(name), cache=_cache(name))
    plan(_problem(name), cache=_cache(name))
    assert _cache(name).builds <= builds + 2
    builds = _cache(name).builds
    again = plan(_problem(name), cache=_cache(name))
    assert again.status is PlanStatus.optimal
    assert again.solver.cached is True
    assert again.solver.iterations <= 3, again.solver.iterations
    assert _cache(name).builds == builds
    assert again.mesh == first.mesh
    assert first.duration is not None and again.duration is not None
    # the first call repaired segments locally (the rest of the plan held), the repeat
    # solves the whole route on the remembered mesh at once: the same plan up to what the
    # local repairs leave on the table (observed up to 0.14 %, staircase-tight), and the
    # repeat is never worse
    assert again.duration == pytest.approx(first.duration, rel=2e-3)
    assert again.duration <= first.duration * (1 + 1e-4)

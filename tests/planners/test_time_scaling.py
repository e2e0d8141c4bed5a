"""A plan slowed down uniformly (:mod:`planners.time_scaling`) and its use on a plan still over
a limit after refinement (:func:`planners.solve._slowed`).

The physics: driving the same path k times slower divides the speeds by k and, for a robot
without dissipation, the eq. (15) torques exactly by k^2 (inertial and gyroscopic terms are
quadratic in the path speed); the kinematics x' = V cos psi etc. hold as before.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import planners.solve as solve_module
from examples.warehouse_routes import warehouse_route
from planners import PlanProblem, PlanStatus, plan
from planners.checks import dense_limits, inconsistent_segments, reference_torques, sampled
from planners.fallback import stop_and_turn
from planners.solve import MAX_SLOW_DOWN, _slowed
from planners.time_scaling import slowed_down
from planners.transcription import TranscriptionCache
from tests.planners.helpers import SCENARIO_DIR

K = 1.25


def _problem(name: str, **changes: object) -> PlanProblem:
    """Scenario ``name`` with ``changes``: ``section__field`` in a section of the request
    (``limits__speed``), other names at its top level."""
    with (SCENARIO_DIR / f"{name}.json").open(encoding="utf-8") as f:
        body = json.load(f)["request"]
    for key, value in changes.items():
        section, _, field = key.partition("__")
        if field:
            body[section] = {**body.get(section, {}), field: value}
        else:
            body[key] = value
    return PlanProblem.from_request(body).resolved()


def test_slowing_down_stretches_time_and_divides_speeds_and_lossless_torques() -> None:
    """Square-4m's stop-and-turn plan for a robot without dissipation, k = 1.25: at t' = k t
    the same position and heading, V / k and omega / k, the eq. (15) torques / k^2, the
    waypoint times x k; the kinematics still consistent."""
    problem = _problem("square-4m", robot__viscous_friction=0.0, robot__rolling_resistance=0.0)
    sol = stop_and_turn(problem)
    slow = slowed_down(problem, sol, K)
    assert slow.duration == pytest.approx(K * sol.duration, rel=1e-12)
    np.testing.assert_allclose(slow.waypoint_times, K * sol.waypoint_times, rtol=1e-12)
    t = sol.dense_times(7)[1:-1]  # inside the plan (t = 0 takes zdot from eq. (9))
    z, zdot = sampled(problem, sol, t)
    zk, zkdot = sampled(problem, slow, K * t)
    np.testing.assert_allclose(zk[:, 0:3], z[:, 0:3], atol=1e-12)
    np.testing.assert_allclose(zk[:, 3:5], z[:, 3:5] / K, atol=1e-12)
    np.testing.assert_allclose(zkdot[:, 0:3], zdot[:, 0:3] / K, atol=1e-12)
    torque = reference_torques(problem, z, zdot)
    np.testing.assert_allclose(reference_torques(problem, zk, zkdot), torque / K**2, atol=1e-12)
    assert np.max(np.abs(torque)) > 0.5 * problem.limits.motor_torque  # a real test
    assert not inconsistent_segments(problem, slow)
    with pytest.raises(ValueError):
        slowed_down(problem, sol, 0.99)


@pytest.mark.parametrize(
    ("limit", "value"),
    [("motor_torque", 0.88), ("speed", 0.965)],
    ids=["torque", "speed"],
)
def test_a_plan_over_a_limit_is_slowed_until_every_limit_holds(limit: str, value: float) -> None:
    """Stop-and-turn rides 90 % of the torque and 98 % of the speed limit; against a limit
    tightened under that it is over by 2.3 % and 1.6 %. Slowed down, every limit holds on the
    dense grid, at a factor no larger than the excess needs (the speed limit's ratio falls as
    1/k, the torque's about as 1/k^2)."""
    loose = _problem("square-4m")
    sol = stop_and_turn(loose)
    bound = getattr(loose.limits, limit) * value
    tight = _problem("square-4m", **{f"limits__{limit}": bound})
    over = dense_limits(tight, sol)
    r = over.ratios[limit]
    assert r > 1.01
    got = _slowed(tight, sol, over)
    assert got is not None
    k, slow, checked = got
    assert 1.0 < k <= r * 1.001
    assert max(checked.dense.ratios.values()) <= 1.001
    assert slow.duration == pytest.approx(k * sol.duration, rel=1e-12)


def test_slowing_down_is_not_tried_where_it_cannot_help() -> None:
    """An excess beyond MAX_SLOW_DOWN, a fixed duration and a start state keep the plan (the
    same plans slowed down where nothing forbids it: the test can fail)."""
    loose = _problem("square-4m")
    sol = stop_and_turn(loose)
    speed = loose.limits.speed
    assert speed is not None
    far = _problem("square-4m", limits__speed=speed * 0.98 / (MAX_SLOW_DOWN + 0.01))
    assert _slowed(far, sol, dense_limits(far, sol)) is None
    tight = {"limits__speed": speed * 0.97}
    near = _problem("square-4m", **tight)
    assert _slowed(near, sol, dense_limits(near, sol)) is not None
    fixed = _problem("square-4m", objective="energy", duration=1.2 * sol.duration, **tight)
    assert _slowed(fixed, sol, dense_limits(fixed, sol)) is None
    held = _problem("square-4m", start={"torque_left": 0.01, "torque_right": 0.01}, **tight)
    assert held.start_vector() is not None
    assert _slowed(held, sol, dense_limits(held, sol)) is None


def test_plan_without_repairs_answers_its_first_plan_slowed_down(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A 10-waypoint warehouse route whose first plan passes the torque limit between its
    mesh points by 0.2 % next to a stop (its repair makes it optimal). With the repairs
    taken away, plan() answers that first plan slowed down, every limit within 1.001 on the
    samples and between them, the message naming the excess and the slow-down."""
    problem = PlanProblem.from_request(warehouse_route(10, 6014))
    repaired = plan(problem, cache=TranscriptionCache(), processes=1)
    assert repaired.status is PlanStatus.optimal and repaired.duration is not None
    monkeypatch.setattr(solve_module, "MAX_REFINEMENTS", 0)
    monkeypatch.setattr(solve_module, "_tighten", lambda asm, checked: set())
    res = plan(problem, cache=TranscriptionCache(), processes=1)
    assert res.status is PlanStatus.acceptable
    assert "the optimised plan exceeds: motor_torque x1.00" in res.message
    assert "% slower (every time x1.00" in res.message
    ver = res.verification
    assert ver is not None and res.duration is not None
    assert max(ver.dense_limit_ratios.values()) <= 1.001
    assert max(ver.limit_ratios.values()) <= 1.001
    assert ver.resim_max_waypoint_error <= 0.01
    # slower than the repaired plan, by about the slow-down (the first plan is a little
    # faster than the repaired one: it rode the limit a little too hard)
    assert 1.0 < res.duration / repaired.duration < 1.005

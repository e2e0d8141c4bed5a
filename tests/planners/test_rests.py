"""A stop of a forward-only plan is a minimum of the speed: V = 0 and Vdot = 0 there.

Eq. (9) at rest (V = omega = 0, where the friction terms vanish) gives
Vdot = m4 eta n (T_L + T_R), so the torques at a rest sum to zero; the NLP's rest term
(:mod:`planners.transcription`, :data:`planners.bounds.REST_WEIGHT`) holds them there. Before
it, on new warehouse routes at 0.5 m/s the NLP ended its braking at the last interval's
second Radau point with T_L + T_R = 0.12-0.26 N m at the stop, and the cubic of V dipped to
-0.5..-5.8 mm/s between that point and the stop (route seed 7307 ended `optimal` with its
samples at -1.41 mm/s).
"""

from __future__ import annotations

import numpy as np
import pytest

from examples.warehouse_routes import warehouse_route
from model import default_robot
from model.dynamics import functions
from planners import PlanProblem, plan
from planners.bounds import REST_WEIGHT, rest_weights
from planners.checks import DENSE_TOLERANCE, sampled
from planners.guess import initial_guess
from planners.mesh import mesh_intervals
from planners.solve import solve_on_mesh
from planners.transcription import Layout, TranscriptionCache


def _slow_route(seed: int, allow_reverse: bool = False) -> PlanProblem:
    body = warehouse_route(10, seed=seed)
    body["limits"]["motor_torque"] = 0.6
    body["limits"]["speed"] = 0.5
    body["allow_reverse"] = allow_reverse
    return PlanProblem.from_request(body)


def test_eq9_at_rest_accelerates_by_the_torque_sum_alone() -> None:
    """Vdot at rest is proportional to T_L + T_R (zero for T_L = -T_R, whatever the
    difference), omegadot to T_R - T_L: the model fact the rest term rests on."""
    robot = default_robot()
    p = robot.vector()
    f = functions()["f_motor"]
    rest = np.array([1.0, -2.0, 0.7, 0.0, 0.0])
    for diff in (0.0, 0.3, 0.6):
        sdot = np.asarray(f(rest, [-diff, diff], p)).ravel()
        assert sdot[3] == pytest.approx(0.0, abs=1e-12)
        assert (diff == 0.0) == (abs(sdot[4]) < 1e-12)
    push = np.asarray(f(rest, [0.2, 0.2], p)).ravel()[3]
    assert push == pytest.approx(2 * np.asarray(f(rest, [0.1, 0.1], p)).ravel()[3], rel=1e-12)
    assert push > 0.0


def test_rest_weights_mark_the_intervals_that_end_at_an_interior_stop() -> None:
    problem = _slow_route(7307)
    stops = [k for k, w in enumerate(problem.waypoints[:-1]) if w.stop]
    assert stops, "the route has an interior stop"
    layout = Layout((4,) * (len(problem.waypoints) - 1))
    w = rest_weights(problem, layout)
    ends = np.cumsum(layout.intervals) - 1
    expected = np.zeros(layout.n_intervals)
    expected[ends[[k - 1 for k in stops]]] = REST_WEIGHT
    np.testing.assert_array_equal(w, expected)
    reverse = _slow_route(7307, allow_reverse=True)
    assert not np.any(rest_weights(reverse, layout))


@pytest.mark.parametrize("seed", [7300, 7307])
def test_the_torques_sum_to_zero_at_a_stop_and_the_speed_stays_forward(seed: int) -> None:
    """On the first solve of a slow route (no refinement to hide it), every interior stop's
    torques sum to within 3 % of T_max (they were 20-43 % without the rest term), and V
    stays >= 0 on the dense grid within a tenth of the dense check's tolerance."""
    problem = _slow_route(seed)
    guess = initial_guess(problem)
    out = solve_on_mesh(
        problem,
        guess,
        mesh_intervals(problem),
        deadline=float("inf"),
        cache=TranscriptionCache(),
    )
    assert out.ok and out.sol is not None
    sol = out.sol
    bp = sol.layout.boundary_points()
    t_max = problem.limits.motor_torque
    for k, wpt in enumerate(problem.waypoints[1:-1], start=1):
        if wpt.stop:
            T = sol.Z[bp[k], 5:7]
            assert abs(T[0] + T[1]) <= 0.03 * t_max, (k, T)
    z, _ = sampled(problem, sol, sol.dense_times())
    v_max = problem.limits.speed
    assert v_max is not None
    assert z[:, 3].min() >= -0.1 * DENSE_TOLERANCE * v_max


@pytest.mark.parametrize("seed", [7300, 7307])
def test_slow_plans_never_reverse_before_a_stop(seed: int) -> None:
    res = plan(_slow_route(seed), cache=TranscriptionCache())
    assert res.status.ok and res.trajectory is not None, res.message
    assert res.trajectory.v.min() >= -0.1 * DENSE_TOLERANCE * 0.5


def test_a_plan_that_still_reverses_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the rest term, seed 7307's refinement ends with its samples at -1.41 mm/s
    (V >= 0 is no limit ratio): the answer is `acceptable`, and its message names the bound
    and by how much (it was `optimal`)."""
    monkeypatch.setattr("planners.bounds.REST_WEIGHT", 0.0)
    res = plan(_slow_route(7307), cache=TranscriptionCache())
    assert res.trajectory is not None
    assert res.trajectory.v.min() < -DENSE_TOLERANCE * 0.5
    assert res.status.value == "acceptable"
    assert "the forward-only bound V >= 0 by" in res.message, res.message

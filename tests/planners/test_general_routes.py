"""Routes unlike the warehouse grid and the scenario suite: legs in any direction, turns up
to 2.2 rad, and limits drawn per route (``examples/general_routes.py``), among them the
angular-speed, motor-power and motor-speed limits the fleet bench never sets.

Each plan must be one the robot can drive: every limit within 1.001 of its value on the
returned samples, and on the dense check between mesh points wherever the plan says
``optimal`` (an ``acceptable`` plan names each limit it still exceeds there); the waypoints
passed in order; the open-loop re-simulation within 1 cm of every waypoint.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from examples.general_routes import (
    MOTOR_SPEED_RANGE,
    POWER_RANGE,
    SPEED_RANGE,
    TORQUE_RANGE,
    general_route,
)
from planners import PlanProblem, PlanStatus, plan

#: (waypoints, seed) of one route of each limit class, the first of each class among seeds
#: 0.. whose plan takes well under a second here (bench/general_bench.py lists them all)
ROUTES = {
    "torque and speed, corridor": (10, 2),
    "angular speed": (10, 13),
    "motor power": (10, 15),
    "motor speed": (10, 20),
}


@pytest.mark.parametrize("seed", range(200))
def test_every_general_route_is_a_valid_request_of_its_ranges(seed: int) -> None:
    req = general_route(7, seed)
    assert req == general_route(7, seed)  # the same seed, the same request
    problem = PlanProblem.from_request(req)
    lim = problem.limits
    assert TORQUE_RANGE[0] <= lim.motor_torque <= TORQUE_RANGE[1]
    assert lim.speed is None or SPEED_RANGE[0] <= lim.speed <= SPEED_RANGE[1]
    assert lim.motor_power is None or POWER_RANGE[0] <= lim.motor_power <= POWER_RANGE[1]
    assert lim.motor_speed is None or (
        MOTOR_SPEED_RANGE[0] <= lim.motor_speed <= MOTOR_SPEED_RANGE[1]
    )
    assert len(problem.waypoints) == 7


def test_general_routes_differ_from_seed_to_seed() -> None:
    firsts = {general_route(5, s)["waypoints"][1]["x"] for s in range(20)}
    assert len(firsts) == 20


@pytest.mark.parametrize("name", list(ROUTES))
def test_general_route_plan_is_drivable(name: str) -> None:
    n, seed = ROUTES[name]
    problem = PlanProblem.from_request(general_route(n, seed))
    res = plan(problem)
    assert res.status.ok, res.message
    tr, ver = res.trajectory, res.verification
    assert tr is not None and ver is not None and res.waypoint_times is not None
    assert max(ver.limit_ratios.values()) <= 1.001, ver.limit_ratios
    over = {k: v for k, v in ver.dense_limit_ratios.items() if v > 1.001}
    if res.status is PlanStatus.optimal:
        assert not over, ver.dense_limit_ratios
    else:
        for family in over:
            assert family in res.message, (over, res.message)
    assert ver.resim_max_waypoint_error <= 0.01
    assert ver.max_stop_speed <= 1e-6
    assert np.all(np.diff(res.waypoint_times) > 0)
    for k, w in enumerate(problem.waypoints):
        i = int(np.argmin(np.abs(tr.t - res.waypoint_times[k])))
        assert math.hypot(tr.x[i] - w.x, tr.y[i] - w.y) <= 0.02
    # the limits this route sets are the ones verified
    for field, value in problem.limits.model_dump().items():
        if field in ("speed", "angular_speed", "motor_power", "motor_speed") and value:
            assert field in ver.limit_ratios, (field, ver.limit_ratios)

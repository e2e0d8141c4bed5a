"""Random general routes: requests unlike the warehouse grid, drawn from a seed.

Where :mod:`examples.warehouse_routes` walks an aisle grid with the fleet's default limits,
these routes probe what a planner meets from other users: legs of ``LEG_MIN``-``LEG_MAX`` m
in any direction, turns of up to ``MAX_TURN`` rad either way at every interior waypoint,
stops (``STOP_PROBABILITY`` each), a corridor on some routes, a goal heading on some, and
limits drawn per route:

- ``motor_torque`` uniform in ``TORQUE_RANGE`` [N m] (always given);
- ``speed`` uniform in ``SPEED_RANGE`` [m/s] with probability ``SPEED_PROBABILITY``;
- ``angular_speed`` in ``ANGULAR_RANGE`` [rad/s], ``motor_power`` in ``POWER_RANGE`` [W] and
  ``motor_speed`` in ``MOTOR_SPEED_RANGE`` [rad/s], each with its own probability.

The same (n, seed) always gives the same request; every request is valid for
:class:`planners.PlanProblem` (the default robot). Used by ``bench/general_bench.py`` and by
tests that must not be tuned on the warehouse grid or the scenario suite.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

LEG_MIN = 0.6  # m
LEG_MAX = 8.0  # m
MAX_TURN = 2.2  # rad, either way, at each interior waypoint
STOP_PROBABILITY = 0.1
CORRIDOR_PROBABILITY = 0.3
CORRIDOR_HALF_WIDTHS = (0.4, 0.75, 1.5)  # m
GOAL_HEADING_PROBABILITY = 0.2
TORQUE_RANGE = (0.25, 1.2)  # N m
SPEED_PROBABILITY = 0.8
SPEED_RANGE = (0.6, 2.2)  # m/s
ANGULAR_PROBABILITY = 0.3
ANGULAR_RANGE = (0.8, 3.0)  # rad/s
POWER_PROBABILITY = 0.3
POWER_RANGE = (20.0, 120.0)  # W per motor
MOTOR_SPEED_PROBABILITY = 0.2
MOTOR_SPEED_RANGE = (150.0, 400.0)  # rad/s


def general_route(n_waypoints: int, seed: int) -> dict[str, Any]:
    """The plan request of a random general route with ``n_waypoints`` (>= 2) waypoints."""
    if n_waypoints < 2:
        raise ValueError("a route needs at least two waypoints")
    rng = np.random.default_rng([n_waypoints, seed, 7])
    x, y = 0.0, 0.0
    heading = float(rng.uniform(-math.pi, math.pi))
    waypoints: list[dict[str, Any]] = [{"x": x, "y": y}]
    for k in range(n_waypoints - 1):
        if k > 0:
            heading += float(rng.uniform(-MAX_TURN, MAX_TURN))
        length = float(rng.uniform(LEG_MIN, LEG_MAX))
        x += length * math.cos(heading)
        y += length * math.sin(heading)
        waypoints.append({"x": round(x, 3), "y": round(y, 3)})
    for wpt in waypoints[1:-1]:
        if rng.random() < STOP_PROBABILITY:
            wpt["stop"] = True
    limits: dict[str, float] = {"motor_torque": round(float(rng.uniform(*TORQUE_RANGE)), 3)}
    if rng.random() < SPEED_PROBABILITY:
        limits["speed"] = round(float(rng.uniform(*SPEED_RANGE)), 2)
    if rng.random() < ANGULAR_PROBABILITY:
        limits["angular_speed"] = round(float(rng.uniform(*ANGULAR_RANGE)), 2)
    if rng.random() < POWER_PROBABILITY:
        limits["motor_power"] = round(float(rng.uniform(*POWER_RANGE)), 1)
    if rng.random() < MOTOR_SPEED_PROBABILITY:
        limits["motor_speed"] = round(float(rng.uniform(*MOTOR_SPEED_RANGE)), 1)
    request: dict[str, Any] = {"waypoints": waypoints, "limits": limits}
    if rng.random() < CORRIDOR_PROBABILITY:
        request["corridor"] = float(rng.choice(CORRIDOR_HALF_WIDTHS))
    if rng.random() < GOAL_HEADING_PROBABILITY:
        waypoints[-1]["heading"] = round(float(rng.uniform(-3.0, 3.0)), 3)
    return request

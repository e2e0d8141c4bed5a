"""Random warehouse routes: the requests a fleet sends, drawn from a seed.

A route walks an aisle grid: every leg runs along x or y, 1-6 m long (in steps of 0.1 m),
with a 90-degree turn (left or right at random) at every interior waypoint. Some interior
waypoints are stops (a pick or a drop, probability ``STOP_PROBABILITY`` each); some routes
have a corridor (the aisle's half-width, ``CORRIDOR_PROBABILITY``) and some a heading at the
goal (docking, ``GOAL_HEADING_PROBABILITY``). The limits are those of a fleet's default
robot: ``motor_torque`` 0.6 N m and ``speed`` 1.5 m/s. The same (n, seed) always gives the
same route; different seeds give routes the planner has never seen.

Used by ``bench/fleet_bench.py`` and by tests that must not be tuned on the scenario suite.
"""

from __future__ import annotations

from typing import Any

import numpy as np

LEG_MIN = 1.0  # m
LEG_MAX = 6.0  # m
STOP_PROBABILITY = 0.1
CORRIDOR_PROBABILITY = 0.3
CORRIDOR_HALF_WIDTHS = (0.5, 0.75, 1.0)  # m
GOAL_HEADING_PROBABILITY = 0.2
LIMITS = {"motor_torque": 0.6, "speed": 1.5}

_DIRECTIONS = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))


def warehouse_route(n_waypoints: int, seed: int) -> dict[str, Any]:
    """The plan request of a random warehouse route with ``n_waypoints`` (>= 2) waypoints."""
    if n_waypoints < 2:
        raise ValueError("a route needs at least two waypoints")
    rng = np.random.default_rng([n_waypoints, seed])
    heading = int(rng.integers(4))
    x, y = float(rng.integers(-20, 21)), float(rng.integers(-20, 21))
    waypoints: list[dict[str, Any]] = [{"x": x, "y": y}]
    for k in range(n_waypoints - 1):
        if k > 0:
            heading = (heading + int(rng.choice([-1, 1]))) % 4
        length = round(float(rng.uniform(LEG_MIN, LEG_MAX)), 1)
        dx, dy = _DIRECTIONS[heading]
        x, y = round(x + dx * length, 3), round(y + dy * length, 3)
        waypoints.append({"x": x, "y": y})
    for wpt in waypoints[1:-1]:
        if rng.random() < STOP_PROBABILITY:
            wpt["stop"] = True
    request: dict[str, Any] = {"waypoints": waypoints, "limits": dict(LIMITS)}
    if rng.random() < CORRIDOR_PROBABILITY:
        request["corridor"] = float(rng.choice(CORRIDOR_HALF_WIDTHS))
    if rng.random() < GOAL_HEADING_PROBABILITY:
        dx, dy = _DIRECTIONS[heading]
        request["waypoints"][-1]["heading"] = float(np.arctan2(dy, dx))
    return request

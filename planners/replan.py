"""The rest of a route from a state reached on it: the request that replans from there.

A robot driving a plan (or tracking it, off the plan by its tracking error) is at position
(x, y), heading psi, speeds (V, omega) and motor torques (T_L, T_R) when an order changes.
The replan starts there: its first waypoint is that position with that heading, then come
the route's waypoints not yet reached (those whose planned arrival time is after the plan
time ``tau`` the robot is at; the next one is dropped when the robot is as good as past it,
:func:`passed`), its start state is (V, omega, T_L, T_R), and a corridor list keeps the entries of
the segments left. Everything else (limits, robot, motor, options) is the original's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planners.problem import MIN_WAYPOINT_SPACING

#: the next waypoint is dropped when the robot is closer to it than this [m] ...
REACHED_DISTANCE = MIN_WAYPOINT_SPACING + 1e-3
#: ... or than it covers in this time [s] at its speed: a replan cannot take effect sooner,
#: and a first segment of a few centimetres at speed is a needle's eye for the NLP (a 2.6 cm
#: one at 1.5 m/s ran 3490 IPOPT iterations into the 60 s limit, bench/replan_bench.py)
REACHED_TIME = 0.05


@dataclass(frozen=True)
class RobotState:
    """Where the robot is: position x, y [m], heading [rad], forward speed v [m/s], yaw
    rate omega [rad/s] and motor torques [N m]."""

    x: float
    y: float
    heading: float
    v: float
    omega: float
    torque_left: float
    torque_right: float

    @classmethod
    def at(
        cls,
        t: float,
        times: ArrayLike,
        states: ArrayLike,
        torque_times: ArrayLike,
        torques: ArrayLike,
    ) -> RobotState:
        """Interpolated at ``t`` [s] from samples: ``states`` (K, 5) = (x, y, psi, V, omega)
        at ``times`` (K,), ``torques`` (M, 2) at ``torque_times`` (M,)."""
        ts, z = np.asarray(times, dtype=float), np.asarray(states, dtype=float)
        tq, T = np.asarray(torque_times, dtype=float), np.asarray(torques, dtype=float)
        s = [float(np.interp(t, ts, z[:, i])) for i in range(5)]
        left, right = (float(np.interp(t, tq, T[:, i])) for i in range(2))
        return cls(s[0], s[1], s[2], s[3], s[4], left, right)


def passed(waypoint: dict[str, Any], state: RobotState) -> bool:
    """Whether the robot in ``state`` is as good as past ``waypoint`` (a plan request's
    waypoint as JSON): closer than :data:`REACHED_DISTANCE` (it is on it), or than the
    distance it covers in :data:`REACHED_TIME` at its speed unless the waypoint asks for a
    stop or a heading there (those the replan must still meet)."""
    near = math.hypot(float(waypoint["x"]) - state.x, float(waypoint["y"]) - state.y)
    if near < REACHED_DISTANCE:
        return True
    if waypoint.get("stop") or waypoint.get("heading") is not None:
        return False
    return near < abs(state.v) * REACHED_TIME


def replan_body(
    body: dict[str, Any], waypoint_times: ArrayLike, tau: float, state: RobotState
) -> dict[str, Any]:
    """The plan request (same keys as ``body``, a plan request as JSON) that plans the rest
    of ``body``'s route from ``state``, reached at plan time ``tau`` [s] of the plan whose
    arrival times at the waypoints are ``waypoint_times`` (S + 1,) [s] (module docstring).
    A fixed ``duration`` becomes the time left, at least 1 % of it."""
    wt = np.asarray(waypoint_times, dtype=float)
    waypoints: list[dict[str, Any]] = list(body["waypoints"])
    if wt.size != len(waypoints):
        raise ValueError("one arrival time per waypoint is needed")
    nxt = min(int(np.searchsorted(wt, tau, side="right")), len(waypoints) - 1)
    nxt = max(nxt, 1)
    rest = waypoints[nxt:]
    if len(rest) > 1 and passed(rest[0], state):
        rest = rest[1:]
    out = {k: v for k, v in body.items() if k not in ("waypoints", "start")}
    out["waypoints"] = [{"x": state.x, "y": state.y, "heading": state.heading}, *rest]
    corridor = body.get("corridor")
    if isinstance(corridor, list):
        out["corridor"] = corridor[len(corridor) - (len(out["waypoints"]) - 1) :]
    if body.get("duration") is not None:
        total = float(body["duration"])
        out["duration"] = max(total - tau, 0.01 * total)
    out["start"] = {
        "v": state.v,
        "omega": state.omega,
        "torque_left": state.torque_left,
        "torque_right": state.torque_right,
    }
    return out


__all__ = ["REACHED_DISTANCE", "REACHED_TIME", "RobotState", "passed", "replan_body"]

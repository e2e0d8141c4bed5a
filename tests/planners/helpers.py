"""Shared helpers of the planner tests: scenario loading and closed-form references."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from model.params import RobotParams

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "examples" / "scenarios"


def scenario_names() -> list[str]:
    """Names (file stems) of every scenario of ``examples/scenarios/``, sorted."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.json"))


def scenario_request(name: str) -> dict[str, Any]:
    """The ``request`` part of scenario ``name`` (a fresh dict each call)."""
    with (SCENARIO_DIR / f"{name}.json").open(encoding="utf-8") as f:
        request: dict[str, Any] = json.load(f)["request"]
    return request


def straight_line_acceleration(robot: RobotParams, motor_torque: float) -> float:
    """a = 2 eta n T_max / (r m) [m/s^2]: both motors at the torque limit on a straight line,
    m the lumped mass of eq. (8) (rotor and wheel spin inertia included)."""
    return (
        2.0
        * robot.gear_efficiency
        * robot.gear_ratio
        * motor_torque
        / (robot.wheel_radius * robot.m)
    )


def straight_line_min_time(
    robot: RobotParams, motor_torque: float, speed: float, length: float
) -> float:
    """Closed-form rest-to-rest minimum time over ``length`` [m] without a torque-rate limit:
    accelerate at the torque limit, cruise at ``speed``, brake at the torque limit (a
    triangle profile when the speed limit is not reached)."""
    a = straight_line_acceleration(robot, motor_torque)
    if length <= speed**2 / a:
        return 2.0 * math.sqrt(length / a)
    return 2.0 * speed / a + (length - speed**2 / a) / speed


def straight_line_min_time_rate_limited(
    robot: RobotParams, motor_torque: float, torque_rate: float, speed: float, length: float
) -> float:
    """Closed-form rest-to-rest minimum time with the torque slew limit |dT/dt| <= R.

    Each of the acceleration and braking phases is a torque trapezoid: ramp for
    t_r = T_max / R, hold, ramp back, with the speed gain a (t_hold + t_r) = v, so the phase
    lasts t_acc = v / a + t_r. The acceleration is symmetric about the phase's middle, so
    the mean speed over the phase is v / 2 and it covers v t_acc / 2. With the cruise at v
    in between: t = 2 t_acc + (L - v t_acc) / v = t_acc + L / v. Valid when the speed limit
    is reached with a hold phase (v / a >= t_r) and the cruise is non-negative.
    """
    a = straight_line_acceleration(robot, motor_torque)
    t_r = motor_torque / torque_rate
    t_acc = speed / a + t_r
    if speed / a < t_r or length < speed * t_acc:
        raise ValueError("outside the trapezoid-cruise-trapezoid case")
    return t_acc + length / speed

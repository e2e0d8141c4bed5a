"""Closed speed loop around one drive: the harness of the published linear 6/4 reference case.

Mechanics (one rotor, no gear): J domega/dt = T - T_L(t) - B omega, with J the rotor inertia
[kg m^2] (passed in: it is a robot/load quantity, never a motor field), B = MotorParams.friction
[N m s/rad], T the electromagnetic torque and T_L a load step of ``load_torque`` at
``load_time``. A speed PI runs at the control tick (period ``control_period``):

    e = omega* - omega,   T* = clamp(k_p e + I, +-T_max),
    I += k_i e dt unless k_p e + I is at +-T_max with e pushing further (no wind-up),

and T* is the drive's torque reference (TSF, current references, hysteresis: exactly the
drive of :func:`model.srm.simulate.simulate_drives`). The speed is integrated with the same
fixed step as the electrical states, holding the last sampled torque between ticks.

In steady state the mean electromagnetic torque equals T_L + B omega*: 1.5 + 0.001 x 100 =
1.6 N m for the published case (reported 1.601 N m).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from model.srm.drive import SpeedLoop
from model.srm.params import MotorParams, _profile_data, motor_6_4_linear
from model.srm.simulate import (
    DEFAULT_CONTROL_PERIOD,
    DEFAULT_STEP,
    MotorRun,
    run_motor,
)


@dataclass(frozen=True)
class SpeedLoopCase:
    """Settings of a speed-loop run (SI units)."""

    rotor_inertia: float  #: J [kg m^2]
    speed_reference: float  #: omega* [rad/s]
    load_torque: float  #: T_L after the step [N m]
    load_time: float  #: time of the load step [s]
    duration: float  #: simulated time [s]
    kp: float  #: proportional gain [N m s/rad]
    ki: float  #: integral gain [N m/rad]
    torque_limit: float  #: T_max of the PI output [N m]
    step: float = DEFAULT_STEP  #: simulation step [s]


def simulate_speed_loop(
    motor: MotorParams,
    case: SpeedLoopCase,
    *,
    output_period: float = 1e-3,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    initial_speed: float = 0.0,
    initial_rotor_angle: float = 0.0,
) -> MotorRun:
    """Run the closed speed loop from ``initial_speed``; see the module docstring."""
    loop = SpeedLoop(
        enabled=True,
        inertia=case.rotor_inertia,
        friction=motor.friction,
        speed_reference=case.speed_reference,
        kp=case.kp,
        ki=case.ki,
        torque_limit=case.torque_limit,
        load_time=case.load_time,
        load_torque=case.load_torque,
        initial_speed=initial_speed,
    )
    ts = np.array([0.0, case.duration])
    zeros = np.zeros(2)
    return run_motor(
        motor,
        0.0,
        case.duration,
        ts,
        zeros,
        zeros,
        initial_rotor_angle=initial_rotor_angle,
        step=case.step,
        output_period=output_period,
        control_period=control_period,
        closed_loop=loop,
    )


def published_6_4_case() -> tuple[MotorParams, SpeedLoopCase]:
    """The published linear 6/4 case (``model/data/srm_6_4_linear.json``)."""
    data: dict[str, Any] = _profile_data("srm_6_4_linear.json")["speed_loop"]
    return motor_6_4_linear(), SpeedLoopCase(**data)


def window_mean(run: MotorRun, values: np.ndarray, t_from: float) -> float:
    """Time-weighted mean of per-bucket ``values`` over buckets starting at or after t_from."""
    keep = run.t >= t_from - 1e-12
    w = run.duration[keep]
    return float(np.sum(np.asarray(values)[keep] * w) / np.sum(w))

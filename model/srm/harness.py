"""Harnesses of one motor and its drive: the closed speed loop of the published linear 6/4
reference case, a constant-speed run and a locked-rotor voltage step.

Constant speed (:func:`constant_speed_run`): the prescribed speed omega and torque
reference T* are constant over the run; the envelope (:mod:`model.srm.envelope`) is measured
this way. Locked rotor (:func:`locked_rotor_current`): one phase at a fixed angle,
psi += h (U - R i), i = i(theta, psi) from the drive's flux table.

Closed speed loop (:func:`simulate_speed_loop`):

Mechanics (one rotor, no gear): J domega/dt = T - T_L(t) - B omega, with J the rotor inertia
[kg m^2] (passed in: it is a robot/load quantity, never a motor field), B = MotorParams.friction
[N m s/rad], T the electromagnetic torque and T_L a load step of ``load_torque`` at
``load_time``. A speed PI runs at the control tick (period ``control_period``):

    e = omega* - omega,   T* = clamp(k_p e + I, +-T_max),
    I += k_i e dt unless k_p e + I is at +-T_max with e pushing further (no wind-up),

and T* is the drive's torque reference (TSF, current references, hysteresis: exactly the
drive of :func:`model.srm.drives.simulate_drives`). The speed is integrated with the same
fixed step as the electrical states, holding the last sampled torque between ticks.

In steady state the mean electromagnetic torque equals T_L + B omega*: 1.5 + 0.001 x 100 =
1.6 N m for the published case (reported 1.601 N m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from model.srm.drive import SpeedLoop, locked_rotor_kernel
from model.srm.motor import (
    DEFAULT_CONTROL_PERIOD,
    DEFAULT_STEP,
    MotorRun,
    motor_constants,
    motor_tables,
    run_motor,
)
from model.srm.params import MotorParams, _profile_data, motor_6_4_linear
from model.srm.tables import drive_tables

FloatArray = NDArray[np.float64]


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
    return _constant_inputs_run(
        motor,
        0.0,
        0.0,
        case.duration,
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


def locked_rotor_current(
    motor: MotorParams,
    phase_angle: float,
    voltage: float,
    duration: float,
    step: float = DEFAULT_STEP,
) -> tuple[FloatArray, FloatArray]:
    """Locked-rotor voltage step into one phase: (t (N+1,), i (N+1,)) [s, A].

    ``phase_angle`` [rad] from the unaligned position; the same flux-linkage update and flux
    table as the drive kernel.
    """
    tab = drive_tables(motor)
    n_steps = max(1, math.ceil(duration / step - 1e-9))
    out = np.zeros(n_steps + 1)
    theta = float(np.mod(phase_angle, tab.pitch))
    locked_rotor_kernel(
        motor_constants(motor),
        motor_tables(motor).flux_current,
        theta,
        float(voltage),
        float(step),
        int(n_steps),
        out,
    )
    return np.asarray(np.arange(n_steps + 1) * step, dtype=np.float64), out


def constant_speed_run(
    motor: MotorParams,
    speed: float,
    torque: float,
    duration: float,
    *,
    step: float = DEFAULT_STEP,
    output_period: float | None = None,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    initial_rotor_angle: float = 0.0,
) -> MotorRun:
    """One motor at constant speed [rad/s] and constant EM torque reference [N m]."""
    return _constant_inputs_run(
        motor,
        speed,
        torque,
        duration,
        initial_rotor_angle=initial_rotor_angle,
        step=step,
        output_period=duration if output_period is None else output_period,
        control_period=control_period,
    )


def _constant_inputs_run(
    motor: MotorParams, speed: float, torque: float, duration: float, **options: Any
) -> MotorRun:
    """:func:`model.srm.motor.run_motor` over [0, duration] with constant speed [rad/s] and
    torque reference [N m] samples at both ends; ``options`` are passed on."""
    ts = np.array([0.0, duration])
    return run_motor(
        motor,
        0.0,
        duration,
        ts,
        np.array([torque, torque]),
        np.array([speed, speed]),
        **options,
    )

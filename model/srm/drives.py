"""Switching-level simulation of the robot's two wheel drives along a trajectory.

Entry point for the service: :func:`simulate_drives`. Each wheel's motor is simulated by
:func:`model.srm.motor.run_motor` (both with the same motor parameters). Inputs per motor
are samples on a time grid t (K,): the motor torque reference [N m] and the motor speed
[rad/s] (gear ratio x wheel speed, :func:`motor_speeds_from_states`), both interpolated
linearly; the rotor angle is the integral of the speed, i.e. gear ratio x the integrated
wheel angle.

Torque reference of the drive: the planner's motor torque T is the electromagnetic torque
that the robot model (eq. 6, 9) applies through the gear; the rotor inertia is already part
of the robot's J_y = J_ky + n^2 J_ry, so it is not added again. The motor's own viscous
friction B_m (``MotorParams.friction``, 0 by default) is not in the robot model, so the drive
is asked for T + B_m omega_m.

The result (:class:`DriveResult`) stacks the two motors' decimated outputs
(:mod:`model.srm.motor`) with a leading motor axis (0 = left, 1 = right).
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from model.direct import DirectResult
from model.kinematics import motor_speeds
from model.params import RobotParams
from model.srm.motor import (
    DEFAULT_CONTROL_PERIOD,
    DEFAULT_OUTPUT_PERIOD,
    DEFAULT_STEP,
    MotorRun,
    flag_intervals,
    run_motor,
    step_counts,
    tracking_flags,
)
from model.srm.params import MotorParams
from model.srm.tables import drive_tables

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DriveResult:
    """Both wheel drives along a trajectory. Axis 0 is the motor: 0 = left, 1 = right.

    t: (B,) bucket start times [s]; bucket_duration: (B,) [s]; output_period, step,
    control_period [s].
    phase_current_min / _max / _mean / _last: (2, m, B) [A] (min/max per bucket: see module).
    phase_voltage_mean: (2, m, B) [V] or None.
    torque_mean / _min / _max: (2, B) produced electromagnetic torque [N m].
    torque_reference_mean: (2, B) the drive's reference (motor torque + B_m omega_m) [N m].
    motor_speed_mean: (2, B) [rad/s].
    torque_ripple: (2, B) max - min of the torque in each bucket [N m].
    torque_error_rms: (2,) sqrt(mean (T - T*)^2) over the run [N m].
    untracked_fraction, clamped_fraction: (2, B); tracking_flag: (2, B) bool (see
    :func:`tracking_flags`); untracked_intervals: per motor, (t_start, t_end) intervals [s].
    peak_current, rms_current: (2, m) [A].
    copper_energy, copper_loss (mean power [W]), bus_energy (net energy drawn from the bus,
    negative when regenerating), mechanical_work (int T omega dt), field_energy_end,
    energy_residual: (2,) [J].
    rotor_angle_end: (2,) unwrapped rotor angle at the end [rad]; wheel_angle_end (2,) [rad].
    """

    t: FloatArray
    bucket_duration: FloatArray
    output_period: float
    step: float
    control_period: float
    phase_current_min: FloatArray
    phase_current_max: FloatArray
    phase_current_mean: FloatArray
    phase_current_last: FloatArray
    phase_voltage_mean: FloatArray | None
    torque_mean: FloatArray
    torque_min: FloatArray
    torque_max: FloatArray
    torque_reference_mean: FloatArray
    motor_speed_mean: FloatArray
    torque_ripple: FloatArray
    torque_error_rms: FloatArray
    untracked_fraction: FloatArray
    clamped_fraction: FloatArray
    tracking_flag: NDArray[np.bool_]
    untracked_intervals: tuple[tuple[tuple[float, float], ...], tuple[tuple[float, float], ...]]
    peak_current: FloatArray
    rms_current: FloatArray
    copper_energy: FloatArray
    copper_loss: FloatArray
    bus_energy: FloatArray
    mechanical_work: FloatArray
    field_energy_end: FloatArray
    energy_residual: FloatArray
    rotor_angle_end: FloatArray
    wheel_angle_end: FloatArray


def _samples(name: str, a: ArrayLike, n: int) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) like t, got {np.shape(a)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def _pair(name: str, v: float | tuple[float, float]) -> tuple[float, float]:
    pair = (float(v), float(v)) if isinstance(v, int | float) else (float(v[0]), float(v[1]))
    if not all(math.isfinite(x) for x in pair):
        raise ValueError(f"{name} must be finite")
    return pair


def simulate_drives(
    robot: RobotParams,
    motor: MotorParams,
    t: ArrayLike,
    torque_left: ArrayLike,
    torque_right: ArrayLike,
    motor_speed_left: ArrayLike,
    motor_speed_right: ArrayLike,
    *,
    output_period: float = DEFAULT_OUTPUT_PERIOD,
    step: float = DEFAULT_STEP,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    include_voltages: bool = False,
    initial_rotor_angle: float | tuple[float, float] = 0.0,
    parallel: bool = False,
) -> DriveResult:
    """Simulate both wheel drives at the switching level along a trajectory.

    Args:
        robot: the robot (gear ratio for the wheel angles; its ``rotor_inertia`` is the rotor's).
        motor: the motor and drive of each wheel (both wheels use the same motor).
        t: (K,) strictly increasing sample times [s], K >= 2; the run covers [t_0, t_K-1].
        torque_left, torque_right: (K,) motor torque references [N m] (motor side of the gear).
        motor_speed_left, motor_speed_right: (K,) motor speeds [rad/s] = gear ratio x wheel
            speed, wheel speeds (V -+ l omega) / r (see :func:`motor_speeds_from_states`).
        output_period: bucket length of the decimated outputs [s] (rounded to whole steps).
        step: fixed simulation step [s] (default 2 us, ``DEFAULT_STEP``).
        control_period: period of the digital reference update (TSF + table) [s].
        include_voltages: also return the mean phase voltage per bucket.
        initial_rotor_angle: rotor angle at t_0 [rad], one value or (left, right); 0 puts
            phase A at its unaligned position.
        parallel: simulate the two motors in two threads (the kernel releases the GIL);
            the default runs them one after the other on one core.

    Returns:
        :class:`DriveResult`.
    """
    ts = np.asarray(t, dtype=np.float64).reshape(-1)
    if ts.size < 2 or not np.all(np.isfinite(ts)) or not np.all(np.diff(ts) > 0.0):
        raise ValueError("t must be finite, strictly increasing, with at least 2 samples")
    n = ts.size
    tq = [_samples("torque_left", torque_left, n), _samples("torque_right", torque_right, n)]
    ws = [
        _samples("motor_speed_left", motor_speed_left, n),
        _samples("motor_speed_right", motor_speed_right, n),
    ]
    theta0 = _pair("initial_rotor_angle", initial_rotor_angle)
    step_counts(float(ts[-1] - ts[0]), step, output_period, control_period)  # check first
    drive_tables(motor)  # build once, outside the threads

    def one(side: int) -> MotorRun:
        return run_motor(
            motor,
            float(ts[0]),
            float(ts[-1] - ts[0]),
            ts,
            tq[side] + motor.friction * ws[side],
            ws[side],
            initial_rotor_angle=theta0[side],
            step=step,
            output_period=output_period,
            control_period=control_period,
            include_voltages=include_voltages,
        )

    if parallel:
        with ThreadPoolExecutor(max_workers=2) as pool:
            left, right = pool.map(one, (0, 1))
    else:
        left, right = one(0), one(1)
    return _stack(robot, motor, left, right, theta0)


def _stack(
    robot: RobotParams, motor: MotorParams, a: MotorRun, b: MotorRun, theta0: tuple[float, float]
) -> DriveResult:
    flags = [tracking_flags(motor, a), tracking_flags(motor, b)]
    volts = (
        np.stack([a.voltage_mean, b.voltage_mean])
        if a.voltage_mean is not None and b.voltage_mean is not None
        else None
    )
    rotor_end = np.array([a.theta_end, b.theta_end])
    return DriveResult(
        t=a.t,
        bucket_duration=a.duration,
        output_period=a.output_period,
        step=a.step,
        control_period=a.control_period,
        phase_current_min=np.stack([a.current_min, b.current_min]),
        phase_current_max=np.stack([a.current_max, b.current_max]),
        phase_current_mean=np.stack([a.current_mean, b.current_mean]),
        phase_current_last=np.stack([a.current_last, b.current_last]),
        phase_voltage_mean=volts,
        torque_mean=np.stack([a.torque_mean, b.torque_mean]),
        torque_min=np.stack([a.torque_min, b.torque_min]),
        torque_max=np.stack([a.torque_max, b.torque_max]),
        torque_reference_mean=np.stack([a.torque_reference_mean, b.torque_reference_mean]),
        motor_speed_mean=np.stack([a.speed_mean, b.speed_mean]),
        torque_ripple=np.stack([a.torque_max - a.torque_min, b.torque_max - b.torque_min]),
        torque_error_rms=np.array([a.torque_error_rms, b.torque_error_rms]),
        untracked_fraction=np.stack([a.untracked_fraction, b.untracked_fraction]),
        clamped_fraction=np.stack([a.clamped_fraction, b.clamped_fraction]),
        tracking_flag=np.stack(flags),
        untracked_intervals=(
            flag_intervals(a.t, a.duration, flags[0]),
            flag_intervals(b.t, b.duration, flags[1]),
        ),
        peak_current=np.stack([a.peak_current, b.peak_current]),
        rms_current=np.stack([a.rms_current, b.rms_current]),
        copper_energy=np.array([a.copper_energy, b.copper_energy]),
        copper_loss=np.array([a.copper_loss, b.copper_loss]),
        bus_energy=np.array([a.bus_energy, b.bus_energy]),
        mechanical_work=np.array([a.mechanical_work, b.mechanical_work]),
        field_energy_end=np.array([a.field_energy_end, b.field_energy_end]),
        energy_residual=np.array([a.energy_residual, b.energy_residual]),
        rotor_angle_end=rotor_end,
        wheel_angle_end=(rotor_end - np.array(theta0)) / robot.gear_ratio,
    )


def simulate_drives_from_direct(
    robot: RobotParams,
    motor: MotorParams,
    direct: DirectResult,
    **options: Any,
) -> DriveResult:
    """:func:`simulate_drives` along a direct-problem result (:func:`model.direct.simulate`).

    Uses its time grid, its motor torques (columns left, right) and the motor speeds of its
    states; ``options`` are passed on (output_period, step, ...).
    """
    wl, wr = motor_speeds_from_states(robot, direct.states)
    return simulate_drives(
        robot,
        motor,
        direct.t,
        direct.torques[:, 0],
        direct.torques[:, 1],
        wl,
        wr,
        **options,
    )


def motor_speeds_from_states(
    robot: RobotParams, states: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """(left, right) motor speeds n (V -+ l omega) / r [rad/s], each (N,), from robot states
    (N, 5) (x, y, psi, V, omega) (:func:`model.kinematics.motor_speeds`)."""
    s = np.asarray(states, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 5:
        raise ValueError(f"states must have shape (N, 5), got {s.shape}")
    left, right = motor_speeds(
        s[:, 3], s[:, 4], robot.gear_ratio, robot.wheel_radius, robot.half_track
    )
    return np.asarray(left, dtype=np.float64), np.asarray(right, dtype=np.float64)

"""Both wheel drives advanced interval by interval, their switching-level state carried over.

:func:`model.srm.drives.simulate_drives` runs a whole trajectory whose speeds are known in
advance. In a co-simulation with the robot's dynamics the speed comes from the plant, one
controller period at a time, so the drives must stop at the end of a period and resume
there with the same phase flux linkages, currents, hysteresis modes, chopping decisions,
rotor angles and control-tick phase. :class:`DriveStepper` does that for the two motors of
the robot (left = 0, right = 1), both with the same motor (the default profile
``model/data/default_motor.json`` unless given), by calling the compiled kernel with the
carried :class:`model.srm.motor.DriveState` of each motor.

Each :meth:`DriveStepper.advance` covers [t, t + duration) in whole steps of h (default
2 us; the kernel's step times are origin + n h with the integer step count n carried, so a
run cut into pieces gives the same result as one run, bit for bit when the pieces end on
bucket boundaries). Inputs per call:

- torque references T_ref (2, K) [N m], motor side of the gear, at the sample times
  t_k (K,), linearly interpolated (held beyond the ends). As in ``simulate_drives``, the
  drive's electromagnetic reference is T* = T_ref + B_m omega_m (B_m the motor's own viscous
  friction ``MotorParams.friction``, which the robot model does not contain; 0 by default),
  so that the torque the motor passes to the gear, T_em - B_m omega_m, is T_ref when the
  drive tracks.
- the motor speeds omega_m [rad/s] = gear ratio x wheel speed: (2,) held over the interval
  (zero-order hold) or (2, K) at t_k, linearly interpolated. The rotor angle is their integral.

Output per call (:class:`DriveStep`): the interval cut into buckets of ``output_period``
(rounded to whole steps, the last one may be shorter) with, per motor and bucket, the mean,
min and max electromagnetic torque (sampled at the control ticks, every 10 us by default),
the motor torque after the friction, the mean reference, the speed, the drive's tracking
flags; per phase the bucket-mean current and, over the interval, the peak, the RMS and the
final current; copper and bus energy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from model.srm.drive import KernelOutputs, SpeedLoop
from model.srm.motor import (
    DEFAULT_CONTROL_PERIOD,
    DEFAULT_OUTPUT_PERIOD,
    DEFAULT_STEP,
    DriveState,
    bucket_flags,
    bucket_times,
    motor_tables,
    run_kernel,
    step_counts,
)
from model.srm.params import MotorParams, default_motor

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class DriveStep:
    """Both drives over one :meth:`DriveStepper.advance` interval. SI units; axis 0 is the motor
    (0 left, 1 right), B buckets, m phases.

    t, duration: (B,) bucket start times and lengths [s].
    torque_mean, torque_min, torque_max: (2, B) electromagnetic torque T_em over the bucket
    (mean, min, max of its samples at the control ticks) [N m].
    motor_torque_mean: (2, B) T_em - B_m omega_m, the torque passed to the gear [N m] (equal to
    ``torque_mean`` without motor friction).
    torque_reference_mean: (2, B) the drive's reference T* = T_ref + B_m omega_m [N m].
    speed_mean: (2, B) motor speed [rad/s].
    untracked_fraction, clamped_fraction: (2, B) share of control ticks with a referenced phase
    outside twice its band / of steps with a reference at the current limit [-];
    tracking_flag: (2, B) the drive could not deliver its reference there
    (:func:`model.srm.motor.tracking_flags`).
    current_mean: (2, m, B) bucket-mean phase currents [A].
    peak_current, rms_current, current_end: (2, m) over the interval / at its end [A].
    copper_energy, bus_energy: (2,) int R sum i^2 dt and int sum U i dt over the interval [J].
    """

    t: FloatArray
    duration: FloatArray
    torque_mean: FloatArray
    torque_min: FloatArray
    torque_max: FloatArray
    motor_torque_mean: FloatArray
    torque_reference_mean: FloatArray
    speed_mean: FloatArray
    untracked_fraction: FloatArray
    clamped_fraction: FloatArray
    tracking_flag: BoolArray
    current_mean: FloatArray
    peak_current: FloatArray
    rms_current: FloatArray
    current_end: FloatArray
    copper_energy: FloatArray
    bus_energy: FloatArray


def _rows(name: str, a: ArrayLike, k: int) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != (2, k) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite with shape (2, {k}), got {np.shape(a)}")
    return arr


class DriveStepper:
    """The two wheel drives of the robot, advanced interval by interval (module docstring).

    Args:
        motor: the motor and drive of both wheels; the default profile when None.
        step: simulation step h [s] (default 2 us, see ``docs/srm.md``).
        control_period: period of the digital reference update [s] (default 10 us).
        output_period: default bucket length of :meth:`advance` [s] (rounded to whole steps).
        initial_rotor_angle: rotor angles at the start [rad], one value or (left, right);
            0 puts phase A at its unaligned position.
        t0: time of the start [s].

    The phases start de-energised. ``time`` is the time reached, t0 + N h after N steps.
    """

    def __init__(
        self,
        motor: MotorParams | None = None,
        *,
        step: float = DEFAULT_STEP,
        control_period: float = DEFAULT_CONTROL_PERIOD,
        output_period: float = DEFAULT_OUTPUT_PERIOD,
        initial_rotor_angle: float | tuple[float, float] = 0.0,
        t0: float = 0.0,
    ) -> None:
        self.motor = motor if motor is not None else default_motor()
        step_counts(control_period, step, output_period, control_period)  # checks the times
        if not math.isfinite(t0):
            raise ValueError("t0 must be finite")
        self.step = float(step)
        self.control_period = float(control_period)
        self.output_period = float(output_period)
        self.t0 = float(t0)
        self.steps = 0
        angles = (
            (float(initial_rotor_angle), float(initial_rotor_angle))
            if isinstance(initial_rotor_angle, int | float)
            else (float(initial_rotor_angle[0]), float(initial_rotor_angle[1]))
        )
        motor_tables(self.motor)  # tables built once
        self._states = [DriveState.fresh(self.motor, a) for a in angles]
        self._loop = SpeedLoop()

    @property
    def time(self) -> float:
        """Time reached [s]: t0 + (steps done) h."""
        return self.t0 + self.steps * self.step

    @property
    def states(self) -> tuple[DriveState, DriveState]:
        """Copies of the (left, right) drive states."""
        return self._states[0].copy(), self._states[1].copy()

    def advance(
        self,
        duration: float,
        reference_times: ArrayLike,
        torque_reference: ArrayLike,
        motor_speed: ArrayLike,
        *,
        output_period: float | None = None,
    ) -> DriveStep:
        """Advance both drives over [time, time + N h), N = round(duration / h) >= 1.

        Args:
            duration: interval length [s], at least one step.
            reference_times: (K,) strictly increasing sample times t_k [s], K >= 2, on the
                drive's clock (``time`` is the interval's start).
            torque_reference: (2, K) motor torque references T_ref [N m] (motor side of the
                gear; the drive adds B_m omega_m) at t_k, linearly interpolated.
            motor_speed: (2,) motor speeds [rad/s] held over the interval, or (2, K) at t_k.
            output_period: bucket length [s]; the stepper's default when None.

        Returns:
            :class:`DriveStep` of the interval; the drive states move to its end.
        """
        ts = np.asarray(reference_times, dtype=np.float64).reshape(-1)
        k = ts.size
        if k < 2 or not np.all(np.isfinite(ts)) or not np.all(np.diff(ts) > 0.0):
            raise ValueError("reference_times must be finite, strictly increasing, K >= 2")
        tq = _rows("torque_reference", torque_reference, k)
        w_in = np.asarray(motor_speed, dtype=np.float64)
        if w_in.shape == (2,):
            w = np.repeat(w_in[:, None], k, axis=1)
        else:
            w = _rows("motor_speed", w_in, k)
        if not np.all(np.isfinite(w)):
            raise ValueError("motor_speed must be finite")
        period = self.output_period if output_period is None else float(output_period)
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"duration must be a positive finite time, got {duration}")
        _, n_bucket, n_ctrl = step_counts(duration, self.step, period, self.control_period)
        # whole steps (rounded, not ceiled: an interval computed as a difference of clock
        # times carries rounding errors of the clock's magnitude)
        n_steps = max(1, round(duration / self.step))
        motor = self.motor
        nb = math.ceil(n_steps / n_bucket)
        t_start = self.time
        refs = tq + motor.friction * w if motor.friction != 0.0 else tq
        both, left, right = KernelOutputs.allocate_pair(motor.phases, nb)
        for side, out in ((0, left), (1, right)):
            run_kernel(
                motor,
                t_start,
                self.step,
                n_steps,
                n_bucket,
                n_ctrl,
                ts,
                refs[side],
                w[side],
                self._loop,
                False,
                out,
                self._states[side],
            )
        self.steps += n_steps
        total = n_steps * self.step
        starts, durs = bucket_times(t_start, n_steps, n_bucket, self.step)
        return DriveStep(
            t=starts,
            duration=durs,
            torque_mean=both.torque_mean,
            torque_min=both.torque_min,
            torque_max=both.torque_max,
            motor_torque_mean=both.torque_mean - motor.friction * both.speed_mean
            if motor.friction != 0.0
            else both.torque_mean,
            torque_reference_mean=both.torque_reference_mean,
            speed_mean=both.speed_mean,
            untracked_fraction=both.untracked_fraction,
            clamped_fraction=both.clamped_fraction,
            tracking_flag=bucket_flags(
                motor,
                both.torque_mean,
                both.torque_reference_mean,
                both.untracked_fraction,
                both.clamped_fraction,
            ),
            current_mean=both.current_mean,
            peak_current=both.peak_current,
            rms_current=np.sqrt(both.current_square / total),
            current_end=np.stack([self._states[0].current, self._states[1].current]),
            copper_energy=motor.phase_resistance * np.sum(both.current_square, axis=1),
            bus_energy=np.sum(both.bus_energy, axis=1),
        )

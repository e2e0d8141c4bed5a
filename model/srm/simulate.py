"""Switching-level simulation of the two wheel drives along a trajectory.

Entry point for the service: :func:`simulate_drives`. Each motor is simulated by the compiled
kernel :func:`model.srm.drive.motor_kernel` (voltage-fed, flux-linkage state, fixed step,
hysteresis current control with torque sharing). Inputs per motor are samples on a time grid
t (K,): the motor torque reference [N m] and the motor speed [rad/s], both interpolated
linearly; the rotor angle is the integral of the speed, i.e. gear ratio x the integrated
wheel angle, starting from ``initial_rotor_angle`` (default 0: phase A, k = 0, at its
unaligned position; see :mod:`model.srm.params` for the angle convention).

Torque reference of the drive: the planner's motor torque T is the electromagnetic torque
that the robot model (eq. 6, 9) applies through the gear; the rotor inertia is already part
of the robot's J_y = J_ky + n^2 J_ry, so it is not added again. The motor's own viscous
friction B_m (``MotorParams.friction``, 0 by default) is not in the robot model, so the drive
is asked for T + B_m omega_m.

Output decimation (for transport): the run is cut into buckets of ``output_period`` seconds
(the last one may be shorter). Per bucket and phase the result holds the **minimum and the
maximum** of the phase current over every simulation step in the bucket (so no current peak
is lost however coarse the buckets), the mean, and the instantaneous value at the bucket's
end; per bucket and motor the mean, min and max electromagnetic torque (sampled at the
control ticks), the mean torque reference and speed, the fraction of control ticks at which a
referenced phase current was outside twice the hysteresis band ("untracked": the bus voltage
cannot move the current fast enough at that speed) and the fraction of steps in which a
reference was clamped at the current limit.

Resuming: :func:`run_motor` takes an optional :class:`DriveState` (the kernel's carried
state: per phase flux linkage, current, reference, band, switch level, hysteresis mode and
soft-chopping decisions; rotor angle, speed, control-tick counter, last torque sample, time
origin and step count) and returns the final one in ``MotorRun.end_state``, so a run can be
continued exactly where it stopped (:class:`model.srm.stepper.DriveStepper` advances both
wheel drives period by period this way).
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from model.direct import DirectResult
from model.params import RobotParams
from model.srm import drive
from model.srm.params import MotorParams
from model.srm.tables import DriveTables, drive_tables, magnetics_of

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

DEFAULT_STEP = 1e-6  #: simulation step h [s] (justified in docs/srm.md)
DEFAULT_CONTROL_PERIOD = 10e-6  #: period of the digital reference update (100 kHz) [s]
DEFAULT_OUTPUT_PERIOD = 1e-3  #: default output bucket [s]
MAX_STEPS = 400_000_000  #: refuse runs longer than this many steps per motor
MAX_BUCKETS = 2_000_000  #: refuse more output buckets than this

#: tracking flag: |mean T - mean T*| > TRACKING_TOLERANCE * max(|mean T*|, floor) where
#: floor = TRACKING_FLOOR_FRACTION * peak phase torque, and the drive was at a limit
#: (untracked or clamped in more than LIMIT_FRACTION of the bucket's steps)
TRACKING_TOLERANCE = 0.05
TRACKING_FLOOR_FRACTION = 0.02
LIMIT_FRACTION = 0.05


@dataclass(frozen=True)
class DriveState:
    """The carried state of one motor's drive between kernel runs (see :mod:`model.srm.drive`).

    drive: (1,) structured array of :data:`model.srm.drive.DRIVE_STATE` (rotor angle wrapped
    and unwrapped [rad], speed [rad/s], torque reference [N m], steps since the last control
    tick, tick flags, last torque sample [N m] and its angle [rad], speed-PI integrator [N m],
    started flag, time origin [s], steps since it, open mechanical work [J]). phases: (m,)
    structured array of :data:`model.srm.drive.PHASE_STATE` (flux linkage [Wb], current [A],
    current reference [A], half-band [A], switch level, hysteresis mode, soft-chopping
    decisions). The arrays are never modified in place by :func:`run_motor` (it works on
    copies).
    """

    drive: NDArray[np.void]
    phases: NDArray[np.void]

    @classmethod
    def fresh(cls, motor: MotorParams, initial_rotor_angle: float = 0.0) -> DriveState:
        """De-energised phases, the rotor at ``initial_rotor_angle`` [rad]; no time yet."""
        tab = drive_tables(motor)
        drive_state, phase_state = drive.fresh_state(
            motor.phases, float(motor.hysteresis_band), float(initial_rotor_angle), tab.pitch
        )
        return cls(drive_state, phase_state)

    def copy(self) -> DriveState:
        """An independent copy."""
        return DriveState(self.drive.copy(), self.phases.copy())

    @property
    def started(self) -> bool:
        """Whether a run has already advanced this state."""
        return bool(self.drive["started"][0])

    def time_at(self, step: float) -> float:
        """Time reached by the run(s) that produced this state, with step h [s]: origin +
        steps h; NaN for a fresh state."""
        if not self.started:
            return math.nan
        return float(self.drive["time_origin"][0] + self.drive["steps"][0] * step)

    @property
    def flux_linkage(self) -> FloatArray:
        """(m,) phase flux linkages [Wb] (a copy)."""
        return np.array(self.phases["psi"], dtype=np.float64)

    @property
    def current(self) -> FloatArray:
        """(m,) phase currents [A] (a copy)."""
        return np.array(self.phases["current"], dtype=np.float64)

    @property
    def rotor_angle(self) -> float:
        """Unwrapped rotor angle [rad]."""
        return float(self.drive["theta_unwrapped"][0])

    @property
    def open_work(self) -> float:
        """Mechanical work from the last torque sample to the end of the run that ended here,
        which the next run counts again [J]."""
        return float(self.drive["open_work"][0])


@dataclass(frozen=True)
class MotorRun:
    """Result of one motor's simulation (B buckets, m phases). SI units.

    t: (B,) bucket start times [s]; duration: (B,) bucket lengths [s].
    current_min, current_max, current_mean, current_last: (m, B) phase currents [A].
    voltage_mean: (m, B) mean phase voltage [V], or None when not requested.
    torque_mean, torque_min, torque_max: (B,) electromagnetic torque [N m].
    torque_reference_mean: (B,) the drive's torque reference T* [N m]; speed_mean (B,) [rad/s].
    untracked_fraction: (B,) fraction of the bucket's control ticks with a referenced phase
    outside twice the band; clamped_fraction: (B,) fraction of its steps with a reference at the
    current limit (see the module docstring).
    peak_current, rms_current: (m,) over the whole run [A].
    copper_energy, bus_energy, mechanical_work, field_energy_start, field_energy_end,
    energy_residual: [J] (bus = copper + field_end - field_start + mechanical + residual;
    field_start = 0 when the phases start de-energised).
    torque_error_rms: sqrt(mean (T - T*)^2) [N m]; torque_reference_rms [N m].
    psi_end, current_end: (m,) final state; theta_end [rad] (unwrapped), speed_end [rad/s].
    step, control_period, output_period: [s].
    end_state: the drive's state at the end, to resume from (:class:`DriveState`).
    """

    t: FloatArray
    duration: FloatArray
    current_min: FloatArray
    current_max: FloatArray
    current_mean: FloatArray
    current_last: FloatArray
    voltage_mean: FloatArray | None
    torque_mean: FloatArray
    torque_min: FloatArray
    torque_max: FloatArray
    torque_reference_mean: FloatArray
    speed_mean: FloatArray
    untracked_fraction: FloatArray
    clamped_fraction: FloatArray
    peak_current: FloatArray
    rms_current: FloatArray
    copper_energy: float
    bus_energy: float
    mechanical_work: float
    field_energy_end: float
    energy_residual: float
    torque_error_rms: float
    torque_reference_rms: float
    psi_end: FloatArray
    current_end: FloatArray
    theta_end: float
    speed_end: float
    step: float
    control_period: float
    output_period: float
    field_energy_start: float
    end_state: DriveState

    @property
    def total_time(self) -> float:
        """Simulated time [s]."""
        return float(np.sum(self.duration))

    @property
    def copper_loss(self) -> float:
        """Mean copper loss power [W]."""
        return self.copper_energy / self.total_time


def _counts(
    duration: float, step: float, output_period: float, control_period: float
) -> tuple[int, int, int]:
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step must be a positive finite time, got {step}")
    if not (math.isfinite(output_period) and output_period > 0.0):
        raise ValueError(f"output_period must be a positive finite time, got {output_period}")
    if not (math.isfinite(control_period) and control_period > 0.0):
        raise ValueError(f"control_period must be a positive finite time, got {control_period}")
    n_steps = max(1, math.ceil(duration / step - 1e-9))
    if n_steps > MAX_STEPS:
        raise ValueError(f"{n_steps} steps per motor exceed MAX_STEPS = {MAX_STEPS}")
    n_bucket = max(1, round(output_period / step))
    n_ctrl = max(1, round(control_period / step))
    if math.ceil(n_steps / n_bucket) > MAX_BUCKETS:
        raise ValueError(f"output_period {output_period} s gives more than {MAX_BUCKETS} buckets")
    return n_steps, n_bucket, n_ctrl


@cache
def motor_constants(motor: MotorParams) -> drive.MotorConstants:
    """The motor's scalar constants for :func:`model.srm.drive.motor_kernel` (cached per
    parameter set)."""
    tab: DriveTables = drive_tables(motor)
    return drive.MotorConstants(
        phases=int(motor.phases),
        resistance=float(motor.phase_resistance),
        bus_voltage=float(motor.bus_voltage),
        band=float(motor.hysteresis_band),
        soft_chopping=motor.chopping == "soft",
        current_limit=float(motor.current_limit),
        pitch=tab.pitch,
        stroke=tab.stroke,
        window_on=math.radians(motor.turn_on_angle) - 1e-9,
        window_off=math.radians(motor.turn_off) + 1e-9,
        theta_scale=tab.theta_scale,
        psi_scale=tab.psi_scale,
        current_scale=tab.current_scale,
        torque_scale=tab.torque_scale,
    )


@cache
def motor_tables(motor: MotorParams) -> drive.MotorTables:
    """The motor's tables for :func:`model.srm.drive.motor_kernel` (cached per parameter set)."""
    tab: DriveTables = drive_tables(motor)
    return drive.MotorTables(
        flux_current=tab.flux_current,
        flux_torque=tab.flux_torque,
        inverse_inductance=tab.inverse_inductance,
        motional_current_rate=tab.motional_current_rate,
        current_reference=tab.current_reference,
    )


def run_kernel(
    motor: MotorParams,
    t0: float,
    step: float,
    n_steps: int,
    n_bucket: int,
    n_ctrl: int,
    sample_times: FloatArray,
    torque_reference: FloatArray,
    speed: FloatArray,
    loop: drive.SpeedLoop,
    include_voltages: bool,
    out: drive.KernelOutputs,
    state: DriveState,
) -> None:
    """One call of :func:`model.srm.drive.motor_kernel` with the motor's
    :func:`motor_constants` and :func:`motor_tables`; ``out`` must hold
    ceil(n_steps / n_bucket) buckets (zeroed); ``state``'s arrays are advanced in place."""
    refs = drive.References(
        np.ascontiguousarray(sample_times, dtype=np.float64),
        np.ascontiguousarray(torque_reference, dtype=np.float64),
        np.ascontiguousarray(speed, dtype=np.float64),
    )
    drive.motor_kernel(
        motor_constants(motor),
        motor_tables(motor),
        refs,
        loop,
        float(t0),
        float(step),
        int(n_steps),
        int(n_bucket),
        int(n_ctrl),
        include_voltages,
        out,
        state.drive,
        state.phases,
    )


def _field_energy(motor: MotorParams, theta: float, psi: FloatArray) -> float:
    """Stored magnetic field energy of the m phases at rotor angle theta [rad] [J]."""
    tab = drive_tables(motor)
    model = magnetics_of(motor)
    phase_angles = np.mod(theta - np.arange(motor.phases) * tab.stroke, tab.pitch)
    i_cf = model.current(phase_angles, psi)
    return float(np.sum(model.field_energy(phase_angles, i_cf)))


def run_motor(
    motor: MotorParams,
    t0: float,
    duration: float,
    sample_times: FloatArray,
    torque_reference: FloatArray,
    speed: FloatArray,
    *,
    initial_rotor_angle: float = 0.0,
    step: float = DEFAULT_STEP,
    output_period: float = DEFAULT_OUTPUT_PERIOD,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    include_voltages: bool = False,
    closed_loop: drive.SpeedLoop | None = None,
    state: DriveState | None = None,
) -> MotorRun:
    """Simulate one motor from t0 for ``duration`` seconds (low level; no input checks).

    ``torque_reference`` is the electromagnetic torque reference T* at ``sample_times``
    (friction compensation, if any, already added); ``closed_loop`` (enabled) replaces
    the prescribed speed and torque by the mechanical model with its speed PI.

    ``state``: resume from a previous run's ``end_state`` (not modified; the rotor angle is
    then the state's, ``initial_rotor_angle`` is ignored, and t0 must be the time that run
    reached, to within half a step). None (default): de-energised phases at
    ``initial_rotor_angle``.
    """
    n_steps, n_bucket, n_ctrl = _counts(duration, step, output_period, control_period)
    m = motor.phases
    if state is None:
        start = DriveState.fresh(motor, initial_rotor_angle)
    else:
        start = state.copy()
        if start.started:
            reached = start.time_at(step)
            if abs(reached - t0) > 0.5 * step:
                raise ValueError(f"state reached t = {reached} s, the run starts at t0 = {t0} s")
    field_start = (
        _field_energy(motor, start.rotor_angle, start.flux_linkage)
        if np.any(start.flux_linkage > 0.0)
        else 0.0
    )
    nb = math.ceil(n_steps / n_bucket)
    out = drive.KernelOutputs.allocate(m, nb, include_voltages)
    loop = closed_loop if closed_loop is not None else drive.SpeedLoop()
    end = start.copy()
    run_kernel(
        motor,
        t0,
        step,
        n_steps,
        n_bucket,
        n_ctrl,
        sample_times,
        torque_reference,
        speed,
        loop,
        include_voltages,
        out,
        end,
    )
    total_time = n_steps * step
    starts = np.asarray(t0 + np.arange(nb) * n_bucket * step, dtype=np.float64)
    durs = np.full(nb, n_bucket * step)
    durs[-1] = total_time - (nb - 1) * n_bucket * step
    totals = out.totals[0]
    theta_end = end.rotor_angle
    psi_end = end.flux_linkage
    w_field = _field_energy(motor, theta_end, psi_end)
    copper = float(motor.phase_resistance * np.sum(out.current_square))
    bus = float(np.sum(out.bus_energy))
    # the work of this run: up to its last torque sample, plus the open segment to its end,
    # minus the previous run's open segment, which this run's first sample counts again (so
    # the works of consecutive runs add up to the work of one run)
    mech = float(totals["mechanical_work"] + end.open_work - start.open_work)
    return MotorRun(
        t=starts,
        duration=durs,
        current_min=out.current_min,
        current_max=out.current_max,
        current_mean=out.current_mean,
        current_last=out.current_last,
        voltage_mean=out.voltage_mean if include_voltages else None,
        torque_mean=out.torque_mean,
        torque_min=out.torque_min,
        torque_max=out.torque_max,
        torque_reference_mean=out.torque_reference_mean,
        speed_mean=out.speed_mean,
        untracked_fraction=out.untracked_fraction,
        clamped_fraction=out.clamped_fraction,
        peak_current=out.peak_current,
        rms_current=np.sqrt(out.current_square / total_time),
        copper_energy=copper,
        bus_energy=bus,
        mechanical_work=mech,
        field_energy_end=w_field,
        energy_residual=bus - copper - (w_field - field_start) - mech,
        torque_error_rms=math.sqrt(totals["torque_error_square"] / total_time),
        torque_reference_rms=math.sqrt(totals["torque_reference_square"] / total_time),
        psi_end=psi_end,
        current_end=end.current,
        theta_end=theta_end,
        speed_end=float(end.drive["speed"][0]),
        step=float(step),
        control_period=n_ctrl * float(step),
        output_period=n_bucket * float(step),
        field_energy_start=field_start,
        end_state=end,
    )


def tracking_flags(motor: MotorParams, run: MotorRun) -> BoolArray:
    """Buckets where the drive could not deliver its reference, shape (B,).

    Flagged when |mean T - mean T*| > TRACKING_TOLERANCE max(|mean T*|, floor) (floor =
    TRACKING_FLOOR_FRACTION x peak phase torque at the current limit) **and** the drive was at
    a limit in more than LIMIT_FRACTION of the bucket's steps: the current out of twice the
    band (the bus voltage is too low against the back-EMF at that speed) or the reference at
    the current limit.
    """
    return bucket_flags(
        motor,
        run.torque_mean,
        run.torque_reference_mean,
        run.untracked_fraction,
        run.clamped_fraction,
    )


def bucket_flags(
    motor: MotorParams,
    torque_mean: FloatArray,
    torque_reference_mean: FloatArray,
    untracked_fraction: FloatArray,
    clamped_fraction: FloatArray,
) -> BoolArray:
    """:func:`tracking_flags` from the per-bucket arrays (any common shape)."""
    floor = TRACKING_FLOOR_FRACTION * drive_tables(motor).peak_phase_torque
    err = np.abs(torque_mean - torque_reference_mean)
    tol = TRACKING_TOLERANCE * np.maximum(np.abs(torque_reference_mean), floor)
    at_limit = (untracked_fraction > LIMIT_FRACTION) | (clamped_fraction > LIMIT_FRACTION)
    return np.asarray((err > tol) & at_limit, dtype=np.bool_)


def flag_intervals(
    t: FloatArray, duration: FloatArray, flags: BoolArray
) -> tuple[tuple[float, float], ...]:
    """Merge consecutive flagged buckets into (t_start, t_end) intervals [s]."""
    out: list[tuple[float, float]] = []
    start: float | None = None
    for k in range(flags.size):
        if flags[k] and start is None:
            start = float(t[k])
        if not flags[k] and start is not None:
            out.append((start, float(t[k])))
            start = None
    if start is not None:
        out.append((start, float(t[-1] + duration[-1])))
    return tuple(out)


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
        step: fixed simulation step [s] (default 1 us).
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
    _counts(float(ts[-1] - ts[0]), step, output_period, control_period)  # check before running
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
    """Motor speeds n (V -+ l omega) / r [rad/s] from robot states (N, 5) (x, y, psi, V, omega)."""
    s = np.asarray(states, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 5:
        raise ValueError(f"states must have shape (N, 5), got {s.shape}")
    V, om = s[:, 3], s[:, 4]
    n, r, l = robot.gear_ratio, robot.wheel_radius, robot.half_track
    return n * (V - l * om) / r, n * (V + l * om) / r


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
    drive.locked_rotor_kernel(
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
    ts = np.array([0.0, duration])
    return run_motor(
        motor,
        0.0,
        duration,
        ts,
        np.array([torque, torque]),
        np.array([speed, speed]),
        initial_rotor_angle=initial_rotor_angle,
        step=step,
        output_period=duration if output_period is None else output_period,
        control_period=control_period,
    )

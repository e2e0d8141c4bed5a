"""One motor and its drive over a run: the glue around the compiled kernel.

:func:`run_motor` simulates one motor from given samples of its torque reference and speed
(or in a closed speed loop) with the kernel :func:`model.srm.drive.motor_kernel`
(voltage-fed, flux-linkage state, fixed step h, hysteresis current control with torque
sharing) and returns a :class:`MotorRun`. The rotor angle is the integral of the speed,
starting from ``initial_rotor_angle`` (default 0: phase A, k = 0, at its unaligned position;
see :mod:`model.srm.params` for the angle convention).

Output decimation (for transport): the run is cut into buckets of ``output_period`` seconds
(the last one may be shorter). Per bucket and phase the result holds the **minimum and the
maximum** of the phase current over every simulation step in the bucket (so no current peak
is lost however coarse the buckets), the mean, and the instantaneous value at the bucket's
end; per bucket the mean, min and max electromagnetic torque (sampled at the control ticks),
the mean torque reference and speed, the fraction of control ticks at which a referenced
phase current was outside twice the hysteresis band ("untracked": the bus voltage cannot
move the current fast enough at that speed) and the fraction of steps in which a reference
was clamped at the current limit; :func:`tracking_flags` marks the buckets where the drive
could not deliver its reference.

Energies: bus = copper + (field_end - field_start) + mechanical + residual [J], with the
stored field energy W_f = sum_k (psi_k i_k - W'_k) of the phases from the closed forms.

Resuming: :func:`run_motor` takes an optional :class:`DriveState` (the kernel's carried
state: per phase flux linkage, current, reference, band, switch level, hysteresis mode and
soft-chopping decisions; rotor angle, speed, control-tick counter, last torque sample, time
origin and step count) and returns the final one in ``MotorRun.end_state``, so a run can be
continued exactly where it stopped (:class:`model.srm.stepper.DriveStepper` advances both
wheel drives period by period this way).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from model.srm import drive
from model.srm.params import MotorParams
from model.srm.tables import DriveTables, drive_tables, magnetics_of

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

DEFAULT_STEP = 2e-6  #: simulation step h [s] (justified in docs/srm.md)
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


def step_counts(
    duration: float, step: float, output_period: float, control_period: float
) -> tuple[int, int, int]:
    """(steps, steps per output bucket, steps per control tick) of a run of ``duration``
    seconds, after checking the step, output and control periods [s] and the run's size
    (MAX_STEPS, MAX_BUCKETS)."""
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


def bucket_times(
    t0: float, n_steps: int, n_bucket: int, step: float
) -> tuple[FloatArray, FloatArray]:
    """(start times (B,), lengths (B,)) [s] of the B = ceil(n_steps / n_bucket) output buckets
    of a run of n_steps steps of ``step`` seconds from t0 (the last bucket may be shorter)."""
    nb = math.ceil(n_steps / n_bucket)
    starts = np.asarray(t0 + np.arange(nb) * n_bucket * step, dtype=np.float64)
    durations = np.full(nb, n_bucket * step)
    durations[-1] = n_steps * step - (nb - 1) * n_bucket * step
    return starts, durations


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
    n_steps, n_bucket, n_ctrl = step_counts(duration, step, output_period, control_period)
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
    starts, durs = bucket_times(t0, n_steps, n_bucket, step)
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

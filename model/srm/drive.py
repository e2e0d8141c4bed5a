"""Compiled (numba ``njit(cache=True)``) kernels of the switching-level SRM drive simulation.

The kernels release the GIL (``nogil=True``) and touch only the arrays passed to them, so
several motors or requests can run in parallel threads.

One motor, m phases, each fed by an asymmetric half-bridge whose phase voltage is
U_k = s_k V_dc with s_k in {+1, 0, -1} (both switches on / one on, freewheeling / both off,
diodes conducting). Diodes block a negative current, so i_k >= 0 and when the flux reaches
zero under a non-positive voltage the phase stays at psi = i = 0.

State per phase: the flux linkage psi_k (corrected eq. 11, saturation kept):

    dpsi_k/dt = U_k - R i_k,      i_k = i(theta_k, psi_k),   T_k = T(theta_k, i_k)

integrated with a fixed step h by the trapezoidal rule psi1 = psi0 + h (U - R (i0 + i1) / 2),
second order in h (:func:`flux_step`: the explicit step gives i1, which corrects psi1). The
explicit step alone, psi1 = psi0 + h (U - R i0), made the chopping frequency first order in
h: against a 0.1 us step, continuous chopping at 5 rad/s and 0.6 N m differed by 2.1 % of the
peak current at h = 2 us (0.6 % with R = 0), against 0.8 % with the trapezoid (docs/srm.md).
Current and torque come from the bilinear flux table of :mod:`model.srm.tables`. The rotor
angle advances by h * omega(t + h/2) (exact for the piecewise-linear speed samples),
theta_k = theta - k eps (mod tau_r).

Control (the paper's fast torque loop, a sliding-mode / hysteresis current controller):
every ``n_ctrl`` steps the motor torque reference T* is read (linear interpolation of the
samples, or the speed PI output in closed loop), and each phase's current reference
i*_k = ref(theta_k, |T*|) is read from the reference table (TSF share, inversion of the
magnetic model, clamp to I_max; braking at the mirrored angle; a reference whose band would
reach above I_max is lowered to I_max - b, so the current never exceeds the limit). Between
updates an analogue comparator holds i_k in [i*_k - b, i*_k + b]:

    rise mode: s = +1; at i >= i* + b switch to fall mode. (Soft chopping when generating:
               s = 0 if freewheeling already raises the current fast enough, see below.)
    fall mode: s = 0 if freewheeling lowers the current, relative to its moving reference,
               fast enough to cross the band 2b within SOFT_CHOP_CROSSING_TIME (250 us),
               else -1 (always -1 with hard chopping); at i <= i* - b switch to rise mode.
               The decision is made at each control tick at the reference point (theta_k, i*_k):
               freewheeling slope di/dt = -(R i* + omega dpsi/dtheta) / L_inc from the
               freewheel table, reference slope from the last two ticks. (Deciding from the
               reference rather than the instantaneous current keeps it independent of the
               chopping phase.)
    band: b, narrowed to max(i*, b/2) where i* < b, so the lower threshold stays >= 0 down
          to i* = b/2 (smaller references chop between 0 and i* + b/2), and widened to
          V_dc MIN_BAND_CROSSING_TIME / (2 L_inc) where the inductance is so low that the
          current would cross the band faster than that (a switching-frequency bound).
          Band and chopping mode are set at each control tick from the reference point.
    guards (soft chopping): a freewheeling phase that leaves [i* - 2b, min(i* + 2b, I_max)] is
               forced to +1 / -1.
    i*_k = 0: s = -1 until psi_k = 0 (de-fluxing), then idle.

A threshold crossing inside a step is located by linear interpolation of i between the
step's ends (fraction alpha) and the step is redone with the average voltage
alpha s_old + (1 - alpha) s_new: the comparator switches at the crossing instant, not at the
next step, which makes the switching times O(h^2) accurate.

A current that reaches zero inside a step while the phase is still referenced (the lower
threshold below zero) turns the phase back on at that instant, for the rest of the step.

Accounting: bus energy sum_n U_eff h (i_n + i_{n+1})/2 and copper loss R sum_n h (i_n^2 +
i_{n+1}^2)/2 per step; the electromagnetic torque sum_k T(theta_k, psi_k) sampled at each
control tick (at the tick instant, i.e. the start of the step, so the sampling times do not
depend on h), and from it the mechanical work (trapezoidal in the rotor angle between samples,
closed to the final state) and the torque statistics. Per output bucket: min, max and mean of
every phase current over all steps, its value at the bucket end, the mean phase voltage, mean /
min / max torque, mean torque reference and speed, the fraction of ticks at which some
referenced phase was outside [i* - 2b, i* + 2b] ("untracked") and the fraction of steps with a
reference at the current limit ("clamped").

Structures (numba accepts NamedTuples and NumPy structured arrays as arguments): the motor's
constants and tables :class:`MotorConstants`, the inputs :class:`References`, the speed loop
:class:`SpeedLoop` and the outputs :class:`KernelOutputs` are NamedTuples; the carried state is
two structured arrays, ``drive_state`` (1,) of :data:`DRIVE_STATE` and ``phase_state`` (m,) of
:data:`PHASE_STATE`. Every table is read by the one bilinear lookup :func:`bilinear`.

Resumable runs. Everything the kernel keeps from one step to the next is an input and an
output: the per-phase state ``phase_state`` (flux linkage, current, current reference, band,
switch level, hysteresis mode, soft-chopping decisions) and the drive state ``drive_state``
(rotor angle, wrapped and unwrapped; speed; torque reference; steps since the last control
tick; clamp and idle flags of the last tick; the last torque sample and its angle, for the
mechanical work; the speed PI's integrator; the time origin and the steps done since it; the
open segment of the mechanical work). A run of N steps therefore gives the same result as k
consecutive runs of N / k steps each started from the previous one's final state (bit for bit
when every run but the last ends on an output-bucket boundary: the step times are
origin + n h with the same integer n). :func:`fresh_state` is the de-energised start of a new
run.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

#: the band of a phase is widened so that crossing it (2 b) at +V_dc takes at least this
#: long [s]: 2 b >= V_dc MIN_BAND_CROSSING_TIME / L_inc, a switching-frequency bound of about
#: 1 / (2 * 5 us) = 100 kHz (it only acts near the unaligned position of low-inductance motors)
MIN_BAND_CROSSING_TIME = 5e-6

#: soft chopping freewheels (U = 0) only if that moves the current across the whole band 2b
#: (relative to its moving reference) within this time [s]; otherwise it chops hard
SOFT_CHOP_CROSSING_TIME = 250e-6

#: one record of a structured array (a numba Record in the kernel), its fields read and
#: written as attributes
Record = Any

# hysteresis modes of a phase
IDLE = 0
RISE = 1
FALL = 2
DEFLUX = 3

#: floating-point liberties of the drive kernel, its parts and its table lookups (the
#: locked-rotor kernel takes none)
FASTMATH = {"contract", "nsz", "arcp"}

#: decorator of the kernel's parts: compiled with the kernel's options and inlined into it as
#: numba IR, so each part is compiled exactly as if written in the kernel. The parts called at
#: every step take no arrays but the phase-state records: an array bound to an inlined
#: function's argument is reference-counted (an atomic increment and decrement per call),
#: which costs a fifth of the kernel's time when done per phase and step.
kernel_part = njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH, inline="always")

#: carried drive state, one record: rotor angle wrapped to [0, tau_r) and unwrapped [rad];
#: speed of the last step [rad/s] (closed loop: the mechanical state); torque reference of the
#: last tick [N m]; steps since the last control tick (0: a tick at the next step); flags of the
#: last tick (a reference clamped at the current limit; every phase idle and unreferenced);
#: the last torque sample [N m] and the unwrapped angle of that sample [rad]; the speed PI's
#: integrator [N m]; started (False: a fresh run, the speed is read at t0); the time of step 0
#: [s] and the steps simulated since it; the mechanical work from the last torque sample to the
#: end of the run that ended here [J] (a resumed run counts it again from the sample)
DRIVE_STATE = np.dtype(
    [
        ("theta", np.float64),
        ("theta_unwrapped", np.float64),
        ("speed", np.float64),
        ("torque_reference", np.float64),
        ("steps_since_tick", np.int64),
        ("any_clamped", np.bool_),
        ("all_idle", np.bool_),
        ("torque_sample", np.float64),
        ("theta_sample", np.float64),
        ("speed_integrator", np.float64),
        ("started", np.bool_),
        ("time_origin", np.float64),
        ("steps", np.int64),
        ("open_work", np.float64),
    ]
)

#: carried state of one phase: flux linkage psi [Wb], current [A], current reference and
#: hysteresis half-band of the last tick [A], switch level s in {+1, 0, -1}, hysteresis mode
#: (IDLE, RISE, FALL, DEFLUX), soft-chopping decisions of the last tick (freewheel instead of
#: -1 in fall mode / instead of +1 in rise mode)
PHASE_STATE = np.dtype(
    [
        ("psi", np.float64),
        ("current", np.float64),
        ("current_reference", np.float64),
        ("band", np.float64),
        ("level", np.float64),
        ("mode", np.int64),
        ("fall_freewheels", np.bool_),
        ("rise_freewheels", np.bool_),
    ],
    align=True,
)

#: run totals, one record: int T omega dt up to the last torque sample [J];
#: int (T - T*)^2 dt [N^2 m^2 s]; int T*^2 dt [N^2 m^2 s]
RUN_TOTALS = np.dtype(
    [
        ("mechanical_work", np.float64),
        ("torque_error_square", np.float64),
        ("torque_reference_square", np.float64),
    ]
)

#: running sums of the current output bucket (the per-phase ones are arrays of the kernel):
#: sum, count, min and max of the torque samples [N m]; sums of the torque reference [N m] and
#: speed [rad/s] at the samples; untracked ticks; steps with a clamped reference
BUCKET_SUMS = np.dtype(
    [
        ("torque_sum", np.float64),
        ("samples", np.int64),
        ("torque_min", np.float64),
        ("torque_max", np.float64),
        ("torque_reference_sum", np.float64),
        ("speed_sum", np.float64),
        ("untracked_ticks", np.int64),
        ("clamped_steps", np.int64),
    ]
)


class MotorConstants(NamedTuple):
    """One motor's scalar constants (SI units, angles in rad), the scales of its tables."""

    phases: int  #: m
    resistance: float  #: R [ohm]
    bus_voltage: float  #: V_dc [V]
    band: float  #: b, hysteresis half-band [A]
    soft_chopping: bool  #: soft (+V_dc / 0) rather than hard (+V_dc / -V_dc) chopping
    current_limit: float  #: I_max [A]
    pitch: float  #: tau_r [rad]
    stroke: float  #: eps [rad]
    window_on: float  #: motoring window: references are zero outside [on, off] [rad]
    window_off: float
    theta_scale: float  #: N_theta / tau_r [1/rad]
    psi_scale: float  #: N_psi / psi_max [1/Wb]
    current_scale: float  #: N_I / (1.5 I_max) [1/A]
    torque_scale: float  #: T_scale of the reference table's axis u = sqrt(T / T_scale) [N m]


class MotorTables(NamedTuple):
    """One motor's tables (:mod:`model.srm.tables`), read with :func:`bilinear`.

    Every table is (N_theta + 2, N + 1): row j at the angle theta_j = j / theta_scale (row
    N_theta + 1 repeats row 1, periodic), column k at the k-th node of the second coordinate
    (psi k / psi_scale, i k / current_scale, or u = k / N_u). The kernel takes the arrays out
    once and hands them to its parts as arguments (an array read from a tuple inside the loop
    would cost reference counting at every read).
    """

    flux_current: np.ndarray  #: i(theta, psi) [A]
    flux_torque: np.ndarray  #: T(theta, i(theta, psi)) [N m]
    inverse_inductance: np.ndarray  #: 1 / L_inc(theta, i) [1/H]
    motional_current_rate: np.ndarray  #: (dpsi/dtheta)(theta, i) / L_inc(theta, i) [A/rad]
    current_reference: np.ndarray  #: i*(theta, u) [A]


class References(NamedTuple):
    """The open-loop inputs at the sample times, linearly interpolated (ends held): all (K,)."""

    sample_times: np.ndarray  #: [s], strictly increasing, K >= 2
    torque_reference: np.ndarray  #: electromagnetic torque reference T* [N m]
    speed: np.ndarray  #: motor speed [rad/s]


class SpeedLoop(NamedTuple):
    """The closed speed loop (replaces the prescribed speed and torque when ``enabled``).

    J domega/dt = T - T_L - B omega with T_L = ``load_torque`` after ``load_time``; the speed
    PI at the ticks: e = omega* - omega, T* = clamp(k_p e + I, +-T_max), I += k_i e dt_ctrl
    unless the output is at the limit and e pushes it further.
    """

    enabled: bool = False
    inertia: float = 1.0  #: J [kg m^2]
    friction: float = 0.0  #: B [N m s/rad]
    speed_reference: float = 0.0  #: omega* [rad/s]
    kp: float = 0.0  #: [N m s/rad]
    ki: float = 0.0  #: [N m/rad]
    torque_limit: float = 0.0  #: T_max [N m]
    load_time: float = 0.0  #: [s]
    load_torque: float = 0.0  #: T_L [N m]
    initial_speed: float = 0.0  #: omega at the start of a fresh run [rad/s]


class KernelOutputs(NamedTuple):
    """Preallocated outputs of :func:`motor_kernel` for m phases and B buckets (zeroed).

    Per phase and bucket (m, B): current_min, current_max, current_mean, current_last [A],
    voltage_mean [V] ((m, 1) when not recorded). Per bucket (B,): torque_mean, torque_min,
    torque_max, torque_reference_mean [N m], speed_mean [rad/s], untracked_fraction (of the
    ticks), clamped_fraction (of the steps). Per phase over the run (m,): current_square
    int i^2 dt [A^2 s], bus_energy int U i dt [J], peak_current [A]. totals: (1,) RUN_TOTALS.
    """

    current_min: np.ndarray
    current_max: np.ndarray
    current_mean: np.ndarray
    current_last: np.ndarray
    voltage_mean: np.ndarray
    torque_mean: np.ndarray
    torque_min: np.ndarray
    torque_max: np.ndarray
    torque_reference_mean: np.ndarray
    speed_mean: np.ndarray
    untracked_fraction: np.ndarray
    clamped_fraction: np.ndarray
    current_square: np.ndarray
    bus_energy: np.ndarray
    peak_current: np.ndarray
    totals: np.ndarray

    @classmethod
    def allocate(cls, m: int, buckets: int, include_voltages: bool = False) -> KernelOutputs:
        """Zeroed outputs of one motor."""
        return cls._allocate((), m, buckets, include_voltages)

    @classmethod
    def allocate_pair(
        cls, m: int, buckets: int
    ) -> tuple[KernelOutputs, KernelOutputs, KernelOutputs]:
        """Zeroed outputs of two motors (no voltages): (both, left, right), where ``both``
        holds arrays with a leading motor axis of 2 and ``left``, ``right`` are its rows
        (views, contiguous), for the kernel to write the two motors into one array each."""
        both = cls._allocate((2,), m, buckets, False)
        left, right = (cls._make(a[side] for a in both) for side in (0, 1))
        return both, left, right

    @classmethod
    def _allocate(
        cls, lead: tuple[int, ...], m: int, buckets: int, include_voltages: bool
    ) -> KernelOutputs:
        per_phase = (*lead, m, buckets)
        per_bucket = (*lead, buckets)
        return cls(
            current_min=np.zeros(per_phase),
            current_max=np.zeros(per_phase),
            current_mean=np.zeros(per_phase),
            current_last=np.zeros(per_phase),
            voltage_mean=np.zeros((*lead, m, buckets if include_voltages else 1)),
            torque_mean=np.zeros(per_bucket),
            torque_min=np.zeros(per_bucket),
            torque_max=np.zeros(per_bucket),
            torque_reference_mean=np.zeros(per_bucket),
            speed_mean=np.zeros(per_bucket),
            untracked_fraction=np.zeros(per_bucket),
            clamped_fraction=np.zeros(per_bucket),
            current_square=np.zeros((*lead, m)),
            bus_energy=np.zeros((*lead, m)),
            peak_current=np.zeros((*lead, m)),
            totals=np.zeros((*lead, 1), dtype=RUN_TOTALS),
        )


def fresh_state(
    phases: int, band: float, theta0: float, pitch: float
) -> tuple[np.ndarray, np.ndarray]:
    """(drive_state (1,) DRIVE_STATE, phase_state (phases,) PHASE_STATE) of a new run:
    de-energised phases (psi = i = 0, IDLE, band ``band`` [A]), the rotor at ``theta0`` [rad]
    (unwrapped; wrapped into [0, pitch)); the run's time origin is the kernel's t0."""
    drive_state = np.zeros(1, dtype=DRIVE_STATE)
    drive_state["theta"] = theta0 % pitch
    drive_state["theta_unwrapped"] = theta0
    drive_state["all_idle"] = True
    drive_state["theta_sample"] = theta0
    phase_state = np.zeros(phases, dtype=PHASE_STATE)
    phase_state["band"] = band
    phase_state["mode"] = IDLE
    return drive_state, phase_state


def _bilinear(table: np.ndarray, x: float, y: float) -> float:
    """table (J, K) read bilinearly at the fractional indices (x, y), 0 <= x < J - 1, y >= 0:

        j = floor(x), k = min(floor(y), K - 2), a = x - j, b = y - k,
        value = (1 - a) [(1 - b) t[j, k] + b t[j, k+1]] + a [(1 - b) t[j+1, k] + b t[j+1, k+1]]

    (evaluated as t0 + (t1 - t0) b, then along x the same way); above the last node in y the
    last cell extrapolates linearly, x needs no clamp (the tables' periodic last row).
    """
    j = int(x)
    wx = x - j
    k = int(y)
    last = table.shape[1] - 2
    if k > last:
        k = last
    wy = y - k
    near = table[j, k] + (table[j, k + 1] - table[j, k]) * wy
    far = table[j + 1, k] + (table[j + 1, k + 1] - table[j + 1, k]) * wy
    return float(near + (far - near) * wx)


#: the lookup compiled without floating-point liberties (the locked-rotor kernel)
bilinear = njit(cache=True)(_bilinear)
#: the same lookup inlined into the drive kernel as numba IR, so compiled with the kernel's
#: options (FASTMATH) and cached with it (not on its own: that would share the on-disk cache
#: entry of :data:`bilinear`)
bilinear_fastmath = njit(inline="always")(_bilinear)


@kernel_part
def flux_step(
    motor: MotorConstants,
    flux_current: np.ndarray,
    x: float,
    psi0: float,
    i0: float,
    u: float,
    h: float,
) -> tuple[float, float]:
    """(psi1 [Wb], i1 [A]) of one step of h [s] of a phase at the mean voltage u [V] from
    (psi0 [Wb], i0 [A]) at the table angle x, by the trapezoidal rule:

        psi1* = psi0 + h (u - R i0),   i1 = i(x, psi1*)   (the explicit step)
        psi1  = psi1* - h R (i1 - i0) / 2               (= psi0 + h (u - R (i0 + i1) / 2))

    The correction is h R / (2 L_inc), about 1e-4 of the step, so i1 is kept from the
    explicit step: it differs from i(x, psi1) by about 1e-4 of the step's current change,
    enters the next step only through R i0, and that step's current is read from the table
    at its own psi. Second order in h (the explicit step alone is first order: its error in
    R int i dt sets the chopping frequency; docs/srm.md).
    When psi1* <= 0 (the diodes block inside the step, which the caller handles) it returns
    (psi1*, :func:`virtual_current`) uncorrected.
    """
    ps1 = psi0 + h * (u - motor.resistance * i0)
    if ps1 <= 0.0:
        return ps1, virtual_current(i0, psi0, ps1)
    i1 = bilinear_fastmath(flux_current, x, ps1 * motor.psi_scale)
    d_psi = -0.5 * h * motor.resistance * (i1 - i0)
    if ps1 + d_psi > 0.0:
        ps1 += d_psi
    return ps1, i1


@njit(cache=True)
def interpolate(ts: np.ndarray, ys: np.ndarray, t: float, ptr: int) -> tuple[float, int]:
    """(y(t), ptr): linear interpolation of the samples (ts, ys) (K,) at t, ends held, with a
    monotone search pointer ptr (the sample interval [ts[ptr], ts[ptr+1]] containing t)."""
    last = ts.shape[0] - 2
    while ptr < last and ts[ptr + 1] <= t:
        ptr += 1
    t0 = ts[ptr]
    t1 = ts[ptr + 1]
    w = (t - t0) / (t1 - t0)
    if w < 0.0:
        w = 0.0
    elif w > 1.0:
        w = 1.0
    return ys[ptr] + (ys[ptr + 1] - ys[ptr]) * w, ptr


@njit(cache=True, nogil=True)
def locked_rotor_kernel(
    motor: MotorConstants,
    flux_current: np.ndarray,
    theta_phase: float,
    voltage: float,
    h: float,
    n_steps: int,
    out_current: np.ndarray,
) -> None:
    """Voltage step into one phase at a fixed phase angle [rad]; out_current[n] = i(n h) [A],
    n = 0..n_steps (shape (n_steps + 1,)).

    The drive's own flux-linkage step :func:`flux_step` (inlined, compiled here without
    floating-point liberties) and flux table; psi is held at 0 when the step would make it
    negative (i = i(theta, 0)).
    """
    x = theta_phase * motor.theta_scale
    psi = 0.0
    i = 0.0
    out_current[0] = 0.0
    for n in range(n_steps):
        psi, i = flux_step(motor, flux_current, x, psi, i, voltage, h)
        if psi <= 0.0:
            psi = 0.0
            i = bilinear(flux_current, x, 0.0)
        out_current[n + 1] = i


@kernel_part
def freewheel_slope(
    motor: MotorConstants,
    inverse_inductance: np.ndarray,
    motional_current_rate: np.ndarray,
    x: float,
    i: float,
    speed: float,
) -> tuple[float, float]:
    """(di/dt [A/s] of a freewheeling phase (U = 0), 1 / L_inc [1/H]) at the table angle
    x = theta theta_scale and the current i [A], speed omega [rad/s]:

        di/dt = -(R i + omega dpsi/dtheta) / L_inc = -R i [1/L_inc] - omega [(dpsi/dtheta)/L_inc]

    from the freewheel tables.
    """
    y = i * motor.current_scale
    inv_l = bilinear_fastmath(inverse_inductance, x, y)
    rate = bilinear_fastmath(motional_current_rate, x, y)
    return -motor.resistance * i * inv_l - speed * rate, inv_l


@kernel_part
def phase_angle(theta: float, k: int, motor: MotorConstants) -> float:
    """theta_k = (theta - k eps) mod tau_r [rad] for a rotor angle theta in [0, tau_r)."""
    thk = theta - k * motor.stroke
    if thk < 0.0:
        thk += motor.pitch
    return thk


@kernel_part
def electromagnetic_torque(
    theta: float, phase_state: np.ndarray, motor: MotorConstants, flux_torque: np.ndarray
) -> float:
    """sum_k T(theta_k, psi_k) over the energised phases [N m], from the flux table."""
    total = 0.0
    for k in range(motor.phases):
        psi = phase_state[k].psi
        if psi > 0.0:
            x = phase_angle(theta, k, motor) * motor.theta_scale
            total += bilinear_fastmath(flux_torque, x, psi * motor.psi_scale)
    return total


@kernel_part
def speed_controller(
    loop: SpeedLoop, speed: float, integrator: float, dt_ctrl: float
) -> tuple[float, float]:
    """(T*, I) of the speed PI (:class:`SpeedLoop`) at a tick, conditional integration."""
    e = loop.speed_reference - speed
    unsat = loop.kp * e + integrator
    t_lim = loop.torque_limit
    if not ((unsat >= t_lim and e > 0.0) or (unsat <= -t_lim and e < 0.0)):
        integrator += loop.ki * e * dt_ctrl
    tref = loop.kp * e + integrator
    if tref > t_lim:
        tref = t_lim
    elif tref < -t_lim:
        tref = -t_lim
    return tref, integrator


@kernel_part
def update_references(
    theta: float,
    tref: float,
    speed: float,
    inv_dt_ctrl: float,
    phase_state: np.ndarray,
    motor: MotorConstants,
    current_reference: np.ndarray,
    inverse_inductance: np.ndarray,
    motional_current_rate: np.ndarray,
) -> bool:
    """The phases' current references, bands and chopping decisions at a tick (module
    docstring); returns whether a reference was lowered to I_max - b (clamped).

    i*_k = ref(theta_k, u) with u = min(1, sqrt(|T*| / T_scale)) (braking at tau_r - theta_k),
    0 outside the motoring window; b_k = max(b narrowed to max(i*, b/2) below b,
    V_dc MIN_BAND_CROSSING_TIME / (2 L_inc(theta_k, i*_k))); soft chopping freewheels in fall
    (rise) mode if di/dt|_(U=0) - di*/dt < -2 b_k / SOFT_CHOP_CROSSING_TIME (> +...).
    """
    u = math.sqrt(abs(tref) * (1.0 / motor.torque_scale))
    if u > 1.0:
        u = 1.0
    y = u * (current_reference.shape[1] - 1)
    band_floor = 0.5 * motor.band
    half_v_tau = 0.5 * motor.bus_voltage * MIN_BAND_CROSSING_TIME
    slew_min = 2.0 / SOFT_CHOP_CROSSING_TIME  # [1/s] times the band: 2 b / tau
    any_clamped = False
    for k in range(motor.phases):
        ph = phase_state[k]
        thp = phase_angle(theta, k, motor)
        thk = motor.pitch - thp if tref < 0.0 else thp
        if tref == 0.0 or thk < motor.window_on or thk > motor.window_off:
            ph.current_reference = 0.0
            continue
        rk = bilinear_fastmath(current_reference, thk * motor.theta_scale, y)
        # band of this phase until the next tick, from the reference point (theta_k, i*_k)
        # only, so it does not depend on the chopping phase
        bk = motor.band
        if rk < bk:
            bk = rk if rk > band_floor else band_floor
        fw, inv_l = freewheel_slope(
            motor, inverse_inductance, motional_current_rate, thp * motor.theta_scale, rk, speed
        )
        bmin = half_v_tau * inv_l
        if bk < bmin:
            bk = bmin
        if rk + bk > motor.current_limit:
            # the top of the band is the current limit: the current never exceeds it
            rk = motor.current_limit - bk
            any_clamped = True
        rdot = (rk - ph.current_reference) * inv_dt_ctrl
        ph.current_reference = rk
        ph.band = bk
        if motor.soft_chopping:
            # chopping mode from the reference point too
            ph.fall_freewheels = fw - rdot < -slew_min * bk
            ph.rise_freewheels = fw - rdot > slew_min * bk
    return any_clamped


@kernel_part
def hysteresis_comparator(
    mode: int, level: float, i1: float, ph: Record, current_limit: float
) -> tuple[bool, float, int, float]:
    """(switched, threshold [A], mode, new level) of the comparator of a referenced phase
    whose current reaches i1 [A] at the end of the step (module docstring).

    rise mode: at i >= i* + b to fall mode (0 if freewheeling there, else -1); freewheeling in
    rise mode (soft chopping) at i <= i* - 2b back to +1. Fall mode: at i <= i* - b (if above
    zero) to rise mode (0 if freewheeling there, else +1); freewheeling at
    i >= min(i* + 2b, I_max) to -1.
    """
    r = ph.current_reference
    bk = ph.band
    bk2 = 2.0 * bk
    switched = False
    threshold = 0.0
    new_level = level
    if mode == RISE:
        if i1 >= r + bk:
            switched = True
            threshold = r + bk
            mode = FALL
            new_level = 0.0 if ph.fall_freewheels else -1.0
        elif level == 0.0 and i1 <= r - bk2 and r - bk2 > 0.0:
            switched = True
            threshold = r - bk2
            new_level = 1.0
    else:
        if i1 <= r - bk and r - bk > 0.0:
            switched = True
            threshold = r - bk
            mode = RISE
            new_level = 0.0 if ph.rise_freewheels else 1.0
        elif level == 0.0 and i1 >= min(r + bk2, current_limit):
            switched = True
            threshold = min(r + bk2, current_limit)
            new_level = -1.0
    return switched, threshold, mode, new_level


@kernel_part
def start_level(ph: Record) -> tuple[int, float]:
    """(mode, switch level s) of an active phase (record ``ph``) at the start of a step:
    de-fluxing at s = -1 when unreferenced; a phase taking up its reference rises (+1) below
    it and falls (-1) above it; otherwise the comparator's mode and level carry over."""
    if ph.current_reference <= 0.0:
        return DEFLUX, -1.0
    if ph.mode in (IDLE, DEFLUX):
        if ph.current < ph.current_reference:
            return RISE, 1.0
        return FALL, -1.0
    return ph.mode, ph.level


@kernel_part
def virtual_current(i0: float, psi0: float, psi1: float) -> float:
    """The end current [A] of a step whose flux linkage ends at psi1 <= 0: i0 psi1 / psi0
    (negative, i ~ psi near zero) from psi0 > 0, else 0."""
    if psi0 > 0.0:
        return i0 * psi1 / psi0
    return 0.0


@kernel_part
def crossing_voltage(
    i0: float, i1: float, threshold: float, level: float, new_level: float, vdc: float
) -> float:
    """Mean phase voltage [V] of a step in which the comparator switches from ``level`` to
    ``new_level`` where i crosses ``threshold``: (alpha s_old + (1 - alpha) s_new) V_dc, with
    alpha = (threshold - i0) / (i1 - i0) clipped to [0, 1] (0 when i1 = i0)."""
    den = i1 - i0
    alpha = 0.0
    if den != 0.0:
        alpha = (threshold - i0) / den
        if alpha < 0.0:
            alpha = 0.0
        elif alpha > 1.0:
            alpha = 1.0
    return (alpha * level + (1.0 - alpha) * new_level) * vdc


@kernel_part
def zero_crossing(
    psi0: float, psi1: float, ueff: float, referenced: bool, h: float, vdc: float
) -> tuple[float, float, int, float]:
    """(U_eff [V], psi1 [Wb], mode, level) of a step whose flux linkage would end at
    psi1 <= 0: the diodes block at the fraction f = psi0 / (psi0 - psi1) of the step. An
    unreferenced phase idles there (U_eff = f U, psi1 = 0); a referenced one (lower threshold
    below zero) is turned on by the comparator at that instant (U_eff = f U + (1 - f) V_dc,
    psi1 = (1 - f) h V_dc, rise mode)."""
    frac = psi0 / (psi0 - psi1) if psi0 > psi1 else 0.0
    if not referenced:
        return ueff * frac, 0.0, IDLE, 0.0
    return ueff * frac + (1.0 - frac) * vdc, (1.0 - frac) * h * vdc, RISE, 1.0


@kernel_part
def speed_segment(
    ts: np.ndarray, speed: np.ndarray, tm: float, ptr: int
) -> tuple[float, float, float, int]:
    """(a, b, t_end, ptr): the prescribed speed omega(t) = a + b t [rad/s] on the sample
    interval of the samples (ts, speed) (K,) containing tm [s], valid up to t_end (held
    beyond the last sample: b = 0)."""
    n = ts.shape[0]
    while ptr < n - 2 and ts[ptr + 1] <= tm:
        ptr += 1
    if tm >= ts[n - 1]:
        return speed[n - 1], 0.0, np.inf, ptr
    slope = (speed[ptr + 1] - speed[ptr]) / (ts[ptr + 1] - ts[ptr])
    return speed[ptr] - slope * ts[ptr], slope, ts[ptr + 1], ptr


@kernel_part
def start_bucket(
    sums: Record,
    phase_state: np.ndarray,
    current_sum: np.ndarray,
    voltage_sum: np.ndarray,
    current_low: np.ndarray,
    current_high: np.ndarray,
    idle_seen: np.ndarray,
) -> None:
    """Reset the running sums of an output bucket: ``sums`` (BUCKET_SUMS record) and the
    per-phase (m,) current and voltage sums, current min and max, idle flags."""
    for k in range(phase_state.shape[0]):
        current_low[k] = np.inf
        current_high[k] = -np.inf
        current_sum[k] = 0.0
        voltage_sum[k] = 0.0
        idle_seen[k] = phase_state[k].psi <= 0.0
    sums.torque_sum = 0.0
    sums.samples = 0
    sums.torque_min = np.inf
    sums.torque_max = -np.inf
    sums.torque_reference_sum = 0.0
    sums.speed_sum = 0.0
    sums.untracked_ticks = 0
    sums.clamped_steps = 0


@kernel_part
def close_bucket(
    out: KernelOutputs,
    bucket: int,
    steps: int,
    sums: Record,
    phase_state: np.ndarray,
    current_sum: np.ndarray,
    voltage_sum: np.ndarray,
    current_low: np.ndarray,
    current_high: np.ndarray,
    idle_seen: np.ndarray,
    torque_sample: float,
    torque_reference: float,
    speed: float,
    record_voltage: bool,
) -> None:
    """Write bucket ``bucket`` of ``steps`` steps into ``out``: per phase min / max (0 included
    when the phase was idle in it), mean and last current, mean voltage, the peak current; the
    torque statistics of its samples (the last torque sample, torque reference and speed when
    it has none) and its untracked and clamped fractions."""
    inv = 1.0 / steps
    for k in range(phase_state.shape[0]):
        lo = current_low[k]
        hi = current_high[k]
        if idle_seen[k]:
            if lo > 0.0:
                lo = 0.0
            if hi < 0.0:
                hi = 0.0
        out.current_min[k, bucket] = lo
        out.current_max[k, bucket] = hi
        out.current_mean[k, bucket] = current_sum[k] * inv
        out.current_last[k, bucket] = phase_state[k].current
        if record_voltage:
            out.voltage_mean[k, bucket] = voltage_sum[k] * inv
        if hi > out.peak_current[k]:
            out.peak_current[k] = hi
    n = sums.samples
    tinv = 1.0 / n if n > 0 else 0.0
    out.torque_mean[bucket] = sums.torque_sum * tinv
    out.torque_min[bucket] = sums.torque_min if n > 0 else torque_sample
    out.torque_max[bucket] = sums.torque_max if n > 0 else torque_sample
    out.torque_reference_mean[bucket] = (
        sums.torque_reference_sum * tinv if n > 0 else torque_reference
    )
    out.speed_mean[bucket] = sums.speed_sum * tinv if n > 0 else speed
    out.untracked_fraction[bucket] = sums.untracked_ticks * tinv
    out.clamped_fraction[bucket] = sums.clamped_steps * inv


@kernel_part
def add_tick_sample(
    sums: Record, torque: float, torque_reference: float, speed: float, untracked: bool
) -> None:
    """Add a control tick's torque sample [N m], torque reference [N m], speed [rad/s] and
    untracked flag to the bucket's running sums (BUCKET_SUMS record)."""
    sums.torque_sum += torque
    sums.samples += 1
    if torque < sums.torque_min:
        sums.torque_min = torque
    if torque > sums.torque_max:
        sums.torque_max = torque
    sums.torque_reference_sum += torque_reference
    sums.speed_sum += speed
    if untracked:
        sums.untracked_ticks += 1


@kernel_part
def untracked(phase_state: np.ndarray) -> bool:
    """Whether a referenced phase current is outside [i* - 2b, i* + 2b]."""
    for k in range(phase_state.shape[0]):
        ph = phase_state[k]
        r = ph.current_reference
        if r > 0.0 and (ph.current < r - 2.0 * ph.band or ph.current > r + 2.0 * ph.band):
            return True
    return False


@kernel_part
def all_phases_idle(phase_state: np.ndarray) -> bool:
    """Whether every phase is de-fluxed and unreferenced (none can start before a tick)."""
    for k in range(phase_state.shape[0]):
        if phase_state[k].psi > 0.0 or phase_state[k].current_reference > 0.0:
            return False
    return True


@njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def motor_kernel(
    motor: MotorConstants,
    tables: MotorTables,
    refs: References,
    loop: SpeedLoop,
    t0: float,
    h: float,
    n_steps: int,
    n_bucket: int,
    n_ctrl: int,
    record_voltage: bool,
    out: KernelOutputs,
    drive_state: np.ndarray,
    phase_state: np.ndarray,
) -> None:
    """Simulate one motor for n_steps steps of h seconds (see the module docstring).

    Inputs: the motor (:class:`MotorConstants`, :class:`MotorTables`), the open-loop
    references (:class:`References`, ignored in closed loop), the speed loop
    (:class:`SpeedLoop`), buckets of n_bucket steps and a control tick every n_ctrl steps.
    ``drive_state`` (1,) DRIVE_STATE and ``phase_state`` (m,) PHASE_STATE are the drive's state
    at the start (:func:`fresh_state`, or a previous run's end) and are overwritten with the
    state at the end. Step n of this run starts at t = origin + (steps + n) h (time_origin,
    steps of the state); t0 is only used by a fresh state (started False) to read the initial
    speed. Outputs: ``out`` (:class:`KernelOutputs`, zeroed, B = ceil(n_steps / n_bucket)
    buckets); the mechanical work is split into totals.mechanical_work up to the last torque
    sample and the state's open_work from it to the final state (which a resumed run counts
    again from its carried sample).

    Every n_ctrl steps (a control tick) the reference is updated and the electromagnetic
    torque sum_k T(theta_k, psi_k) is sampled, both at the start of the step; the torque
    statistics, the torque error, the "untracked" test and the mechanical work (trapezoidal in
    the rotor angle between samples, closed to the final state) use these samples; the
    closed-loop mechanics holds the last sample.
    """
    m = motor.phases
    vdc = motor.bus_voltage
    flux_current, flux_torque, inverse_inductance, motional_current_rate, current_reference = tables
    sample_times, torque_samples, speed_samples = refs
    bus_energy = out.bus_energy
    current_square = out.current_square
    st = drive_state[0]
    dt_ctrl = n_ctrl * h
    inv_dt_ctrl = 1.0 / dt_ctrl
    i_start = np.empty(m)
    for k in range(m):
        i_start[k] = phase_state[k].current
    sums = np.zeros(1, dtype=BUCKET_SUMS)[0]
    idle_seen = np.zeros(m, dtype=np.bool_)
    current_sum = np.zeros(m)
    voltage_sum = np.zeros(m)
    current_low = np.zeros(m)
    current_high = np.zeros(m)

    theta = st.theta
    theta_unwrapped = st.theta_unwrapped
    ptr_t = 0
    ptr_w = 0
    w_a = 0.0  # speed on the current sample interval: w = w_a + w_b * t
    w_b = 0.0
    w_next = -np.inf  # end of that interval; recomputed when passed
    if st.started:
        w = st.speed
        t_origin = st.time_origin
    else:
        if loop.enabled:
            w = loop.initial_speed
        else:
            w, ptr_w = interpolate(sample_times, speed_samples, t0, ptr_w)
        t_origin = t0
    steps0 = st.steps
    tref = st.torque_reference
    any_clamped = st.any_clamped
    all_idle = st.all_idle
    t_sample = st.torque_sample
    theta_sample = st.theta_sample
    integ = st.speed_integrator
    ctrl = st.steps_since_tick
    bucket = 0
    pos = 0
    e_mech = 0.0
    err2 = 0.0
    ref2 = 0.0

    for n in range(n_steps):
        t = t_origin + (steps0 + n) * h
        if pos == 0:
            start_bucket(
                sums, phase_state, current_sum, voltage_sum, current_low, current_high, idle_seen
            )

        # ---- control tick: torque reference and phase current references ---------------------
        if ctrl == 0:
            if loop.enabled:
                tref, integ = speed_controller(loop, w, integ, dt_ctrl)
            else:
                tref, ptr_t = interpolate(sample_times, torque_samples, t, ptr_t)
            any_clamped = update_references(
                theta,
                tref,
                w,
                inv_dt_ctrl,
                phase_state,
                motor,
                current_reference,
                inverse_inductance,
                motional_current_rate,
            )
            # torque sample at the tick instant (state at the start of the step, so the
            # sampling times do not depend on the step), torque error and mechanical work
            all_idle = all_phases_idle(phase_state)
            t_total = electromagnetic_torque(theta, phase_state, motor, flux_torque)
            e_mech += 0.5 * (t_sample + t_total) * (theta_unwrapped - theta_sample)
            t_sample = t_total
            theta_sample = theta_unwrapped
            d = t_total - tref
            err2 += d * d
            ref2 += tref * tref
            add_tick_sample(sums, t_total, tref, w, untracked(phase_state))
        ctrl += 1
        if ctrl == n_ctrl:
            ctrl = 0

        # ---- rotor angle over the step (speed at the midpoint: exact for linear samples) ----
        if not loop.enabled:
            tm = t + 0.5 * h
            if tm >= w_next:
                w_a, w_b, w_next, ptr_w = speed_segment(sample_times, speed_samples, tm, ptr_w)
            w = w_a + w_b * tm
        dth = w * h
        theta += dth
        if theta >= motor.pitch:
            theta -= motor.pitch
        elif theta < 0.0:
            theta += motor.pitch
        theta_unwrapped += dth

        # ---- phases (none can start before the next tick if all were idle at this one) --------
        for k in range(0 if all_idle else m):
            ph = phase_state[k]
            if ph.current_reference <= 0.0 and ph.psi <= 0.0:
                continue
            # one step of the phase (module docstring): psi1 = psi0 + h (U - R i0), i1 from
            # the flux table; a comparator switch inside the step redoes it with the mean
            # voltage; psi reaching zero idles or restarts the phase
            x = phase_angle(theta, k, motor) * motor.theta_scale
            i0 = ph.current
            ps = ph.psi
            referenced = ph.current_reference > 0.0
            md, lv = start_level(ph)
            ueff = lv * vdc
            ps1, i1 = flux_step(motor, flux_current, x, ps, i0, ueff, h)
            if referenced:
                switched, threshold, md, lv_new = hysteresis_comparator(
                    md, lv, i1, ph, motor.current_limit
                )
                if switched:
                    ueff = crossing_voltage(i0, i1, threshold, lv, lv_new, vdc)
                    lv = lv_new
                    ps1, i1 = flux_step(motor, flux_current, x, ps, i0, ueff, h)
            if ps1 <= 0.0:
                ueff, ps1, md, lv = zero_crossing(ps, ps1, ueff, referenced, h, vdc)
                i1 = (
                    bilinear_fastmath(flux_current, x, ps1 * motor.psi_scale) if referenced else 0.0
                )
            ph.psi = ps1
            ph.current = i1
            ph.level = lv
            ph.mode = md
            bus_energy[k] += ueff * (i0 + i1)
            current_square[k] += i1 * i1
            current_sum[k] += i1
            if record_voltage:
                voltage_sum[k] += ueff
            if i1 < current_low[k]:
                current_low[k] = i1
            if i1 > current_high[k]:
                current_high[k] = i1
            if md == IDLE:  # de-fluxed in this step
                idle_seen[k] = True

        # ---- mechanics (closed loop) and accumulators ----------------------------------------
        if loop.enabled:
            tl = loop.load_torque if t + h > loop.load_time else 0.0
            w += h * (t_sample - tl - loop.friction * w) / loop.inertia
        if any_clamped:
            sums.clamped_steps += 1

        pos += 1
        if pos == n_bucket or n == n_steps - 1:
            close_bucket(
                out,
                bucket,
                pos,
                sums,
                phase_state,
                current_sum,
                voltage_sum,
                current_low,
                current_high,
                idle_seen,
                t_sample,
                tref,
                w,
                record_voltage,
            )
            bucket += 1
            pos = 0

    # the mechanical work from the last torque sample to the final state (not yet closed: a
    # resumed run continues the trapezoid from the carried sample)
    t_total = electromagnetic_torque(theta, phase_state, motor, flux_torque)
    totals = out.totals[0]
    totals.mechanical_work = e_mech
    totals.torque_error_square = err2 * dt_ctrl
    totals.torque_reference_square = ref2 * dt_ctrl
    for k in range(m):
        # trapezoidal rules: sum_n (i_n^2 + i_n+1^2)/2 = sum_n i_n+1^2 - i_end^2/2 + i_0^2/2
        i_end = phase_state[k].current
        current_square[k] = h * (
            current_square[k] - 0.5 * i_end * i_end + 0.5 * i_start[k] * i_start[k]
        )
        bus_energy[k] = 0.5 * h * bus_energy[k]
    st.theta = theta
    st.theta_unwrapped = theta_unwrapped
    st.speed = w
    st.torque_reference = tref
    st.steps_since_tick = ctrl
    st.any_clamped = any_clamped
    st.all_idle = all_idle
    st.torque_sample = t_sample
    st.theta_sample = theta_sample
    st.speed_integrator = integ
    st.started = True
    st.time_origin = t_origin
    st.steps = steps0 + n_steps
    st.open_work = 0.5 * (t_sample + t_total) * (theta_unwrapped - theta_sample)

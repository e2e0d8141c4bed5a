"""Compiled (numba ``njit(cache=True)``) kernels of the switching-level SRM drive simulation.

The kernels release the GIL (``nogil=True``) and touch only the arrays passed to them, so
several motors or requests can run in parallel threads.

One motor, m phases, each fed by an asymmetric half-bridge whose phase voltage is
U_k = s_k V_dc with s_k in {+1, 0, -1} (both switches on / one on, freewheeling / both off,
diodes conducting). Diodes block a negative current, so i_k >= 0 and when the flux reaches
zero under a non-positive voltage the phase stays at psi = i = 0.

State per phase: the flux linkage psi_k (corrected eq. 11, saturation kept):

    dpsi_k/dt = U_k - R i_k,      i_k = i(theta_k, psi_k),   T_k = T(theta_k, i_k)

integrated with a fixed step h (explicit in the small R i term; psi is advanced exactly for
the piecewise-constant U). Current and torque come from the bilinear flux table of
:mod:`model.srm.tables`. The rotor angle advances by h * omega(t + h/2) (exact for the
piecewise-linear speed samples), theta_k = theta - k eps (mod tau_r).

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

Resumable runs. Everything the kernel keeps from one step to the next is an input and an
output: the per-phase state ``phase_state`` (m, PH_SIZE) (flux linkage, current, current
reference, band, switch level, hysteresis mode, soft-chopping decisions) and the drive state
``state`` (ST_SIZE,) (rotor angle, wrapped and unwrapped; speed; torque reference; steps since
the last control tick; clamp and idle flags of the last tick; the last torque sample and its
angle, for the mechanical work; the speed PI's integrator; the time origin and the steps done
since it). A run of N steps therefore gives the same result as k consecutive runs of N / k
steps each started from the previous one's final state (bit for bit when every run but the
last ends on an output-bucket boundary: the step times are origin + n h with the same
integer n). :func:`fresh_state` is the de-energised start of a new run.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: the band of a phase is widened so that crossing it (2 b) at +V_dc takes at least this
#: long [s]: 2 b >= V_dc MIN_BAND_CROSSING_TIME / L_inc, a switching-frequency bound of about
#: 1 / (2 * 5 us) = 100 kHz (it only acts near the unaligned position of low-inductance motors)
MIN_BAND_CROSSING_TIME = 5e-6

#: soft chopping freewheels (U = 0) only if that moves the current across the whole band 2b
#: (relative to its moving reference) within this time [s]; otherwise it chops hard
SOFT_CHOP_CROSSING_TIME = 250e-6

IDLE = 0
RISE = 1
FALL = 2
DEFLUX = 3

# indices of the closed-loop parameter vector
LOOP_ENABLED = 0
LOOP_J = 1
LOOP_B = 2
LOOP_WREF = 3
LOOP_KP = 4
LOOP_KI = 5
LOOP_TMAX = 6
LOOP_TLOAD_T = 7
LOOP_TLOAD = 8
LOOP_W0 = 9
LOOP_SIZE = 10

# indices of the totals vector
TOT_EMECH = 0  # int T omega dt [J]
TOT_ERR2 = 1  # int (T - T*)^2 dt [N^2 m^2 s]
TOT_REF2 = 2  # int T*^2 dt
TOT_THETA = 3  # unwrapped rotor angle at the end [rad]
TOT_SPEED = 4  # speed at the end [rad/s]
TOT_EMECH_OPEN = 5  # int T omega dt from the last torque sample to the final state [J]
TOT_SIZE = 6

# indices of the drive state vector (input and output of the kernel)
ST_THETA = 0  # rotor angle wrapped to [0, tau_r) [rad]
ST_THETA_UNWRAPPED = 1  # unwrapped rotor angle [rad]
ST_SPEED = 2  # rotor speed used at the last step (closed loop: the mechanical state) [rad/s]
ST_TREF = 3  # torque reference of the last control tick [N m]
ST_CTRL = 4  # steps since the last control tick (0: a tick at the next step) [-]
ST_ANY_CLAMPED = 5  # the last tick clamped a reference at the current limit (0/1)
ST_ALL_IDLE = 6  # every phase was idle and unreferenced at the last tick (0/1)
ST_T_SAMPLE = 7  # last torque sample [N m]
ST_THETA_SAMPLE = 8  # unwrapped rotor angle of that sample [rad]
ST_INTEG = 9  # integrator of the closed-loop speed PI [N m]
ST_STARTED = 10  # 0: a fresh run (speed read at t0), 1: resumed
ST_T_ORIGIN = 11  # time of step 0 of the run [s]
ST_STEPS = 12  # steps simulated since the origin [-]
ST_EMECH_OPEN = 13  # TOT_EMECH_OPEN of the run that ended here [J] (a resumed run recounts it)
ST_SIZE = 14

# columns of the per-phase state (m, PH_SIZE)
PH_PSI = 0  # flux linkage [Wb]
PH_CURRENT = 1  # current [A]
PH_IREF = 2  # current reference of the last tick [A]
PH_BAND = 3  # hysteresis half-band of the last tick [A]
PH_LEVEL = 4  # switch level s in {+1, 0, -1} [-]
PH_MODE = 5  # IDLE, RISE, FALL or DEFLUX
PH_FALL_FREE = 6  # soft chopping: freewheel (not -1) in fall mode (0/1)
PH_RISE_FREE = 7  # soft chopping: freewheel (not +1) in rise mode (0/1)
PH_SIZE = 8


def fresh_state(
    phases: int, band: float, theta0: float, pitch: float
) -> tuple[np.ndarray, np.ndarray]:
    """(state (ST_SIZE,), phase_state (phases, PH_SIZE)) of a new run: de-energised phases
    (psi = i = 0, IDLE, band ``band`` [A]), the rotor at ``theta0`` [rad] (unwrapped; wrapped
    into [0, pitch)); the run's time origin is the kernel's t0."""
    state = np.zeros(ST_SIZE)
    state[ST_THETA] = theta0 % pitch
    state[ST_THETA_UNWRAPPED] = theta0
    state[ST_ALL_IDLE] = 1.0
    state[ST_THETA_SAMPLE] = theta0
    phase_state = np.zeros((phases, PH_SIZE))
    phase_state[:, PH_BAND] = band
    phase_state[:, PH_MODE] = IDLE
    return state, phase_state


@njit(cache=True)
def flux_lookup(flux: np.ndarray, x: float, y: float, n_th: int, n_psi: int) -> tuple[float, float]:
    """Bilinear (i, T) at table coordinates x = theta * theta_scale, y = psi * psi_scale."""
    j = int(x)
    wx = x - j
    k = int(y)
    if k > n_psi - 1:
        k = n_psi - 1
    wy = y - k
    a0 = flux[j, k, 0]
    a1 = flux[j, k + 1, 0]
    b0 = flux[j + 1, k, 0]
    b1 = flux[j + 1, k + 1, 0]
    ia = a0 + (a1 - a0) * wy
    ib = b0 + (b1 - b0) * wy
    c0 = flux[j, k, 1]
    c1 = flux[j, k + 1, 1]
    d0 = flux[j + 1, k, 1]
    d1 = flux[j + 1, k + 1, 1]
    ta = c0 + (c1 - c0) * wy
    tb = d0 + (d1 - d0) * wy
    return ia + (ib - ia) * wx, ta + (tb - ta) * wx


@njit(cache=True)
def freewheel_slope(
    fwt: np.ndarray, x: float, i: float, i_scale: float, R: float, w: float
) -> tuple[float, float]:
    """(di/dt [A/s] of a freewheeling phase (U = 0), 1 / L_inc [1/H]) at table angle x, current i.

    di/dt = -(R i + w dpsi/dtheta) / L_inc, from the freewheel table's 1/L_inc and
    (dpsi/dtheta)/L_inc read bilinearly (:mod:`model.srm.tables`).
    """
    n_i = fwt.shape[1] - 1
    j = int(x)
    wx = x - j
    y = i * i_scale
    k = int(y)
    if k > n_i - 1:
        k = n_i - 1
    wy = y - k
    pa = fwt[j, k, 0] + (fwt[j, k + 1, 0] - fwt[j, k, 0]) * wy
    pb = fwt[j + 1, k, 0] + (fwt[j + 1, k + 1, 0] - fwt[j + 1, k, 0]) * wy
    qa = fwt[j, k, 1] + (fwt[j, k + 1, 1] - fwt[j, k, 1]) * wy
    qb = fwt[j + 1, k, 1] + (fwt[j + 1, k + 1, 1] - fwt[j + 1, k, 1]) * wy
    inv_l = pa + (pb - pa) * wx
    return -R * i * inv_l - w * (qa + (qb - qa) * wx), inv_l


@njit(cache=True, nogil=True)
def locked_rotor_kernel(
    flux: np.ndarray,
    th_scale: float,
    psi_scale: float,
    theta_phase: float,
    voltage: float,
    resistance: float,
    h: float,
    n_steps: int,
    out_current: np.ndarray,
) -> None:
    """Voltage step into one phase at a fixed phase angle; out_current[n] = i(n h), n=0..n_steps.

    Same flux-linkage update and table as the drive: psi += h (U - R i), i = table(theta, psi).
    """
    n_th = flux.shape[0] - 2
    n_psi = flux.shape[1] - 1
    x = theta_phase * th_scale
    psi = 0.0
    i = 0.0
    out_current[0] = 0.0
    for n in range(n_steps):
        psi = psi + h * (voltage - resistance * i)
        if psi < 0.0:
            psi = 0.0
        i, _ = flux_lookup(flux, x, psi * psi_scale, n_th, n_psi)
        out_current[n + 1] = i


@njit(cache=True)
def _interp(ts: np.ndarray, ys: np.ndarray, t: float, ptr: int) -> tuple[float, int]:
    """Linear interpolation of (ts, ys) at t with a monotone search pointer (clamped ends)."""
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


@njit(cache=True)
def current_lookup(flux: np.ndarray, x: float, y: float, n_th: int, n_psi: int) -> float:
    """Bilinear current only (see :func:`flux_lookup`)."""
    j = int(x)
    wx = x - j
    k = int(y)
    if k > n_psi - 1:
        k = n_psi - 1
    wy = y - k
    a0 = flux[j, k, 0]
    a1 = flux[j, k + 1, 0]
    b0 = flux[j + 1, k, 0]
    b1 = flux[j + 1, k + 1, 0]
    ia = a0 + (a1 - a0) * wy
    ib = b0 + (b1 - b0) * wy
    return float(ia + (ib - ia) * wx)


@njit(cache=True)
def torque_lookup(flux: np.ndarray, x: float, y: float, n_th: int, n_psi: int) -> float:
    """Bilinear torque only (see :func:`flux_lookup`)."""
    j = int(x)
    wx = x - j
    k = int(y)
    if k > n_psi - 1:
        k = n_psi - 1
    wy = y - k
    a0 = flux[j, k, 1]
    a1 = flux[j, k + 1, 1]
    b0 = flux[j + 1, k, 1]
    b1 = flux[j + 1, k + 1, 1]
    ia = a0 + (a1 - a0) * wy
    ib = b0 + (b1 - b0) * wy
    return float(ia + (ib - ia) * wx)


@njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract", "nsz", "arcp"})
def motor_kernel(
    t0: float,
    h: float,
    n_steps: int,
    n_bucket: int,
    n_ctrl: int,
    ts: np.ndarray,
    torque_ref: np.ndarray,
    speed: np.ndarray,
    loop: np.ndarray,
    m: int,
    R: float,
    vdc: float,
    band: float,
    soft: bool,
    i_lim: float,
    flux: np.ndarray,
    th_scale: float,
    psi_scale: float,
    fwt: np.ndarray,
    i_scale: float,
    ref: np.ndarray,
    ref_th_scale: float,
    torque_scale: float,
    pitch: float,
    stroke: float,
    window_on: float,
    window_off: float,
    record_voltage: bool,
    i_min: np.ndarray,
    i_max: np.ndarray,
    i_mean: np.ndarray,
    i_last: np.ndarray,
    v_mean: np.ndarray,
    t_mean: np.ndarray,
    t_min: np.ndarray,
    t_max: np.ndarray,
    tref_mean: np.ndarray,
    w_mean: np.ndarray,
    untracked: np.ndarray,
    clamped: np.ndarray,
    isq: np.ndarray,
    ebus: np.ndarray,
    ipeak: np.ndarray,
    totals: np.ndarray,
    state: np.ndarray,
    phase_state: np.ndarray,
) -> None:
    """Simulate one motor for n_steps steps of h seconds (see the module docstring).

    Inputs: sample times ts (K,), EM torque reference torque_ref (K,) [N m] and motor speed
    speed (K,) [rad/s] (ignored in closed loop), closed-loop vector ``loop`` (LOOP_* indices),
    the motoring window [window_on, window_off] [rad]. ``state`` (ST_SIZE,) and
    ``phase_state`` (m, PH_SIZE) are the drive's state at the start (:func:`fresh_state`, or a
    previous run's end) and are overwritten with the state at the end. Step n of this run
    starts at t = origin + (steps + n) h (ST_T_ORIGIN, ST_STEPS of the state); t0 is only
    used by a fresh state (ST_STARTED = 0) to read the initial speed.
    Outputs (preallocated, B = ceil(n_steps / n_bucket) buckets): per phase and bucket (m, B)
    i_min, i_max, i_mean, i_last [A], v_mean [V]; per bucket (B,) t_mean, t_min, t_max,
    tref_mean [N m], w_mean [rad/s], untracked (of the ticks), clamped (of the steps)
    [fractions]; per phase (m,)
    isq = int i^2 dt [A^2 s], ebus = int U i dt [J], ipeak [A] over this run; totals (TOT_*,
    the mechanical work split into TOT_EMECH up to the last torque sample and TOT_EMECH_OPEN
    from it to the final state, which a resumed run counts again from its carried sample).

    Every n_ctrl steps (a control tick) the reference is updated and the electromagnetic
    torque sum_k T(theta_k, psi_k) is sampled, both at the start of the step; the torque
    statistics, the torque error, the "untracked" test and the mechanical work (trapezoidal in
    the rotor angle between samples, closed to the final state) use these samples; the
    closed-loop mechanics holds the last sample.
    """
    n_th = flux.shape[0] - 2
    n_psi = flux.shape[1] - 1
    n_u = ref.shape[1] - 1
    n_samp = ts.shape[0]
    inv_tscale = 1.0 / torque_scale
    closed = loop[LOOP_ENABLED] > 0.5
    J = loop[LOOP_J]
    Bf = loop[LOOP_B]
    w_ref = loop[LOOP_WREF]
    kp = loop[LOOP_KP]
    ki = loop[LOOP_KI]
    t_lim = loop[LOOP_TMAX]
    t_load_at = loop[LOOP_TLOAD_T]
    t_load = loop[LOOP_TLOAD]
    integ = state[ST_INTEG]
    dt_ctrl = n_ctrl * h
    inv_dt_ctrl = 1.0 / dt_ctrl
    band_floor = 0.5 * band
    half_v_tau = 0.5 * vdc * MIN_BAND_CROSSING_TIME
    slew_min = 2.0 / SOFT_CHOP_CROSSING_TIME  # [1/s] times the band: 2 b / tau

    psi = np.empty(m)
    cur = np.empty(m)
    iref = np.empty(m)
    bandk = np.empty(m)
    fall_free = np.empty(m, dtype=np.bool_)
    rise_free = np.empty(m, dtype=np.bool_)
    lev = np.empty(m)
    mode = np.empty(m, dtype=np.int64)
    i_start = np.empty(m)
    for k in range(m):
        psi[k] = phase_state[k, PH_PSI]
        cur[k] = phase_state[k, PH_CURRENT]
        iref[k] = phase_state[k, PH_IREF]
        bandk[k] = phase_state[k, PH_BAND]
        lev[k] = phase_state[k, PH_LEVEL]
        mode[k] = int(phase_state[k, PH_MODE])
        fall_free[k] = phase_state[k, PH_FALL_FREE] > 0.5
        rise_free[k] = phase_state[k, PH_RISE_FREE] > 0.5
        i_start[k] = cur[k]
    idle_seen = np.zeros(m, dtype=np.bool_)
    bsum_i = np.zeros(m)
    bsum_v = np.zeros(m)
    bmin_i = np.zeros(m)
    bmax_i = np.zeros(m)

    theta = state[ST_THETA]
    theta_unwrapped = state[ST_THETA_UNWRAPPED]
    ptr_t = 0
    ptr_w = 0
    w_a = 0.0  # speed on the current sample interval: w = w_a + w_b * t
    w_b = 0.0
    w_next = -np.inf  # end of that interval; recomputed when passed
    if state[ST_STARTED] > 0.5:
        w = state[ST_SPEED]
        t_origin = state[ST_T_ORIGIN]
    else:
        if closed:
            w = loop[LOOP_W0]
        else:
            w, ptr_w = _interp(ts, speed, t0, ptr_w)
        t_origin = t0
    steps0 = int(state[ST_STEPS])
    tref = state[ST_TREF]
    any_clamped = state[ST_ANY_CLAMPED] > 0.5
    all_idle = state[ST_ALL_IDLE] > 0.5
    t_sample = state[ST_T_SAMPLE]
    theta_sample = state[ST_THETA_SAMPLE]
    bucket = 0
    pos = 0
    ctrl = int(state[ST_CTRL])
    b_t_sum = 0.0
    b_t_n = 0
    b_t_min = 0.0
    b_t_max = 0.0
    b_tref_sum = 0.0
    b_w_sum = 0.0
    b_untr = 0
    b_clamp = 0
    e_mech = 0.0
    err2 = 0.0
    ref2 = 0.0

    for n in range(n_steps):
        t = t_origin + (steps0 + n) * h
        if pos == 0:
            for k in range(m):
                bmin_i[k] = np.inf
                bmax_i[k] = -np.inf
                bsum_i[k] = 0.0
                bsum_v[k] = 0.0
                idle_seen[k] = psi[k] <= 0.0
            b_t_sum = 0.0
            b_t_n = 0
            b_t_min = np.inf
            b_t_max = -np.inf
            b_tref_sum = 0.0
            b_w_sum = 0.0
            b_untr = 0
            b_clamp = 0

        # ---- control tick: torque reference and phase current references ---------------------
        tick = ctrl == 0
        if tick:
            if closed:
                # speed PI with conditional integration (no wind-up while the output is at
                # its limit and the error would push it further)
                e = w_ref - w
                unsat = kp * e + integ
                if not ((unsat >= t_lim and e > 0.0) or (unsat <= -t_lim and e < 0.0)):
                    integ += ki * e * dt_ctrl
                tref = kp * e + integ
                if tref > t_lim:
                    tref = t_lim
                elif tref < -t_lim:
                    tref = -t_lim
            else:
                tref, ptr_t = _interp(ts, torque_ref, t, ptr_t)
            u = math.sqrt(abs(tref) * inv_tscale)
            if u > 1.0:
                u = 1.0
            yu = u * n_u
            ku = int(yu)
            if ku > n_u - 1:
                ku = n_u - 1
            wu = yu - ku
            any_clamped = False
            for k in range(m):
                thk = theta - k * stroke
                if thk < 0.0:
                    thk += pitch
                if tref < 0.0:
                    thk = pitch - thk
                if tref == 0.0 or thk < window_on or thk > window_off:
                    iref[k] = 0.0
                    continue
                xr = thk * ref_th_scale
                jr = int(xr)
                wr = xr - jr
                r0 = ref[jr, ku] + (ref[jr, ku + 1] - ref[jr, ku]) * wu
                r1 = ref[jr + 1, ku] + (ref[jr + 1, ku + 1] - ref[jr + 1, ku]) * wu
                rk = r0 + (r1 - r0) * wr
                # band of this phase until the next tick, from the reference point (theta_k,
                # i*_k) only, so it does not depend on the chopping phase
                bk = band
                if rk < bk:
                    bk = rk if rk > band_floor else band_floor
                thp = theta - k * stroke
                if thp < 0.0:
                    thp += pitch
                fw, inv_l = freewheel_slope(fwt, thp * th_scale, rk, i_scale, R, w)
                bmin = half_v_tau * inv_l
                if bk < bmin:
                    bk = bmin
                if rk + bk > i_lim:
                    # the top of the band is the current limit: the current never exceeds it
                    rk = i_lim - bk
                    any_clamped = True
                rdot = (rk - iref[k]) * inv_dt_ctrl
                iref[k] = rk
                bandk[k] = bk
                if soft:
                    # chopping mode from the reference point too
                    fall_free[k] = fw - rdot < -slew_min * bk
                    rise_free[k] = fw - rdot > slew_min * bk
            # torque sample at the tick instant (state at the start of the step, so the
            # sampling times do not depend on the step), torque error and mechanical work
            t_total = 0.0
            untr = False
            all_idle = True
            for k in range(m):
                if psi[k] > 0.0 or iref[k] > 0.0:
                    all_idle = False
                if psi[k] > 0.0:
                    thk = theta - k * stroke
                    if thk < 0.0:
                        thk += pitch
                    t_total += torque_lookup(flux, thk * th_scale, psi[k] * psi_scale, n_th, n_psi)
                r = iref[k]
                if r > 0.0 and (cur[k] < r - 2.0 * bandk[k] or cur[k] > r + 2.0 * bandk[k]):
                    untr = True
            e_mech += 0.5 * (t_sample + t_total) * (theta_unwrapped - theta_sample)
            t_sample = t_total
            theta_sample = theta_unwrapped
            d = t_total - tref
            err2 += d * d
            ref2 += tref * tref
            b_t_sum += t_total
            b_t_n += 1
            if t_total < b_t_min:
                b_t_min = t_total
            if t_total > b_t_max:
                b_t_max = t_total
            b_tref_sum += tref
            b_w_sum += w
            if untr:
                b_untr += 1
        ctrl += 1
        if ctrl == n_ctrl:
            ctrl = 0

        # ---- rotor angle over the step (speed at the midpoint: exact for linear samples) ----
        if not closed:
            tm = t + 0.5 * h
            if tm >= w_next:
                while ptr_w < n_samp - 2 and ts[ptr_w + 1] <= tm:
                    ptr_w += 1
                if tm >= ts[n_samp - 1]:
                    w_b = 0.0
                    w_a = speed[n_samp - 1]
                    w_next = np.inf
                else:
                    w_b = (speed[ptr_w + 1] - speed[ptr_w]) / (ts[ptr_w + 1] - ts[ptr_w])
                    w_a = speed[ptr_w] - w_b * ts[ptr_w]
                    w_next = ts[ptr_w + 1]
            w = w_a + w_b * tm
        dth = w * h
        theta += dth
        if theta >= pitch:
            theta -= pitch
        elif theta < 0.0:
            theta += pitch
        theta_unwrapped += dth

        # ---- phases (none can start before the next tick if all were idle at this one) --------
        for k in range(0 if all_idle else m):
            r = iref[k]
            ps = psi[k]
            if r <= 0.0 and ps <= 0.0:
                continue
            thk = theta - k * stroke
            if thk < 0.0:
                thk += pitch
            xk = thk * th_scale
            i0 = cur[k]
            md = mode[k]
            if r <= 0.0:
                lv = -1.0
                md = DEFLUX
            elif md in (IDLE, DEFLUX):
                if i0 < r:
                    md = RISE
                    lv = 1.0
                else:
                    md = FALL
                    lv = -1.0
            else:
                lv = lev[k]
            ueff = lv * vdc
            ps1 = ps + h * (ueff - R * i0)
            if ps1 > 0.0:
                i1 = current_lookup(flux, xk, ps1 * psi_scale, n_th, n_psi)
            elif ps > 0.0:
                i1 = i0 * ps1 / ps  # virtual (negative) end current, i ~ psi near zero
            else:
                i1 = 0.0
            if r > 0.0:
                bk = bandk[k]
                bk2 = 2.0 * bk
                sw = False
                thr = 0.0
                lv_new = lv
                if md == RISE:
                    if i1 >= r + bk:
                        sw = True
                        thr = r + bk
                        md = FALL
                        lv_new = 0.0 if fall_free[k] else -1.0
                    elif lv == 0.0 and i1 <= r - bk2 and r - bk2 > 0.0:
                        sw = True
                        thr = r - bk2
                        lv_new = 1.0
                else:
                    if i1 <= r - bk and r - bk > 0.0:
                        sw = True
                        thr = r - bk
                        md = RISE
                        lv_new = 0.0 if rise_free[k] else 1.0
                    elif lv == 0.0 and i1 >= min(r + bk2, i_lim):
                        sw = True
                        thr = min(r + bk2, i_lim)
                        lv_new = -1.0
                if sw:
                    # the comparator switches where i crosses thr inside the step
                    den = i1 - i0
                    alpha = 0.0
                    if den != 0.0:
                        alpha = (thr - i0) / den
                        if alpha < 0.0:
                            alpha = 0.0
                        elif alpha > 1.0:
                            alpha = 1.0
                    ueff = (alpha * lv + (1.0 - alpha) * lv_new) * vdc
                    lv = lv_new
                    ps1 = ps + h * (ueff - R * i0)
                    if ps1 > 0.0:
                        i1 = current_lookup(flux, xk, ps1 * psi_scale, n_th, n_psi)
            if ps1 <= 0.0:
                # the current reaches zero inside the step (fraction frac); the diodes block it
                frac = ps / (ps - ps1) if ps > ps1 else 0.0
                if r <= 0.0:
                    ueff = ueff * frac
                    ps1 = 0.0
                    i1 = 0.0
                    md = IDLE
                    lv = 0.0
                    idle_seen[k] = True
                else:
                    # still referenced (lower threshold below zero): the comparator turns the
                    # phase on at that instant
                    ueff = ueff * frac + (1.0 - frac) * vdc
                    ps1 = (1.0 - frac) * h * vdc
                    i1 = current_lookup(flux, xk, ps1 * psi_scale, n_th, n_psi)
                    md = RISE
                    lv = 1.0
            psi[k] = ps1
            cur[k] = i1
            lev[k] = lv
            mode[k] = md
            ebus[k] += ueff * (i0 + i1)
            isq[k] += i1 * i1
            bsum_i[k] += i1
            if record_voltage:
                bsum_v[k] += ueff
            if i1 < bmin_i[k]:
                bmin_i[k] = i1
            if i1 > bmax_i[k]:
                bmax_i[k] = i1

        # ---- mechanics (closed loop) and accumulators ----------------------------------------
        if closed:
            tl = t_load if t + h > t_load_at else 0.0
            w += h * (t_sample - tl - Bf * w) / J
        if any_clamped:
            b_clamp += 1

        pos += 1
        if pos == n_bucket or n == n_steps - 1:
            inv = 1.0 / pos
            for k in range(m):
                lo = bmin_i[k]
                hi = bmax_i[k]
                if idle_seen[k]:
                    if lo > 0.0:
                        lo = 0.0
                    if hi < 0.0:
                        hi = 0.0
                i_min[k, bucket] = lo
                i_max[k, bucket] = hi
                i_mean[k, bucket] = bsum_i[k] * inv
                i_last[k, bucket] = cur[k]
                if record_voltage:
                    v_mean[k, bucket] = bsum_v[k] * inv
                if hi > ipeak[k]:
                    ipeak[k] = hi
            tinv = 1.0 / b_t_n if b_t_n > 0 else 0.0
            t_mean[bucket] = b_t_sum * tinv
            t_min[bucket] = b_t_min if b_t_n > 0 else t_sample
            t_max[bucket] = b_t_max if b_t_n > 0 else t_sample
            tref_mean[bucket] = b_tref_sum * tinv if b_t_n > 0 else tref
            w_mean[bucket] = b_w_sum * tinv if b_t_n > 0 else w
            untracked[bucket] = b_untr * tinv
            clamped[bucket] = b_clamp * inv
            bucket += 1
            pos = 0

    # the mechanical work from the last torque sample to the final state (not yet closed: a
    # resumed run continues the trapezoid from the carried sample)
    t_total = 0.0
    for k in range(m):
        if psi[k] > 0.0:
            thk = theta - k * stroke
            if thk < 0.0:
                thk += pitch
            t_total += torque_lookup(flux, thk * th_scale, psi[k] * psi_scale, n_th, n_psi)
    totals[TOT_EMECH] = e_mech
    totals[TOT_EMECH_OPEN] = 0.5 * (t_sample + t_total) * (theta_unwrapped - theta_sample)
    totals[TOT_ERR2] = err2 * dt_ctrl
    totals[TOT_REF2] = ref2 * dt_ctrl
    totals[TOT_THETA] = theta_unwrapped
    totals[TOT_SPEED] = w
    for k in range(m):
        phase_state[k, PH_PSI] = psi[k]
        phase_state[k, PH_CURRENT] = cur[k]
        phase_state[k, PH_IREF] = iref[k]
        phase_state[k, PH_BAND] = bandk[k]
        phase_state[k, PH_LEVEL] = lev[k]
        phase_state[k, PH_MODE] = mode[k]
        phase_state[k, PH_FALL_FREE] = 1.0 if fall_free[k] else 0.0
        phase_state[k, PH_RISE_FREE] = 1.0 if rise_free[k] else 0.0
        # trapezoidal rules: sum_n (i_n^2 + i_n+1^2)/2 = sum_n i_n+1^2 - i_end^2/2 + i_0^2/2
        isq[k] = h * (isq[k] - 0.5 * cur[k] * cur[k] + 0.5 * i_start[k] * i_start[k])
        ebus[k] = 0.5 * h * ebus[k]
    state[ST_THETA] = theta
    state[ST_THETA_UNWRAPPED] = theta_unwrapped
    state[ST_SPEED] = w
    state[ST_TREF] = tref
    state[ST_CTRL] = ctrl
    state[ST_ANY_CLAMPED] = 1.0 if any_clamped else 0.0
    state[ST_ALL_IDLE] = 1.0 if all_idle else 0.0
    state[ST_T_SAMPLE] = t_sample
    state[ST_THETA_SAMPLE] = theta_sample
    state[ST_INTEG] = integ
    state[ST_STARTED] = 1.0
    state[ST_T_ORIGIN] = t_origin
    state[ST_STEPS] = steps0 + n_steps
    state[ST_EMECH_OPEN] = totals[TOT_EMECH_OPEN]

"""The tracking controller: plan feed-forward + TV-LQR feedback, time governor, saturation.

Notation: t real time, tau plan time (the path parameter), sigma = the speed scale of the
re-timed reference, h the controller period, T_max the motor torque limit. Per period
(sample k, measured state y_k = (x, y, psi, V, omega)):

1. **Reference** at the path parameter tau_k, re-timed by sigma_k (Hollerbach's time scaling
   of a path): position and heading of the plan at tau_k, speeds scaled,

       V_r = sigma v(tau),  omega_r = sigma omega(tau),
       Vdot_r = sigma^2 a(tau) + sigmadot v(tau),
       omegadot_r = sigma^2 alpha(tau) + sigmadot omega(tau),

   with (v, omega, a, alpha) the plan's speed, yaw rate and accelerations. sigma = 1 is the
   plan itself.
2. **Error** in the path frame, e = (e_a, e_c, e_psi, e_V, e_omega) (:mod:`tracking.linearize`),
   e_psi wrapped to (-pi, pi], plus the integral states (z_a, z_c).
3. **Feed-forward**: the plan's torque plus the exact change of eq. (15) under the re-timing,

       T_ff = T_plan(tau) + ID(s_r(sigma), acc_r(sigma, sigmadot)) - ID(s_r(1), acc_r(1, 0)),

   ID the model's inverse dynamics (``model.dynamics.functions()['inverse_wheel']``, motor
   side); for the dissipation-free model this is sigma^2 T_plan + sigmadot T_sigma. Minus the
   torque that cancels the estimated extra gyroscopic accelerations (c_V omega_r^2,
   c_omega V_r omega_r), its common and differential parts c = (T_L + T_R)/2,
   d = (T_R - T_L)/2 are then multiplied by the estimated torque inflation rho = (rho_c, rho_d)
   (:mod:`tracking.estimator`; certainty equivalence: the plant needs rho times the model's
   torque for the same motion).
4. **Feedback** u_k = -K(tau_k) [e_k; z_k] (:mod:`tracking.lqr`), held over the period; e_a
   is measured against the schedule point tau_s (below) and capped, the other errors at tau.
5. **Command** to the torque loop over the period: sat(T_ff(tau(t)) + u_k) with
   tau(t) = tau_k + taudot_k (t - t_k), the plan torque linearly interpolated at tau(t) and the
   re-timing term linearly between the period's ends; sat at +-T_max (:func:`saturate`, with
   steering priority and a reserve for large speed corrections).
6. **Anti-windup**: conditional integration (z frozen in a period whose command saturates) or
   back-calculation (dz/dt = e_p - k_aw K_z^+ (T_sat - T_cmd), which moves the unsaturated
   command back to the limit at rate k_aw). z_a is cleared when the reference reaches the
   goal: it compensated kinetic friction, which vanishes at rest.
7. **Time governor**, three parts.

   *Speed scale* (anticipation of the torque limit). With the plant needing rho_c |c| + rho_d |d|
   on its busier motor and the torque of the re-timed plan scaling as sigma^2, the fastest
   admissible scale at plan time tau' is

       sigma*(tau') = min(1, sqrt(beta T_max / (rho_c |c'(tau')| + rho_d |d'(tau')|))),
       beta = 1 - g_m max(0, rho_c - 1, rho_d - 1) - r,

   (c', d' the plan's modes with the gyroscopic correction; beta leaves the feedback a share
   of the torque proportional to the model error, and at least the reserve r, 1 % of T_max
   by default: a plan at the limit leaves the feedback nothing otherwise. With the SRM drives
   in the loop, which deliver their command to about 0.3 %, staircase-tight, a plan at 99 %
   of the limit, left the path by 60-120 mm for 2-3 of 11 initial rotor angles without it,
   and stays within 0.05 mm for every angle with it, arriving 0.09 s after its clock
   instead of 0.04 s). The target is the smallest sigma* over the look-ahead [tau, tau + H]
   and sigma follows it as a first-order lag of time constant T_s, its rate bounded; sigma
   stays 1 when the plant matches the model (rho = 1 and a demand within the estimator's
   dead band) and the plan is followed exactly in time.

   *Path parameter* (the robot's projection). With the reference moving at taudot v along
   t_hat and its frame turning at taudot omega, the along-track error obeys exactly
   de_a/dt = V cos e_psi + taudot omega e_c - taudot v. With the metric
   |dp|^2 + L^2 dpsi^2 the progress error g = v e_a + L^2 omega e_psi (so that a turn in place
   is tracked too) obeys dg/dt = -k_g g for

       taudot = (v V cos e_psi + L^2 omega omega_y + k_g g) / (v^2 + L^2 omega^2 - v omega e_c),

   clipped to [0, taudot_max]. Where sqrt(v^2 + L^2 omega^2) is below v_lo the path cannot be
   re-timed by position (the plan starts or stops): taudot = sigma there and the LQR acts on
   e_a; between v_lo and v_hi the two are blended linearly. Once tau reaches t_f the holding
   gain acts on the goal at rest.

   *Schedule*: tau_s advances at sigma and stays within ``schedule_lead`` of tau; the LQR's
   along-track error (and its integral) is taken against it, capped at
   ``schedule_error_cap``, so a robot that lags for a reason the speed scale does not explain
   (rolling resistance) is brought back onto the schedule without being pulled across a bend.

The governor keeps the reference where the robot is and slows it where the plant cannot
deliver the plan's torque, so a robot that differs from the model follows the plan's path,
arriving later, instead of being pulled diagonally towards a time-indexed reference that has
run ahead round a corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from model.dynamics import FloatArray, functions
from model.params import RobotParams
from tracking.estimator import GainEstimator
from tracking.linearize import world_jacobians
from tracking.lqr import Gains
from tracking.options import ControllerOptions
from tracking.reference import Reference


def saturate(
    T: FloatArray,
    limit: float,
    steering_priority: bool = True,
    feedforward: FloatArray | None = None,
    reserve: float = 0.3,
    reserve_threshold: float = 0.1,
) -> FloatArray:
    """Saturate motor torques (..., 2) (left, right) at +-limit [N m].

    Without priority each torque is clipped. With steering priority the command is split into
    the common part c = (T_L + T_R)/2 (drives V) and the differential part d = (T_R - T_L)/2
    (drives omega); d is clipped first, to +-(limit - k) with the reserve
    k = clip(|c - c_ff| - reserve_threshold limit, 0, reserve limit), then c to
    +-(limit - |d|); T_L = c - d, T_R = c + d. Both satisfy |T_i| <= limit. The reserve keeps
    part of the limit for a large correction c - c_ff of the speed loop (c_ff the common part
    of ``feedforward``, (..., 2), zero if None): a robot that cannot brake while it steers at
    the limit speeds up in a bend (through a45 omega^2) and never recovers. Small corrections
    (below the threshold) never take torque from steering, which would feed back into yaw.
    A command with both torques within the limit is returned unchanged.
    """
    T = np.asarray(T, dtype=float)
    if not steering_priority:
        return np.clip(T, -limit, limit)
    c = 0.5 * (T[..., 0] + T[..., 1])
    c_ff = 0.0 if feedforward is None else 0.5 * (feedforward[..., 0] + feedforward[..., 1])
    keep = np.clip(np.abs(c - c_ff) - reserve_threshold * limit, 0.0, reserve * limit)
    d = np.clip(0.5 * (T[..., 1] - T[..., 0]), -(limit - keep), limit - keep)
    room = limit - np.abs(d)
    c = np.clip(c, -room, room)
    out = np.clip(np.stack([c - d, c + d], axis=-1), -limit, limit)
    # a command within the limit is delivered as it is (the reserve is for a saturated one)
    inside = np.all(np.abs(T) <= limit, axis=-1, keepdims=True)
    return np.asarray(np.where(inside, T, out), dtype=float)


def to_common(T: FloatArray) -> FloatArray:
    """(T_L, T_R) -> (c, d) = ((T_L + T_R)/2, (T_R - T_L)/2), last axis."""
    T = np.asarray(T, dtype=float)
    return np.stack([0.5 * (T[..., 0] + T[..., 1]), 0.5 * (T[..., 1] - T[..., 0])], axis=-1)


def from_common(cd: FloatArray) -> FloatArray:
    """(c, d) -> (T_L, T_R) = (c - d, c + d), last axis."""
    cd = np.asarray(cd, dtype=float)
    return np.stack([cd[..., 0] - cd[..., 1], cd[..., 0] + cd[..., 1]], axis=-1)


def wrap_angle(a: float) -> float:
    """a wrapped to (-pi, pi] [rad]."""
    return float(math.atan2(math.sin(a), math.cos(a)))


@dataclass(frozen=True)
class Command:
    """One controller output for the period [t_k, t_k + h).

    tau: plan time of the reference at t_k [s]; tau_rate: d tau / dt over the period [-];
    sigma, sigma_rate: speed scale [-] and its rate [1/s]; feedback: (2,) held u_k [N m];
    retime_start, retime_end: (2,) the re-timing and gyroscopic part of the feed-forward at
    the period's ends, added to the plan torque T_plan(tau(t)) (the sum then scaled by
    ``inflation`` in common/differential modes) [N m]; inflation: (rho_c, rho_d) [-];
    error: (7,) the error state fed back (e_a against the schedule, capped);
    saturated: the command at t_k exceeded the limit; holding: the goal phase.
    """

    tau: float
    tau_rate: float
    sigma: float
    sigma_rate: float
    feedback: FloatArray
    retime_start: FloatArray
    retime_end: FloatArray
    inflation: FloatArray
    error: FloatArray
    saturated: bool
    holding: bool


class TrackingController:
    """Stateful controller for one run (create a new one per run).

    Args:
        reference: the plan to follow.
        gains: gains from :func:`tracking.lqr.compute_gains` for the same plan and rate.
        robot: the planning model (for the inverse dynamics of the re-timing and the estimator).
        options: the controller options the gains were computed with.
    """

    def __init__(
        self,
        reference: Reference,
        gains: Gains,
        robot: RobotParams,
        options: ControllerOptions,
        measurement_delay: float = 0.0,
    ) -> None:
        self.reference = reference
        self.gains = gains
        self.robot = robot
        self.options = options
        self.period = gains.period
        self.limit = gains.torque_limit
        self.tau = 0.0
        self.sigma = 1.0
        self.tau_s = 0.0
        self.z = np.zeros(2)
        self._held = False
        self.estimator = GainEstimator(robot, self.period, options.estimator_forget_time)
        self._pvec = robot.vector()
        self._inv = functions()["inverse_wheel"]
        self._wheel_per_motor = robot.gear_efficiency * robot.gear_ratio
        self._cd_plan = to_common(reference.torques)  # (K_T, 2) plan's (c, d)
        st = reference.state(reference.torque_t)
        self._q_plan = np.column_stack([st[:, 4] ** 2, st[:, 3] * st[:, 4]])  # (omega^2, V omega)
        _, B = world_jacobians(robot, reference.states[:1], np.zeros((1, 2)))
        # acceleration per unit of common / differential torque: (2 B[3,0], 2 B[4,1])
        self._mode_gain = np.array([2.0 * B[0, 3, 0], 2.0 * B[0, 4, 1]])
        self._last: FloatArray | None = None
        self._cmd: Command | None = None
        # torque profiles of past periods, newest last, for the estimator: the pair of
        # measurements (k-1, k) spans [t_k-1 - d, t_k - d], i.e. round(d / h) periods back
        self._delay_periods = round(measurement_delay / self.period)
        self._profiles: list[FloatArray] = []

    # ---- re-timing ----------------------------------------------------------------------
    def _retime_torque(self, tau: float, sigma: float, sigma_rate: float) -> FloatArray:
        """ID(s_r(sigma), acc_r(sigma, sigmadot)) - ID(s_r(1), acc_r(1, 0)), motor side (2,)."""
        if sigma == 1.0 and sigma_rate == 0.0:
            return np.zeros(2)
        ref = self.reference
        s = ref.state(np.array([tau]))[0]
        acc = ref.acceleration(np.array([tau]))[0]
        s_sig = s.copy()
        s_sig[3:] *= sigma
        acc_sig = sigma**2 * acc + sigma_rate * s[3:]
        M = self._inv(np.column_stack([s_sig, s]), np.column_stack([acc_sig, acc]), self._pvec)
        M = np.asarray(M, dtype=float)
        return np.asarray((M[:, 0] - M[:, 1]) / self._wheel_per_motor, dtype=float)

    def _sigma_target(self, rho: FloatArray, gyro: FloatArray) -> float:
        """Smallest sigma*(tau') over the look-ahead (see the module docstring)."""
        opts = self.options
        ref = self.reference
        if np.all(rho <= 1.0) and not np.any(gyro):
            return 1.0
        excess = max(0.0, float(rho[0]) - 1.0, float(rho[1]) - 1.0)
        beta = max(1.0 - opts.governor_margin_gain * excess - opts.governor_reserve, 0.5)
        lo = int(np.searchsorted(ref.torque_t, self.tau, side="left"))
        hi = int(np.searchsorted(ref.torque_t, self.tau + opts.governor_lookahead, side="right"))
        lo = min(max(lo - 1, 0), ref.torque_t.size - 1)
        hi = max(hi, lo + 1)
        need = self._cd_plan[lo:hi] - self._q_plan[lo:hi] * (gyro / self._mode_gain)
        demand = float(np.max(rho[0] * np.abs(need[:, 0]) + rho[1] * np.abs(need[:, 1])))
        if demand <= beta * self.limit * (1.0 + self.estimator.dead_band):
            return 1.0
        return math.sqrt(beta * self.limit / demand)

    def _gyro_torque(self, s_r: FloatArray, gyro: FloatArray) -> FloatArray:
        """Motor torques (2,) that cancel the estimated extra gyroscopic accelerations at the
        reference state: (c, d) = -(c_V omega_r^2, c_omega V_r omega_r) / mode gains."""
        q = np.array([s_r[4] ** 2, s_r[3] * s_r[4]])
        return from_common(-gyro * q / self._mode_gain)

    def _tau_rate(
        self, v_r: float, omega_r: float, e: FloatArray, y: FloatArray, base: float
    ) -> float:
        """Path-parameter rate (the generalised projection of the module docstring)."""
        opts = self.options
        if self.tau >= self.reference.duration:
            return 0.0
        if not opts.governor:
            return base
        L2 = opts.governor_length**2
        q2 = v_r * v_r + L2 * omega_r * omega_r
        v_lo, v_hi = opts.governor_speed_band
        w = float(np.clip((math.sqrt(q2) - v_lo) / max(v_hi - v_lo, 1e-9), 0.0, 1.0))
        if w == 0.0:
            return base
        e_a, e_c, e_psi = float(e[0]), float(e[1]), float(e[2])
        g = v_r * e_a + L2 * omega_r * e_psi
        num = (
            v_r * float(y[3]) * math.cos(e_psi)
            + L2 * omega_r * float(y[4])
            + opts.governor_gain * g
        )
        den = q2 - v_r * omega_r * e_c
        den = max(den, 0.5 * q2)
        rate = float(np.clip(num / den, 0.0, opts.governor_max_rate))
        return w * rate + (1.0 - w) * base

    # ---- one period ---------------------------------------------------------------------
    def step(self, measured: FloatArray) -> Command:
        """Advance one period from the measured state (5,) (x, y, psi, V, omega)."""
        opts = self.options
        ref = self.reference
        tf = ref.duration
        h = self.period
        measured = np.asarray(measured, dtype=float)
        if opts.adapt and self._last is not None:
            past = len(self._profiles) - 1 - self._delay_periods
            if past >= 0:
                self.estimator.update(self._last, measured, self._profiles[past])
        self._last = measured.copy()
        rho = self.estimator.inflation if opts.adapt else np.ones(2)
        gyro = self.estimator.gyroscopic if opts.adapt else np.zeros(2)
        holding = self.tau >= tf - 1e-12
        if holding and not self._held:
            # at rest the kinetic friction the along-track integral compensated while moving
            # is gone (static friction is a reaction): start the holding phase from z_a = 0
            self._held = True
            if opts.reset_on_hold:
                self.z[0] = 0.0

        # speed scale: follow the look-ahead target, rate bounded
        if opts.governor and not holding:
            target = self._sigma_target(rho, gyro)
            rate = (target - self.sigma) / opts.governor_scale_time
            sigma_rate = float(np.clip(rate, -opts.governor_scale_rate, opts.governor_scale_rate))
        else:
            sigma_rate = 0.0

        plan_state = ref.state(np.array([self.tau]))[0]
        s_r = plan_state.copy()
        s_r[3:] = 0.0 if holding else s_r[3:] * self.sigma
        c, s = math.cos(s_r[2]), math.sin(s_r[2])
        dx, dy = measured[0] - s_r[0], measured[1] - s_r[1]
        e = np.array(
            [
                c * dx + s * dy,
                -s * dx + c * dy,
                wrap_angle(float(measured[2] - s_r[2])),
                measured[3] - s_r[3],
                measured[4] - s_r[4],
            ]
        )
        tau_rate = (
            0.0
            if holding
            else self._tau_rate(float(plan_state[3]), float(plan_state[4]), e, measured, self.sigma)
        )
        # along-track error against the schedule tau_s (equal to e_a when tau_s = tau)
        if opts.governor and abs(self.tau_s - self.tau) > 1e-12:
            p_s = ref.state(np.array([self.tau_s]))[0]
            e[0] = math.cos(p_s[2]) * (measured[0] - p_s[0]) + math.sin(p_s[2]) * (
                measured[1] - p_s[1]
            )
        cap = opts.schedule_error_cap
        e[0] = float(np.clip(e[0], -cap, cap))
        K = self.gains.at(self.tau)
        full = np.concatenate([e, self.z])
        u = -K @ full
        if holding:
            ff0 = np.zeros(2)
            rt0 = rt1 = np.zeros(2)
        else:
            ff0 = ref.torque(np.array([self.tau]))[0]
            tau1 = min(self.tau + tau_rate * h, tf)
            sig1 = self.sigma + sigma_rate * h
            s_r1 = ref.state(np.array([tau1]))[0]
            s_r1[3:] *= sig1
            rt0 = self._retime_torque(self.tau, self.sigma, sigma_rate) + self._gyro_torque(
                s_r, gyro
            )
            rt1 = self._retime_torque(tau1, sig1, sigma_rate) + self._gyro_torque(s_r1, gyro)
        cmd = from_common(rho * to_common(ff0 + rt0)) + u
        sat = saturate(cmd, self.limit, opts.steering_priority, cmd - u, opts.saturation_reserve)
        saturated = bool(np.any(np.abs(sat - cmd) > 1e-9 * max(1.0, self.limit)))
        if opts.integral:
            ez = e[:2].copy()
            if holding:
                ez[1] = 0.0  # z_c is not controllable at rest: frozen
            if opts.anti_windup == "conditional":
                if not saturated:
                    self.z = self.z + h * ez
            elif opts.anti_windup == "back_calculation":
                Kz = K[:, 5:]
                corr = np.linalg.pinv(Kz) @ (sat - cmd)
                self.z = self.z + h * (ez - opts.back_calculation_gain * corr)
            else:
                self.z = self.z + h * ez
        tau_now, sigma_now = self.tau, self.sigma
        if not holding:
            self.tau = min(self.tau + tau_rate * h, tf)
            self.sigma = float(np.clip(self.sigma + sigma_rate * h, 0.05, 1.0))
            lead = opts.schedule_lead
            tau_s = min(self.tau_s + sigma_now * h, tf)
            self.tau_s = float(np.clip(tau_s, self.tau - lead, self.tau + lead))
            if not opts.governor:
                self.tau_s = self.tau
        self._cmd = Command(
            tau=tau_now,
            tau_rate=tau_rate,
            sigma=sigma_now,
            sigma_rate=sigma_rate,
            feedback=u,
            retime_start=rt0,
            retime_end=rt1,
            inflation=rho,
            error=full,
            saturated=saturated,
            holding=holding,
        )
        return self._cmd

    def torque_profile(self, n_sub: int) -> FloatArray:
        """The torque command over the latest period at 2 n_sub + 1 equally spaced times
        t_k + j h / (2 n_sub), j = 0..2 n_sub, shape (2 n_sub + 1, 2) [N m]:
        sat(rho (T_plan(tau(t)) + re-timing and gyroscopic terms) + u_k), |T_i| <= T_max.

        Call once per period after :meth:`step`; the profile is kept for the estimator.
        """
        cmd = self._cmd
        if cmd is None:
            raise RuntimeError("torque_profile() before step()")
        ref = self.reference
        tf = ref.duration
        offsets = np.arange(2 * n_sub + 1) * (self.period / (2 * n_sub))
        if cmd.holding:
            ff = np.zeros((offsets.size, 2))
        else:
            frac = offsets / self.period
            tau_nodes = np.minimum(cmd.tau + cmd.tau_rate * offsets, tf)
            extra = cmd.retime_start + frac[:, None] * (cmd.retime_end - cmd.retime_start)
            ff = from_common(cmd.inflation * to_common(ref.torque(tau_nodes) + extra))
        opts = self.options
        out = saturate(
            ff + cmd.feedback, self.limit, opts.steering_priority, ff, opts.saturation_reserve
        )
        self._profiles.append(out.T.copy())
        if len(self._profiles) > self._delay_periods + 2:
            self._profiles.pop(0)
        return out

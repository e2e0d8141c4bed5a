"""Controller options (``POST /v1/track`` and ``POST /v1/plan``'s ``gains``) and the feedback
gains a plan carries on request, with the control law they belong to.

The law itself is :mod:`tracking.controller` (see ``docs/tracking.md``); this module only
describes it for clients. The size of the gains is bounded: at most :data:`MAX_GAIN_VALUES`
numbers in ``K``, i.e. :data:`MAX_GAIN_ROWS` controller periods.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from app.schemas.common import RequestModel, ResponseModel
from tracking.lqr import N_STATES
from tracking.options import ControllerSettings, Weights

#: largest number of gain values N * 2 * n_e a plan response carries (about 13 MB of JSON)
MAX_GAIN_VALUES = 1_000_000
#: largest number N of controller periods with gains (71 428: 714 s at 100 Hz, 71 s at 1 kHz)
MAX_GAIN_ROWS = MAX_GAIN_VALUES // (2 * N_STATES)


class WeightsIn(Weights, RequestModel):
    """LQR weights by Bryson's rule: the error each state may reach [SI units]; a weight
    left out keeps its default."""


class ControllerIn(ControllerSettings, RequestModel):
    """Controller options (docs/tracking.md); defaults are the tested configuration."""

    weights: WeightsIn | None = None


class GainsOptions(RequestModel):
    """Ask for the feedback gains along the plan (``{}``: the default controller).

    The gains depend on ``controller.rate``, ``controller.weights`` and
    ``controller.integral``; the other controller options select parts of the law the gains
    belong to and are returned with them (``gains.controller``)."""

    controller: ControllerIn = Field(
        default_factory=ControllerIn,
        description="the same controller options as POST /v1/track's controller",
    )


class WeightsOut(ResponseModel):
    """The LQR weights in force (Bryson's rule, see ``docs/tracking.md``)."""

    along_track: float = Field(description="e_a,max [m]")
    cross_track: float = Field(description="e_c,max [m]")
    heading: float = Field(description="e_psi,max [rad]")
    speed: float = Field(description="e_V,max [m/s]")
    yaw_rate: float = Field(description="e_omega,max [rad/s]")
    along_track_integral: float = Field(description="z_a,max [m s]")
    cross_track_integral: float = Field(description="z_c,max [m s]")
    torque_share: float = Field(description="u_share: R = I / (u_share T_max)^2 [-]")
    terminal_scale: float = Field(description="terminal weight on e_a, e_c, x Q [-]")


class ControllerOptionsOut(ResponseModel):
    """Every option of the controller the gains belong to (``tracking.ControllerOptions``),
    the request's and the defaults it left out; symbols as in the law of ``PlanGains``."""

    rate: float = Field(description="controller rate 1 / h [Hz]")
    weights: WeightsOut
    integral: bool = Field(description="integral states z_a, z_c in the law")
    anti_windup: Literal["conditional", "back_calculation", "none"]
    back_calculation_gain: float = Field(description="k_aw [1/s]")
    reset_on_hold: bool = Field(description="z_a cleared when tau reaches t_f")
    steering_priority: bool = Field(description="saturation keeps the differential part first")
    saturation_reserve: float = Field(description="r_s: share of T_max kept for speed [-]")
    governor: bool = Field(description="tau re-timed; false: tau = t")
    governor_gain: float = Field(description="k_g [1/s]")
    governor_length: float = Field(description="L [m]")
    governor_max_rate: float = Field(description="largest d tau / dt [-]")
    governor_speed_band: Annotated[list[float], Field(min_length=2, max_length=2)] = Field(
        description="(v_lo, v_hi) [m/s]"
    )
    schedule_error_cap: float = Field(description="cap on e_a [m]")
    schedule_lead: float = Field(description="largest |tau_s - tau| [s]")
    adapt: bool = Field(description="online estimate of rho and the gyroscopic terms")
    estimator_forget_time: float = Field(description="T_forget of the estimator [s]")
    governor_margin_gain: float = Field(description="g_m [-]")
    governor_reserve: float = Field(description="r: share of T_max kept for the feedback [-]")
    governor_lookahead: float = Field(description="H [s]")
    governor_scale_time: float = Field(description="T_s [s]")
    governor_scale_rate: float = Field(description="largest |d sigma / dt| [1/s]")


_Row = Annotated[list[float], Field(min_length=N_STATES, max_length=N_STATES)]
_Matrix = Annotated[list[_Row], Field(min_length=2, max_length=2)]


class PlanGains(ResponseModel):
    """Time-varying LQR feedback gains along the plan, for an on-board tracking controller
    (``docs/tracking.md``). Size: N <= 71 428 periods (N * 2 * 7 <= 1 000 000 numbers);
    larger is a 413 ``too_large`` naming ``gains.controller.rate``.

    **The law**, per controller period k, t_k = k h (h = ``period``), measured state
    (x, y, psi, V, omega); plan time tau (the path parameter, tau_0 = 0); t_f the plan's
    ``duration``; T_max = ``torque_limit``; all torques motor side, (left, right) [N m].

    1. *Reference* at tau_k from the plan's ``trajectory``: pose (x_r, y_r, psi_r) (x, y
       cubic Hermite between samples with end slopes v (cos psi, sin psi); psi, v, omega
       linear), V_r = sigma v(tau_k), omega_r = sigma omega(tau_k); V_r = omega_r = 0 once
       tau >= t_f. sigma = 1 unless the governor slows the plan (item 7).
    2. *Error state* e, measured minus reference, position in the reference's path frame:
       e_a = cos(psi_r) dx + sin(psi_r) dy (along the path, + ahead),
       e_c = -sin(psi_r) dx + cos(psi_r) dy (+ to the left), dx = x - x_r, dy = y - y_r,
       e_psi = psi - psi_r wrapped to (-pi, pi], e_V = V - V_r, e_omega = omega - omega_r,
       and the integral states z_a, z_c: e = (e_a, e_c, e_psi, e_V, e_omega, z_a, z_c)
       (``state_names``, ``state_units``). With the governor, e_a is measured against the
       schedule point tau_s (its pose) instead of tau_k; then e_a is clipped to
       +-``controller.schedule_error_cap``.
    3. *Feedback* u_k = -K(tau_k) e_k, held over [t_k, t_k + h) (zero-order hold), with
       K(tau) = ``K[j]`` (rows left, right; columns in ``state_names`` order) for
       t[j] <= tau < t[j+1] (t[N] = t_f), and ``holding`` for tau >= t_f (zero on e_c and
       z_c: at rest the cross-track error is not controllable). Sign: a positive K[j][i][m]
       lowers motor i's torque when state m is positive. Units of K: N m per unit of the
       state.
    4. *Integral states*, after u_k: (z_a, z_c) += h (e_a, e_c), from 0. Anti-windup
       ``conditional``: no update in a period whose command at t_k was clipped by the
       saturation; ``back_calculation``: (z_a, z_c) += h ((e_a, e_c) - k_aw pinv(K_z)
       (T_sat - T_cmd)) with K_z the z columns of K(tau_k); ``none``: always integrated.
       Once tau >= t_f z_c is not integrated, and z_a is set to 0 on the first such period
       (``reset_on_hold``). With ``integral`` false, z = 0 and the z columns of K are zero.
    5. *Command* over the period: T(t) = sat(T_ff(t) + u_k), T_ff(t) the plan's ``torques``
       linearly interpolated at tau(t) = tau_k + taudot_k (t - t_k) (zero once tau >= t_f).
       With ``adapt`` or sigma != 1 the feed-forward also carries the exact re-timing change
       of the model's inverse dynamics and the estimated torque inflation rho (common and
       differential modes) and gyroscopic correction (``docs/tracking.md``); with rho = 1
       and sigma = 1 these vanish.
    6. *Saturation* at T_max: with ``steering_priority``, c = (T_L + T_R)/2,
       d = (T_R - T_L)/2, c_ff the common part of T_ff, r = clip(|c - c_ff| - 0.1 T_max, 0,
       saturation_reserve T_max); d <- clip(d, +-(T_max - r)), c <- clip(c,
       +-(T_max - |d|)), T_L = c - d, T_R = c + d. Without it each torque is clipped to
       +-T_max. |T_i| <= T_max always.
    7. *Time governor* (``governor``; off: tau = t, sigma = 1). tau_k+1 = min(tau_k + h
       taudot_k, t_f) with taudot = w q + (1 - w) sigma,
       q = clip((v V cos e_psi + L^2 omega omega_m + k_g (v e_a + L^2 omega e_psi)) /
       max(v^2 + L^2 omega^2 - v omega e_c, (v^2 + L^2 omega^2)/2), 0, governor_max_rate),
       (v, omega) the plan's at tau_k, omega_m the measured yaw rate, e_a here against
       tau_k (unclipped), w = clip((sqrt(v^2 + L^2 omega^2) - v_lo) / (v_hi - v_lo), 0, 1).
       The schedule tau_s advances by h sigma and stays within ``schedule_lead`` of tau.
       The speed scale sigma (<= 1) follows the smallest admissible scale over the
       look-ahead H with a first-order lag T_s, its rate bounded; it stays 1 unless the
       online estimate (``adapt``) finds the plant needs more torque than the model, and
       then leaves the feedback at least ``governor_reserve`` of T_max (without ``adapt``,
       sigma = 1: the governor then only keeps tau at the robot's projection).
    """

    period: float = Field(description="controller period h [s]")
    t: Annotated[list[float], Field(max_length=MAX_GAIN_ROWS)] = Field(
        description="plan times t[j] = j h, j = 0..N-1, at which the rows of K apply [s]"
    )
    K: Annotated[list[_Matrix], Field(max_length=MAX_GAIN_ROWS)] = Field(
        description="the gain matrices, shape (N, 2, 7): K[j][i][m], motor i (0 left, "
        "1 right), state m (state_names) [N m per unit of the state]"
    )
    holding: _Matrix = Field(description="the gain once tau >= t_f, shape (2, 7)")
    state_names: list[str] = Field(description="the error state e, in column order")
    state_units: list[str] = Field(description="SI unit of each state, in column order")
    torque_limit: float = Field(description="T_max the command is saturated at [N m]")
    controller: ControllerOptionsOut = Field(description="the options the gains belong to")


__all__ = [
    "MAX_GAIN_ROWS",
    "MAX_GAIN_VALUES",
    "ControllerIn",
    "ControllerOptionsOut",
    "GainsOptions",
    "PlanGains",
    "WeightsIn",
    "WeightsOut",
]

"""Time-varying LQR gains along a plan, with integral states and a holding phase.

Error state (n = 7), path frame (see :mod:`tracking.linearize`):

    e = (e_a, e_c, e_psi, e_V, e_omega, z_a, z_c),   dz_a/dt = e_a,  dz_c/dt = e_c,

[m, m, rad, m/s, rad/s, m s, m s]. The continuous error dynamics along the reference,

    de/dt = F(tau) e + G(tau) u,   F = [[A, 0], [C, 0]],  G = [[B], [0]],  C = [I_2 0],

(A, B from CasADi's Jacobians of eq. 9; u the motor-side feedback torque (left, right) [N m])
are discretised at the controller period h with a zero-order hold on u, exactly:

    expm([[F, G], [0, 0]] h) = [[Phi_k, Gamma_k], [0, I]]   (:func:`batch_expm`).

The gains minimise the discrete approximation of the quadratic cost

    J = e_N^T P_N e_N + sum_k h (e_k^T Q e_k + u_k^T R u_k)

by the backward Riccati recursion (k = N-1, ..., 0)

    K_k = (h R + Gamma_k^T P_k+1 Gamma_k)^-1 Gamma_k^T P_k+1 Phi_k
    P_k = h Q + Phi_k^T P_k+1 (Phi_k - Gamma_k K_k),

and the feedback is u_k = -K_k e_k. Q and R follow Bryson's rule (:class:`Weights`).

Holding phase and terminal weight. At the goal the robot is at rest (V_r = omega_r = 0),
where the linearisation cannot move Q sideways (de_c/dt = V_r e_psi = 0: the nonholonomic
constraint; no smooth time-invariant feedback can, by Brockett's condition). The holding
controller therefore acts on the controllable part (e_a, e_psi, e_V, e_omega, z_a): its gain
is the infinite-horizon discrete LQR (DARE) of that subsystem, and e_c, z_c get zero gain
(z_c is frozen). The recursion starts from that subsystem's DARE solution P_hold, embedded,
plus ``terminal_scale`` x Q on (e_a, e_c), so that the plan's last seconds already remove
the cross-track error while the robot still moves and can steer it away.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from model.dynamics import FloatArray
from model.params import RobotParams
from planners import Limits, PlanResult
from tracking.linearize import path_jacobians
from tracking.options import ControllerOptions, Weights
from tracking.reference import Reference

#: Names of the columns of the gain matrices: the path-frame error state.
STATE_NAMES: tuple[str, ...] = ("e_a", "e_c", "e_psi", "e_V", "e_omega", "z_a", "z_c")
#: SI units of the error states, in :data:`STATE_NAMES` order.
STATE_UNITS: tuple[str, ...] = ("m", "m", "rad", "m/s", "rad/s", "m s", "m s")
N_STATES = len(STATE_NAMES)
#: Columns the holding controller acts on (e_c and z_c cannot be controlled at rest).
HOLD_STATES = (0, 2, 3, 4, 5)


@dataclass(frozen=True)
class Gains:
    """Feedback gains along a plan, u = -K e with e in :data:`STATE_NAMES` order.

    t: (K,) plan times tau_k = k h of the controller grid [s] (the last interval may be
    shorter, ending at t_f); gains: (K, 2, 7), rows (left, right) motor torque [N m] per unit
    of each error state; holding: (2, 7), the gain once tau >= t_f; period: h [s];
    torque_limit: T_max [N m] the torques are saturated at; state_names: column names;
    duration: t_f [s] (when not given, t_K-1 + h, exact when the last interval is whole).
    Row k applies over [t_k, t_k+1). Units of column j: N m per unit of state j
    (m, m, rad, m/s, rad/s, m s, m s).
    """

    t: FloatArray
    gains: FloatArray
    holding: FloatArray
    period: float
    torque_limit: float
    state_names: tuple[str, ...] = STATE_NAMES
    duration: float | None = None

    @property
    def end(self) -> float:
        """t_f [s], from which the holding gain applies."""
        return self.duration if self.duration is not None else float(self.t[-1]) + self.period

    def at(self, tau: float) -> FloatArray:
        """The gain (2, 7) in force at plan time ``tau`` [s] (the holding gain from t_f on)."""
        if tau >= self.end - 1e-12:
            return self.holding
        k = int(np.clip(np.searchsorted(self.t, tau, side="right") - 1, 0, self.t.size - 1))
        return np.asarray(self.gains[k], dtype=float)


def weight_matrices(weights: Weights, torque_limit: float) -> tuple[FloatArray, FloatArray]:
    """Q (7, 7) and R (2, 2) of Bryson's rule: Q = diag(1 / e_max^2), R = I / (u_s T_max)^2."""
    e_max = np.array(
        [
            weights.along_track,
            weights.cross_track,
            weights.heading,
            weights.speed,
            weights.yaw_rate,
            weights.along_track_integral,
            weights.cross_track_integral,
        ]
    )
    Q = np.diag(1.0 / e_max**2)
    R = np.eye(2) / (weights.torque_share * torque_limit) ** 2
    return Q, R


def batch_expm(M: FloatArray, order: int = 12) -> FloatArray:
    """exp(M) for a batch of square matrices (N, n, n): Taylor series of ``order`` terms after
    scaling by 2^-s so that every ||M 2^-s||_1 <= 1/2, then s squarings.

    The truncation error is below 0.5^(order + 1) / (order + 1)! ~ 4e-14 relative before the
    squarings (the controller grid keeps ||F h|| well below 1, so s is usually 0).
    """
    M = np.asarray(M, dtype=float)
    norm = float(np.max(np.sum(np.abs(M), axis=-2))) if M.size else 0.0
    s = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    A = M / 2.0**s
    n = M.shape[-1]
    E = np.broadcast_to(np.eye(n), M.shape).copy()
    term = E.copy()
    for k in range(1, order + 1):
        term = term @ A / k
        E += term
    for _ in range(s):
        E = E @ E
    return E


def discretise(A: FloatArray, B: FloatArray, h: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Exact ZOH discretisation of the error dynamics with integral states.

    A: (N, 5, 5), B: (N, 5, 2), h: (N,) step lengths [s]. Returns Phi (N, 7, 7),
    Gamma (N, 7, 2).
    """
    n = A.shape[0]
    M = np.zeros((n, N_STATES + 2, N_STATES + 2))
    M[:, :5, :5] = A
    M[:, 5, 0] = 1.0
    M[:, 6, 1] = 1.0
    M[:, :5, N_STATES:] = B
    E = batch_expm(M * np.asarray(h, dtype=float)[:, None, None])
    return E[:, :N_STATES, :N_STATES], E[:, :N_STATES, N_STATES:]


def holding_gain(
    robot: RobotParams,
    final_state: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    h: float,
    integral: bool,
) -> tuple[FloatArray, FloatArray]:
    """DARE gain and cost matrix of the controllable subsystem at rest at the goal.

    Returns (K_hold (2, 7), P_hold (7, 7)), zero in the e_c and z_c rows/columns (and in z_a
    without integral action).
    """
    s = np.array(final_state, dtype=float).copy()
    s[3:] = 0.0
    A, B = path_jacobians(robot, s[None, :], np.zeros((1, 2)))
    Phi, Gam = discretise(A, B, np.array([h]))
    idx = list(HOLD_STATES if integral else HOLD_STATES[:-1])
    Pr = solve_discrete_are(Phi[0][np.ix_(idx, idx)], Gam[0][idx], h * Q[np.ix_(idx, idx)], h * R)
    Br, Ar = Gam[0][idx], Phi[0][np.ix_(idx, idx)]
    Kr = np.linalg.solve(h * R + Br.T @ Pr @ Br, Br.T @ Pr @ Ar)
    K = np.zeros((2, N_STATES))
    P = np.zeros((N_STATES, N_STATES))
    K[:, idx] = Kr
    P[np.ix_(idx, idx)] = Pr
    return K, P


def controller_grid(duration: float, period: float) -> FloatArray:
    """tau_k = k h for k h < t_f, then t_f: shape (N + 1,) [s]."""
    n = int(np.ceil(duration / period - 1e-9))
    grid = np.minimum(np.arange(n + 1) * period, duration)
    grid[-1] = duration
    return np.asarray(grid, dtype=float)


def compute_gains(
    reference: Reference,
    robot: RobotParams,
    torque_limit: float,
    options: ControllerOptions | None = None,
) -> Gains:
    """TV-LQR gains along ``reference`` for the planning model ``robot`` (see module doc)."""
    opts = options or ControllerOptions()
    h = 1.0 / opts.rate
    Q, R = weight_matrices(opts.weights, torque_limit)
    if not opts.integral:
        Q[5:, 5:] = 0.0
    grid = controller_grid(reference.duration, h)
    steps = np.diff(grid)
    # linearise at the start of each interval (the feedback is held from there)
    tau = grid[:-1]
    A, B = path_jacobians(robot, reference.state(tau), reference.torque(tau))
    Phi, Gam = discretise(A, B, steps)
    if not opts.integral:
        # without integral action the z states are neither fed nor weighted: decouple them
        Phi[:, 5:, :5] = 0.0
    K_hold, P_hold = holding_gain(robot, reference.states[-1], Q, R, h, opts.integral)
    P = P_hold.copy()
    qt = opts.weights.terminal_scale
    P[0, 0] += qt * Q[0, 0]
    P[1, 1] += qt * Q[1, 1]
    K = np.zeros((tau.size, 2, N_STATES))
    for k in range(tau.size - 1, -1, -1):
        F, G = Phi[k], Gam[k]
        PG = P @ G
        K[k] = np.linalg.solve(steps[k] * R + G.T @ PG, PG.T @ F)
        P = steps[k] * Q + F.T @ P @ (F - G @ K[k])
        P = 0.5 * (P + P.T)
    return Gains(
        t=tau,
        gains=K,
        holding=K_hold,
        period=h,
        torque_limit=torque_limit,
        duration=float(reference.duration),
    )


def gains(
    plan_result: PlanResult,
    robot: RobotParams,
    limits: Limits,
    options: ControllerOptions | None = None,
) -> Gains:
    """Feedback gains along a plan for an on-board controller.

    Args:
        plan_result: a successful :func:`planners.plan` result (trajectory and torques).
        robot: the planning model's parameters (the problem's ``robot``).
        limits: the plan's limits; ``motor_torque`` is T_max, used for R and the saturation.
        options: controller options (rate, weights, integral action).

    Returns:
        :class:`Gains`: (K, 2, 7) gains on the controller grid, the holding gain and the grid.
    """
    return compute_gains(Reference.from_plan(plan_result), robot, limits.motor_torque, options)

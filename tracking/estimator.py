"""Online estimate of how the plant's response to torque and speed differs from the model.

For each channel j of eq. (9)'s last two rows (j = V: Vdot; j = omega: omegadot) the model
splits the acceleration into a torque-free part and a torque part (the dynamics are affine in
T):

    f_j(s, T) = f_j(s, 0) + g_j(s, T),   g_j(s, T) = f_j(s, T) - f_j(s, 0).

The plant is taken as the model with an unknown gain k_j on the torque part, an unknown extra
gyroscopic coefficient c_j (a different centre-of-mass offset or mass changes a45 omega^2 and
a54 V omega) and an unknown bias b_j (unmodelled dissipation such as rolling resistance):

    (w_j(t_k+1) - w_j,model(t_k+1)) / h + g_j(s_k, Tbar_k)
        = k_j g_j(s_k, Tbar_k) + c_j q_j(s_k) + b_j,      q_V = omega^2,  q_omega = V omega,

w = (V, omega) measured, w_model(t_k+1) the model's own prediction (RK4 over the period from
the measured s_k with the commanded torque profile), Tbar_k the profile's mean (Simpson). The
left side is g_j exactly when the plant is the model, so the estimate then stays at
theta = (1, 0, 0): the one-step regression has no discretisation bias. theta_j =
(k_j, c_j, b_j) is estimated by recursive least squares with exponential forgetting (factor
lambda = exp(-h / T_forget)):

    phi = (g_j, q_j, 1),  gamma = P phi / (lambda + phi^T P phi),
    theta <- theta + gamma (y - phi^T theta),  P <- (P - gamma phi^T P) / lambda,

from theta = (1, 0, 0). For a heavier plant k_V ~ m_model r_model / (m_plant r_plant) < 1.
The controller uses rho_j = 1 / k_j (the torque inflation the plant needs, clipped to
[0.5, 2], and 1 inside a dead band) and c_j to adapt its feed-forward and to re-time the
reference (:mod:`tracking.controller`); b_j is left to the integral action. The covariance's
diagonal is bounded by ``p_max`` so that it cannot wind up while a regressor is not excited
(a straight line does not excite q, turning in place does not excite q_omega).
"""

from __future__ import annotations

import numpy as np

from model.dynamics import FloatArray, functions
from model.params import RobotParams
from tracking.plant import period_integrator


class GainEstimator:
    """RLS estimator of (k_V, c_V, b_V) and (k_omega, c_omega, b_omega).

    Args:
        robot: the planning model.
        period: controller period h [s].
        forget_time: T_forget [s] of the exponential forgetting.
        dead_band: |rho - 1| below this counts as 1 (the model is taken as right) [-].
            0.2 %: a torque loop weaker than the model by more than that (the SRM drives
            deliver their command to about 0.3 % on average) must slow the reference on a
            plan at the torque limit, where the feedback has no torque left.
        p_max: bound on the covariance's diagonal [-].
    """

    def __init__(
        self,
        robot: RobotParams,
        period: float,
        forget_time: float = 3.0,
        dead_band: float = 0.002,
        p_max: float = 100.0,
    ) -> None:
        self.p = robot.vector()
        self.h = period
        self.lam = float(np.exp(-period / forget_time))
        self.dead_band = dead_band
        self.p_max = p_max
        self.theta = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
        self.P = np.stack([np.eye(3), np.eye(3)])
        self._f = functions()["f_motor"]

    def update(self, s_prev: FloatArray, s_now: FloatArray, profile: FloatArray) -> None:
        """One RLS step from consecutive measured states (5,) and the torque commanded over
        the period between them, ``profile`` (2, 2n + 1) at equally spaced times."""
        n_sub = (profile.shape[1] - 1) // 2
        pred = np.asarray(
            period_integrator(n_sub)(s_prev, profile, self.h / n_sub, self.p), dtype=float
        )[:, -1]
        w = np.full(profile.shape[1], 2.0)
        w[1::2] = 4.0
        w[0] = w[-1] = 1.0
        t_mean = profile @ (w / w.sum())
        cols = self._f(
            np.column_stack([s_prev, s_prev]), np.column_stack([np.zeros(2), t_mean]), self.p
        )
        F = np.asarray(cols, dtype=float)
        torque = F[3:5, 1] - F[3:5, 0]
        # innovation of the model's own RK4 prediction over the period, plus the model's
        # torque part: y = g exactly when the plant is the model (theta stays (1, 0, 0))
        y = (s_now[3:5] - pred[3:5]) / self.h + torque
        q = (s_prev[4] ** 2, s_prev[3] * s_prev[4])
        for j in range(2):
            phi = np.array([torque[j], q[j], 1.0])
            P = self.P[j]
            Pphi = P @ phi
            gamma = Pphi / (self.lam + phi @ Pphi)
            self.theta[j] = self.theta[j] + gamma * (y[j] - phi @ self.theta[j])
            P = (P - np.outer(gamma, Pphi)) / self.lam
            d = np.clip(np.diag(P), 1e-12, self.p_max)
            scale = np.sqrt(d / np.maximum(np.diag(P), 1e-12))
            self.P[j] = 0.5 * (P + P.T) * np.outer(scale, scale)

    @property
    def gains(self) -> FloatArray:
        """(k_V, k_omega) [-]."""
        return np.asarray(self.theta[:, 0], dtype=float)

    @property
    def gyroscopic(self) -> FloatArray:
        """(c_V [m/rad^2], c_omega [1/m]): extra coefficients of omega^2 and V omega."""
        return np.asarray(self.theta[:, 1], dtype=float)

    @property
    def inflation(self) -> FloatArray:
        """rho = (rho_c, rho_d) = 1 / k, clipped to [0.5, 2], 1 in the dead band."""
        rho = 1.0 / np.clip(self.gains, 0.5, 2.0)
        rho[np.abs(rho - 1.0) < self.dead_band] = 1.0
        return np.asarray(rho, dtype=float)

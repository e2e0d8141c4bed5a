"""The plan as a reference signal: state and feed-forward torque as functions of plan time.

A :class:`Reference` holds the planner's samples (``PlanResult.trajectory`` and
``PlanResult.torques``) on the plan's own grid t_0 = 0 < ... < t_K-1 = t_f and evaluates them
at any plan time tau in [0, t_f] (clamped outside):

- position (x, y): cubic Hermite interpolation with the end slopes
  (xdot, ydot) = V (cos psi, sin psi) of eq. (9), so the interpolated path is C^1 and its
  error is O(h^4) (h = sample period);
- heading psi, speed V, yaw rate omega: linear interpolation;
- feed-forward motor torque T_ff = (T_L, T_R) [N m]: linear interpolation, which is how the
  planner's references are meant to be followed (they are the bounded L2 projection of the
  plan's torque onto that interpolant, see :mod:`planners.references`).

After the plan (tau > t_f) the reference is the final state held at rest with zero torque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.dynamics import FloatArray
from planners import PlanResult


@dataclass(frozen=True)
class Reference:
    """Plan samples; all arrays share the plan grid ``t`` (K,) [s].

    states: (K, 5) columns (x, y, psi, V, omega) [m, m, rad, m/s, rad/s];
    accelerations: (K, 2) columns (Vdot, omegadot) [m/s^2, rad/s^2];
    torques: (K, 2) motor-side feed-forward (left, right) [N m] on the torque grid
    ``torque_t`` (K_T,), usually the same grid.
    """

    t: FloatArray
    states: FloatArray
    accelerations: FloatArray
    torque_t: FloatArray
    torques: FloatArray

    @classmethod
    def from_plan(cls, plan: PlanResult) -> Reference:
        """The reference of a successful plan (raises ``ValueError`` without a trajectory)."""
        tr, tq = plan.trajectory, plan.torques
        if tr is None or tq is None or not plan.status.ok:
            raise ValueError(f"plan has no trajectory to track (status {plan.status})")
        states = np.column_stack([tr.x, tr.y, tr.heading, tr.v, tr.omega]).astype(float)
        torques = np.column_stack([tq.left, tq.right]).astype(float)
        t = np.asarray(tr.t, dtype=float)
        if t.size < 2 or not np.all(np.diff(t) > 0):
            raise ValueError("plan times must be strictly increasing with at least 2 samples")
        acc = np.column_stack([tr.acceleration, tr.angular_acceleration]).astype(float)
        return cls(
            t=t,
            states=states,
            accelerations=acc,
            torque_t=np.asarray(tq.t, dtype=float),
            torques=torques,
        )

    @property
    def duration(self) -> float:
        """t_f [s]."""
        return float(self.t[-1])

    @property
    def goal(self) -> FloatArray:
        """Final position (x, y) [m], shape (2,)."""
        return np.asarray(self.states[-1, :2], dtype=float)

    def state(self, tau: FloatArray) -> FloatArray:
        """Reference state at plan times ``tau`` (N,), shape (N, 5); at rest after t_f."""
        tq = np.clip(np.asarray(tau, dtype=float), self.t[0], self.t[-1])
        t, s = self.t, self.states
        i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.size - 2)
        h = t[i + 1] - t[i]
        u = (tq - t[i]) / h
        out = np.empty((tq.size, 5))
        for j in (2, 3, 4):
            out[:, j] = s[i, j] + u * (s[i + 1, j] - s[i, j])
        # cubic Hermite for x, y with slopes V (cos psi, sin psi)
        h00 = (1 + 2 * u) * (1 - u) ** 2
        h10 = u * (1 - u) ** 2
        h01 = u**2 * (3 - 2 * u)
        h11 = u**2 * (u - 1)
        for j, trig in ((0, np.cos), (1, np.sin)):
            d0 = s[i, 3] * trig(s[i, 2])
            d1 = s[i + 1, 3] * trig(s[i + 1, 2])
            out[:, j] = h00 * s[i, j] + h10 * h * d0 + h01 * s[i + 1, j] + h11 * h * d1
        after = np.asarray(tau, dtype=float) > self.t[-1]
        out[after, 3:] = 0.0
        return out

    def acceleration(self, tau: FloatArray) -> FloatArray:
        """(Vdot, omegadot) at plan times ``tau`` (N,), linear, shape (N, 2); zero after t_f."""
        tau = np.asarray(tau, dtype=float)
        out = np.column_stack([np.interp(tau, self.t, self.accelerations[:, j]) for j in range(2)])
        out[tau > self.t[-1]] = 0.0
        return out

    def torque(self, tau: FloatArray) -> FloatArray:
        """Feed-forward motor torques at plan times ``tau`` (N,), shape (N, 2); zero after t_f."""
        tau = np.asarray(tau, dtype=float)
        out = np.column_stack([np.interp(tau, self.torque_t, self.torques[:, j]) for j in range(2)])
        out[tau > self.torque_t[-1]] = 0.0
        return out

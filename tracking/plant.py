"""The simulated robot: corrected eq. (9) with its own parameters, and its torque loop.

The plant integrates ``model.dynamics``'s ``f_motor(s, T, p)`` with the classical fixed-step
Runge-Kutta method (RK4). One CasADi Function advances a whole controller period of n
substeps of length h_p = h / n:

    k1 = f(s_j, T_j),  k2 = f(s_j + h_p/2 k1, T_j+1/2),  k3 = f(s_j + h_p/2 k2, T_j+1/2),
    k4 = f(s_j + h_p k3, T_j+1),   s_j+1 = s_j + h_p (k1 + 2 k2 + 2 k3 + k4) / 6,

where T at the substep nodes and midpoints, shape (2, 2n + 1), is the torque that the torque
loop delivers. RK4's local error is O(h_p^5); at h_p = 1 ms it is far below the tracking
errors of interest (checked against CVODES in the tests).

Torque loops (:class:`TorqueLoop`): :class:`IdealTorqueLoop` delivers the (saturated)
command exactly; :class:`tracking.srm_loop.SrmTorqueLoop` puts the switching-level SRM drives
of :mod:`model.srm` in the loop, advanced period by period with their state carried over
(``docs/tracking.md``).
"""

from __future__ import annotations

from functools import cache
from typing import Protocol

import casadi as ca
import numpy as np

from model.dynamics import NP, NU, NX, FloatArray, functions
from model.params import RobotParams


@cache
def period_integrator(n_sub: int) -> ca.Function:
    """RK4 over one controller period: (s0 (5,), T (2, 2n+1), h_p, p) -> S (5, n).

    S[:, j] is the state at the end of substep j (j = 0..n-1).
    """
    s0 = ca.SX.sym("s0", NX)
    T = ca.SX.sym("T", NU, 2 * n_sub + 1)
    hp = ca.SX.sym("hp")
    p = ca.SX.sym("p", NP)
    f = functions()["f_motor"]
    s = s0
    out = []
    for j in range(n_sub):
        t0, tm, t1 = T[:, 2 * j], T[:, 2 * j + 1], T[:, 2 * j + 2]
        k1 = f(s, t0, p)
        k2 = f(s + hp / 2 * k1, tm, p)
        k3 = f(s + hp / 2 * k2, tm, p)
        k4 = f(s + hp * k3, t1, p)
        s = s + hp / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(s)
    return ca.Function(
        "rk4_period", [s0, T, hp, p], [ca.horzcat(*out)], ["s0", "T", "hp", "p"], ["S"]
    )


class TorqueLoop(Protocol):
    """What the motors deliver for a commanded torque over one controller period."""

    name: str

    def deliver(
        self, t0: float, times: FloatArray, command: FloatArray, state: FloatArray
    ) -> FloatArray:
        """Delivered motor torques (2, M) at ``times`` (M,) [s] for the commanded (2, M)
        [N m] (already saturated), with the plant state (5,) at t0."""
        ...


class IdealTorqueLoop:
    """The paper's assumption: a fast torque (current) loop delivers the command exactly."""

    name = "ideal"

    def deliver(
        self, t0: float, times: FloatArray, command: FloatArray, state: FloatArray
    ) -> FloatArray:
        """Returns ``command`` unchanged."""
        return command


class Plant:
    """The simulated robot with parameters ``params``, integrated with RK4 substeps.

    Args:
        params: the plant's parameters (may differ from the planning model's).
        period: controller period h [s].
        step: requested RK4 step [s]; the step used is h / ceil(h / step).
    """

    def __init__(self, params: RobotParams, period: float, step: float = 1e-3) -> None:
        self.params = params
        self.pvec = params.vector()
        self.n_sub = max(1, int(np.ceil(period / step - 1e-9)))
        self.step = period / self.n_sub
        self.period = period
        self._f = period_integrator(self.n_sub)

    def advance(self, state: FloatArray, torques: FloatArray) -> FloatArray:
        """States (n, 5) at the ends of the n substeps from ``state`` (5,) with delivered
        torques (2, 2n + 1) at the substep nodes and midpoints."""
        S = self._f(state, torques, self.step, self.pvec)
        return np.asarray(S, dtype=float).T

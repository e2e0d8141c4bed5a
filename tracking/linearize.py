"""Linearisation of the corrected eq. (9) along a plan, in the path frame.

The Jacobians come from CasADi's automatic differentiation of ``model.dynamics``'s
``f_motor(s, T, p)``; there is no second copy of the dynamics here.

World-frame error dynamics. With ds = s - s_r, dT = T - T_ff along the reference
(s_r(t), T_ff(t)):

    d(ds)/dt = A_w(t) ds + B_w(t) dT,   A_w = df/ds,  B_w = df/dT   (5x5, 5x2)

Path-frame error. The position error is expressed in the reference's body frame
(t_hat = (cos psi_r, sin psi_r) along the path, n_hat = (-sin psi_r, cos psi_r) to its left):

    e = (e_a, e_c, e_psi, e_V, e_omega) = P(psi_r) ds,   P = blockdiag(R(psi_r)^T, I_3),

with R the rotation by psi_r. Since d/dt R^T = omega_r S R^T with S = [[0, 1], [-1, 0]],

    de/dt = (P A_w P^T + blockdiag(omega_r S, 0_3)) e + P B_w dT.

For eq. (9) the position rows reduce to the familiar unicycle error kinematics
de_a/dt = omega_r e_c + e_V and de_c/dt = -omega_r e_a + V_r e_psi; the speed and yaw rows
are eq. (9)'s own partial derivatives (gyroscopic a-terms and dissipation included).
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from model.dynamics import NP, NU, NX, FloatArray, functions
from model.params import RobotParams

S_ROT = np.array([[0.0, 1.0], [-1.0, 0.0]])


@cache
def _jacobian_function() -> ca.Function:
    """(s, T, p) -> (vec(df/ds) (25,), vec(df/dT) (10,)), column-major vec."""
    s = ca.SX.sym("s", NX)
    T = ca.SX.sym("T", NU)
    p = ca.SX.sym("p", NP)
    f = functions()["f_motor"](s, T, p)
    A = ca.jacobian(f, s)
    B = ca.jacobian(f, T)
    return ca.Function("jac_motor", [s, T, p], [ca.vec(A), ca.vec(B)], ["s", "T", "p"], ["A", "B"])


def world_jacobians(
    params: RobotParams, states: FloatArray, torques: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """A_w = df/ds (N, 5, 5) and B_w = df/dT (N, 5, 2) of eq. (9) at N points.

    states: (N, 5) columns (x, y, psi, V, omega); torques: (N, 2) motor side [N m].
    """
    s = np.atleast_2d(np.asarray(states, dtype=float))
    u = np.atleast_2d(np.asarray(torques, dtype=float))
    a_vec, b_vec = _jacobian_function()(s.T, u.T, params.vector())
    a = np.asarray(a_vec, dtype=float).T.reshape(-1, NX, NX).transpose(0, 2, 1)
    b = np.asarray(b_vec, dtype=float).T.reshape(-1, NU, NX).transpose(0, 2, 1)
    return a, b


def path_frame(psi_r: FloatArray) -> FloatArray:
    """P(psi_r) = blockdiag(R(psi_r)^T, I_3), shape (N, 5, 5): world error -> path error."""
    psi = np.asarray(psi_r, dtype=float).reshape(-1)
    P = np.zeros((psi.size, NX, NX))
    c, s = np.cos(psi), np.sin(psi)
    P[:, 0, 0], P[:, 0, 1] = c, s
    P[:, 1, 0], P[:, 1, 1] = -s, c
    P[:, 2:, 2:] = np.eye(3)
    return P


def path_jacobians(
    params: RobotParams, states: FloatArray, torques: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The path-frame error dynamics (A (N, 5, 5), B (N, 5, 2)) along the reference.

    A = P A_w P^T + blockdiag(omega_r S, 0), B = P B_w (see the module docstring).
    """
    s = np.atleast_2d(np.asarray(states, dtype=float))
    a_w, b_w = world_jacobians(params, s, torques)
    P = path_frame(s[:, 2])
    A = P @ a_w @ P.transpose(0, 2, 1)
    A[:, 0:2, 0:2] += s[:, 4, None, None] * S_ROT
    B = P @ b_w
    return A, B

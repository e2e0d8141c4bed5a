"""The corrected eq. (9): the one definition of the robot's dynamics.

State ``s = (x, y, psi, V, omega)`` [m, m, rad, m/s, rad/s]: position of Q (the midpoint of
the driven axle), heading (counter-clockwise from +x), speed of Q along the heading, yaw rate
(counter-clockwise positive). Inputs are the wheel torques ``M = (M_L, M_R)`` [N m] or the
motor-side torques ``T = (T_L, T_R)`` [N m] with ``M = eta n T``.

    xdot     = V cos psi
    ydot     = V sin psi
    psidot   = omega
    Vdot     = a45 omega^2 + m4 (M_R' + M_L')
    omegadot = a54 V omega + m5 (M_R' - M_L')                                   (9)

with the effective wheel torques after dissipation (zero by default)

    M_i' = M_i - b thetadot_i - (C_rr m_tot g r / 2) tanh(r thetadot_i / v_s),
    thetadot_L = (V - l omega) / r,   thetadot_R = (V + l omega) / r.

:func:`rhs` builds this as a CasADi SX expression from symbols; everything else (the
optimiser's constraints, NumPy evaluation, the integrator of the direct problem and the
inverse dynamics, which solves the affine map M -> (Vdot, omegadot) of this same expression)
is derived from it.
"""

from __future__ import annotations

from functools import cache, lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from model import kinematics
from model.lumped import coefficients
from model.params import GRAVITY, PARAM_ORDER, RobotParams
from model.vectorised import ColumnFunction, bind

NX = 5  #: state size (x, y, psi, V, omega)
NU = 2  #: input size (left, right)
NP = len(PARAM_ORDER)  #: parameter vector size

FloatArray = NDArray[np.float64]


def _named(p: Any) -> dict[str, Any]:
    return {name: p[i] for i, name in enumerate(PARAM_ORDER)}


def wheel_speeds(s: Any, p: Any) -> tuple[Any, Any]:
    """Wheel spin rates (thetadot_L, thetadot_R) = ((V - l omega)/r, (V + l omega)/r) [rad/s]
    of state ``s`` for parameter vector ``p`` (:func:`model.kinematics.wheel_speeds`)."""
    q = _named(p)
    return kinematics.wheel_speeds(s[3], s[4], q["wheel_radius"], q["half_track"])


def rhs(s: ca.SX, M: ca.SX, p: ca.SX) -> ca.SX:
    """Corrected eq. (9) as an SX expression.

    Args:
        s: state, SX of shape (5, 1).
        M: wheel torques (M_L, M_R) [N m], SX of shape (2, 1).
        p: parameter vector in :data:`model.params.PARAM_ORDER`, SX of shape (NP, 1).

    Returns:
        sdot, SX of shape (5, 1).
    """
    q = _named(p)
    c = coefficients(
        q["platform_mass"],
        q["wheel_mass"],
        q["wheel_radius"],
        q["half_track"],
        q["com_offset"],
        q["platform_inertia"],
        q["wheel_inertia_yaw"],
        q["wheel_inertia_spin"],
        q["gear_ratio"],
        q["rotor_inertia"],
    )
    psi, V, omega = s[2], s[3], s[4]
    td_l, td_r = wheel_speeds(s, p)
    r = q["wheel_radius"]
    m_tot = q["platform_mass"] + 2 * q["wheel_mass"]
    rolling = q["rolling_resistance"] * m_tot * GRAVITY * r / 2
    vs = q["rolling_smoothing_speed"]
    b = q["viscous_friction"]
    ml = M[0] - b * td_l - rolling * ca.tanh(r * td_l / vs)
    mr = M[1] - b * td_r - rolling * ca.tanh(r * td_r / vs)
    xdot, ydot = kinematics.planar_velocity(V, psi, ca)
    return ca.vertcat(
        xdot,
        ydot,
        omega,
        c.a45 * omega**2 + c.m4 * (mr + ml),
        c.a54 * V * omega + c.m5 * (mr - ml),
    )


def motor_to_wheel(T: Any, p: Any) -> Any:
    """Wheel torque M = eta n T [N m] from motor-side torque T [N m]."""
    q = _named(p)
    return q["gear_efficiency"] * q["gear_ratio"] * T


@cache
def functions() -> dict[str, ca.Function]:
    """CasADi Functions built once from :func:`rhs`.

    ``f_wheel(s, M, p) -> sdot``; ``f_motor(s, T, p) -> sdot`` (T motor side);
    ``inverse_wheel(s, acc, p) -> M`` with acc = (Vdot, omegadot): solves the affine map
    (Vdot, omegadot) = A(p) M + c(s, p) of the same expression for M.
    """
    s = ca.SX.sym("s", NX)
    M = ca.SX.sym("M", NU)
    T = ca.SX.sym("T", NU)
    p = ca.SX.sym("p", NP)
    acc = ca.SX.sym("acc", 2)
    sdot = rhs(s, M, p)
    A = ca.jacobian(sdot[3:5], M)  # constant in M: the dynamics are affine in the torques
    c0 = ca.substitute(sdot[3:5], M, ca.SX.zeros(NU))
    M_of_acc = ca.solve(A, acc - c0)
    return {
        "f_wheel": ca.Function("f_wheel", [s, M, p], [sdot], ["s", "M", "p"], ["sdot"]),
        "f_motor": ca.Function(
            "f_motor", [s, T, p], [rhs(s, motor_to_wheel(T, p), p)], ["s", "T", "p"], ["sdot"]
        ),
        "inverse_wheel": ca.Function(
            "inverse_wheel", [s, acc, p], [M_of_acc], ["s", "acc", "p"], ["M"]
        ),
    }


def _columns(a: ArrayLike, width: int, name: str) -> FloatArray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name} must have shape (N, {width}), got {np.shape(a)}")
    return arr


@lru_cache(maxsize=64)
def robot_column_function(fname: str, p: tuple[float, ...]) -> ColumnFunction:
    """:func:`functions` ``fname`` for the robot of parameter vector ``p``, its parameters
    folded in (:func:`model.vectorised.bind`), evaluated on many columns at once."""
    return ColumnFunction(bind(functions()[fname], 2, p))


def _map_eval(fname: str, a: FloatArray, b: FloatArray, params: RobotParams) -> FloatArray:
    n = a.shape[0]
    if b.shape[0] != n:
        raise ValueError(f"row counts differ: {n} vs {b.shape[0]}")
    p = tuple(float(v) for v in params.vector())
    (out,) = robot_column_function(fname, p)(a.T, b.T)
    return np.asarray(out.T, dtype=float)


def state_derivative(
    params: RobotParams, states: ArrayLike, torques: ArrayLike, *, motor_side: bool = True
) -> FloatArray:
    """Evaluate eq. (9) with NumPy arrays.

    Args:
        params: robot parameters.
        states: shape (N, 5) or (5,), columns (x, y, psi, V, omega).
        torques: shape (N, 2) or (2,), columns (left, right) [N m]; motor side when
            ``motor_side`` (the default), wheel side otherwise.

    Returns:
        sdot, shape (N, 5).
    """
    s = _columns(states, NX, "states")
    u = _columns(torques, NU, "torques")
    return _map_eval("f_motor" if motor_side else "f_wheel", s, u, params)


def wheel_torques_for(params: RobotParams, states: ArrayLike, accel: ArrayLike) -> FloatArray:
    """Inverse of the last two rows of eq. (9), i.e. eq. (15) with dissipation.

    Args:
        states: shape (N, 5), columns (x, y, psi, V, omega).
        accel: shape (N, 2), columns (Vdot [m/s^2], omegadot [rad/s^2]).

    Returns:
        wheel torques, shape (N, 2), columns (M_L, M_R) [N m].
    """
    s = _columns(states, NX, "states")
    acc = _columns(accel, 2, "accel")
    return _map_eval("inverse_wheel", s, acc, params)


def kinetic_energy(params: RobotParams, V: ArrayLike, omega: ArrayLike) -> FloatArray:
    """E = m V^2 / 2 + J omega^2 / 2 [J]: the invariant of eq. (9) (its a-terms are gyroscopic)."""
    v = np.asarray(V, dtype=float)
    w = np.asarray(omega, dtype=float)
    return np.asarray(0.5 * params.m * v**2 + 0.5 * params.J * w**2, dtype=float)

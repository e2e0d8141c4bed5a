"""An independent derivation of the robot's equations of motion, checked against eq. (9).

Nothing here comes from ``model/``: the kinetic energy is assembled from the bodies
(platform, two wheels, two motor rotors) with rotation matrices, the no-slip constraints come
from "the contact point of each wheel has zero velocity", and Lagrange's equations with
multipliers are solved for the accelerations. The only things taken from the product are the
function under test, :func:`model.dynamics.state_derivative`, and the parameter container.

Generalized coordinates q = (x, y, psi, theta_L, theta_R): Q = (x, y) the midpoint of the
driven axle, psi the heading (counter-clockwise from +x), theta_L, theta_R the wheel angles
relative to the platform (positive = rolling forward). Body axes: e1 forward, e2 to the
robot's left, ez up. The left wheel is at Q + l e2, the right one at Q - l e2, the platform's
centre of mass at Q + a e1.

Bodies:
- platform: mass m1 at Q + a e1, yaw inertia J1 about its own centre of mass (the rotors'
  masses and their inertia about axes other than their spin axis are part of it);
- each wheel: mass m_k at its centre, principal inertia J_ky about its axle (e2) and J_kz about
  any diameter (e1 and ez), orientation Rz(psi) Ry(theta);
- each rotor: spin inertia J_ry about an axis parallel to the axle, turning n times the wheel
  angle relative to the platform (ideal gear), orientation Rz(psi) Ry(n theta).

Generalized forces: the wheel torques M_L, M_R act on theta_L, theta_R (their reactions act on
the platform about e2, which no planar virtual displacement turns, so they do no virtual work).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
import pytest
import sympy as sp

from model.dynamics import state_derivative
from model.params import RobotParams

# ---- symbols --------------------------------------------------------------------------------
x, y, psi, thL, thR = sp.symbols("x y psi theta_L theta_R", real=True)
xd, yd, psid, thLd, thRd = sp.symbols("xd yd psid theta_Ld theta_Rd", real=True)
m1, mk, r, l, J1, Jkz, Jky, n, Jry = sp.symbols("m1 m_k r l J1 J_kz J_ky n J_ry", positive=True)
a = sp.symbols("a", real=True)
ML, MR = sp.symbols("M_L M_R", real=True)
b_visc, F_roll, v_s = sp.symbols("b F_roll v_s", nonnegative=True)  # dissipation, see below

q = sp.Matrix([x, y, psi, thL, thR])
qd = sp.Matrix([xd, yd, psid, thLd, thRd])
PARAM_SYMBOLS = (m1, mk, r, l, a, J1, Jkz, Jky, n, Jry)


def _rot_z(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _rot_y(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _time_derivative(expr: sp.Matrix) -> sp.Matrix:
    """d/dt of an expression in q along the velocities qd (chain rule)."""
    return sp.Matrix(expr.shape[0], expr.shape[1], lambda i, j: (expr[i, j].diff(q.T) * qd)[0])


def _trig(e: sp.Expr) -> sp.Expr:
    """Canonical form of a trigonometric polynomial: expand and use sin^2 = 1 - cos^2.

    After this, each sin(angle) appears at most to the first power, so two expressions are
    equal exactly when their canonical forms are (expand is enough to compare them).
    """

    def reduce_once(expr: sp.Expr) -> sp.Expr:
        for angle in (psi, thL, thR, n * thL, n * thR):
            s, c = sp.sin(angle), sp.cos(angle)
            expr = expr.replace(
                lambda z, s=s: z.is_Pow and z.base == s and z.exp.is_Integer and z.exp >= 2,
                lambda z, s=s, c=c: s ** (z.exp - 2) * (1 - c**2),
            )
        return sp.expand(expr)

    e = sp.expand(e)
    while True:
        reduced = reduce_once(e)
        if reduced == e:
            return e
        e = reduced


def _angular_velocity(R: sp.Matrix) -> sp.Matrix:
    """World-frame angular velocity from Rdot R^T = [omega]_x."""
    W = _time_derivative(R) * R.T
    return sp.Matrix([_trig(W[2, 1]), _trig(W[0, 2]), _trig(W[1, 0])])


def _rigid_body_energy(
    position: sp.Matrix, R: sp.Matrix, mass: sp.Expr, inertia_body: sp.Matrix
) -> sp.Expr:
    """Kinetic energy of a rigid body: translation of its centre of mass plus rotation."""
    v = _time_derivative(position)
    w_body = (R.T * _angular_velocity(R)).applyfunc(_trig)
    return (
        sp.Rational(1, 2) * mass * (v.T * v)[0]
        + sp.Rational(1, 2) * (w_body.T * inertia_body * w_body)[0]
    )


@dataclass(frozen=True)
class Derivation:
    """Everything derived symbolically, plus numeric callables."""

    T: sp.Expr  # kinetic energy
    A: sp.Matrix  # constraint matrix, A(q) qd = 0 (3 x 5)
    S: sp.Matrix  # null space of A: qd = S(q) (V, omega)
    reduced_mass: sp.Matrix  # S^T M S
    Vdot: sp.Expr  # closed form from the null-space reduction
    omegadot: sp.Expr
    numeric: dict[str, Callable[..., Any]]


@cache
def derive() -> Derivation:
    e1 = sp.Matrix([sp.cos(psi), sp.sin(psi), 0])
    e2 = sp.Matrix([-sp.sin(psi), sp.cos(psi), 0])
    ez = sp.Matrix([0, 0, 1])
    Q = sp.Matrix([x, y, 0])
    T = _rigid_body_energy(Q + a * e1, _rot_z(psi), m1, sp.diag(0, 0, J1))
    contact_velocities = []
    for side, theta in ((+1, thL), (-1, thR)):
        centre = Q + side * l * e2 + r * ez
        R_wheel = _rot_z(psi) * _rot_y(theta)
        T += _rigid_body_energy(centre, R_wheel, mk, sp.diag(Jkz, Jky, Jkz))
        R_rotor = _rot_z(psi) * _rot_y(n * theta)
        T += _rigid_body_energy(centre, R_rotor, 0, sp.diag(0, Jry, 0))
        # no slip: the wheel's material point touching the ground has zero velocity
        v_contact = _time_derivative(centre) + _angular_velocity(R_wheel).cross(-r * ez)
        contact_velocities.append(v_contact.applyfunc(_trig))
    T = _trig(T)

    # Pfaffian constraints A(q) qd = 0: forward and lateral contact velocity of each wheel,
    # in body axes. The two lateral rows are identical (no lateral skid of Q), keep one.
    fwd = [_trig(v_c.dot(e1)) for v_c in contact_velocities]
    lat = [_trig(v_c.dot(e2)) for v_c in contact_velocities]
    assert sp.expand(lat[0] - lat[1]) == 0
    rows = [fwd[0], fwd[1], lat[0]]
    A = sp.Matrix([[sp.diff(row, v) for v in qd] for row in rows])

    # Lagrange: M(q) qdd + h(q, qd) = Qgen + A^T lambda; T = qd^T M qd / 2 (scleronomic)
    M = sp.hessian(T, qd).applyfunc(_trig)
    p_mom = M * qd
    h = (p_mom.jacobian(q) * qd - sp.Matrix([sp.diff(T, c) for c in q])).applyfunc(_trig)
    thetadots = (thLd, thRd)
    # wheel torques, a viscous torque -b thetadot and a rolling-resistance torque
    # -F_roll r tanh(r thetadot / v_s) on each wheel (the dissipation laws are inputs here)
    Qgen = sp.Matrix(
        [0, 0, 0]
        + [
            Mi - b_visc * td - F_roll * r * sp.tanh(r * td / v_s)
            for Mi, td in zip((ML, MR), thetadots, strict=True)
        ]
    )
    Adot_qd = ((A * qd).jacobian(q) * qd).applyfunc(_trig)

    # null-space reduction: qd = S (V, omega) with A S = 0
    V_, w_ = sp.symbols("V omega", real=True)
    S = sp.Matrix(
        [
            [sp.cos(psi), 0],
            [sp.sin(psi), 0],
            [0, 1],
            [1 / r, -l / r],
            [1 / r, l / r],
        ]
    )
    assert (A * S).applyfunc(_trig) == sp.zeros(3, 2)
    nu = sp.Matrix([V_, w_])
    sub_vel = dict(zip(qd, S * nu, strict=True))
    Sdot_nu = (S * nu).jacobian(q) * (S * nu)  # d/dt S(q) nu at fixed nu
    reduced_mass = (S.T * M * S).applyfunc(_trig)
    rhs_red = (S.T * (Qgen - h - M * Sdot_nu)).subs(sub_vel).applyfunc(_trig)
    nudot = reduced_mass.LUsolve(rhs_red)
    Vdot = sp.together(_trig(nudot[0]))
    omegadot = sp.together(_trig(nudot[1]))

    params = (*PARAM_SYMBOLS, b_visc, F_roll, v_s)
    numeric = {
        "M": sp.lambdify((q, params), M, "numpy"),
        "h": sp.lambdify((q, qd, params), h, "numpy"),
        "A": sp.lambdify((q, params), A, "numpy"),
        "Adot_qd": sp.lambdify((q, qd, params), Adot_qd, "numpy"),
        "Q": sp.lambdify((q, qd, params, ML, MR), Qgen, "numpy"),
        "reduced": sp.lambdify((psi, V_, w_, params, ML, MR), [Vdot, omegadot], "numpy"),
        "T": sp.lambdify((q, qd, params), T, "numpy"),
    }
    return Derivation(T, A, S, reduced_mass, Vdot, omegadot, numeric)


# ---- numeric evaluation of the derivation -------------------------------------------------
def param_tuple(p: RobotParams) -> tuple[float, ...]:
    """Physical parameters in the order of the derivation, plus (b, F_roll, v_s).

    F_roll is the rolling-resistance force at one wheel: half of C_rr m_total g.
    """
    g = 9.80665
    return (
        p.platform_mass,
        p.wheel_mass,
        p.wheel_radius,
        p.half_track,
        p.com_offset,
        p.platform_inertia,
        p.wheel_inertia_yaw,
        p.wheel_inertia_spin,
        p.gear_ratio,
        p.rotor_inertia,
        p.viscous_friction,
        p.rolling_resistance * (p.platform_mass + 2 * p.wheel_mass) * g / 2,
        p.rolling_smoothing_speed,
    )


def accelerations_by_multipliers(
    p: RobotParams, psi_: float, V: float, omega: float, M_L: float, M_R: float
) -> tuple[float, float]:
    """(Vdot, omegadot) from the full 5-coordinate Lagrange equations with 3 multipliers.

    Solves [[M, -A^T], [A, 0]] (qdd, lambda) = (Q - h, -Adot qd) numerically at one state.
    """
    num = derive().numeric
    pt = param_tuple(p)
    r_, l_ = p.wheel_radius, p.half_track
    qv = np.array([0.3, -1.2, psi_, 0.7, -2.1])  # position and wheel angles do not matter
    qdv = np.array(
        [V * np.cos(psi_), V * np.sin(psi_), omega, (V - l_ * omega) / r_, (V + l_ * omega) / r_]
    )
    A = np.asarray(num["A"](qv, pt), dtype=float)
    assert np.allclose(A @ qdv, 0.0, atol=1e-12), "velocities violate the constraints"
    Mm = np.asarray(num["M"](qv, pt), dtype=float)
    h = np.asarray(num["h"](qv, qdv, pt), dtype=float).reshape(-1)
    Qg = np.asarray(num["Q"](qv, qdv, pt, M_L, M_R), dtype=float).reshape(-1)
    Adq = np.asarray(num["Adot_qd"](qv, qdv, pt), dtype=float).reshape(-1)
    K = np.block([[Mm, -A.T], [A, np.zeros((3, 3))]])
    sol = np.linalg.solve(K, np.concatenate([Qg - h, -Adq]))
    qdd = sol[:5]
    # V = xd cos psi + yd sin psi  =>  Vdot = xdd cos psi + ydd sin psi + omega (yd cos - xd sin)
    Vdot = (
        qdd[0] * np.cos(psi_)
        + qdd[1] * np.sin(psi_)
        + omega * (qdv[1] * np.cos(psi_) - qdv[0] * np.sin(psi_))
    )
    return float(Vdot), float(qdd[2])


def accelerations_by_reduction(
    p: RobotParams, psi_: float, V: float, omega: float, M_L: float, M_R: float
) -> tuple[float, float]:
    """(Vdot, omegadot) from the symbolic null-space reduction."""
    vd, wd = derive().numeric["reduced"](psi_, V, omega, param_tuple(p), M_L, M_R)
    return float(vd), float(wd)


def random_params(rng: np.random.Generator, *, dissipation: bool = False) -> RobotParams:
    """A random, physically plausible robot; a is nonzero and of either sign."""
    a_ = rng.uniform(0.02, 0.3) * rng.choice([-1.0, 1.0])
    return RobotParams(
        platform_mass=rng.uniform(5.0, 200.0),
        wheel_mass=rng.uniform(0.2, 8.0),
        wheel_radius=rng.uniform(0.03, 0.4),
        half_track=rng.uniform(0.1, 0.6),
        com_offset=a_,
        platform_inertia=rng.uniform(0.1, 20.0),
        wheel_inertia_yaw=rng.uniform(1e-4, 0.05),
        wheel_inertia_spin=rng.uniform(1e-4, 0.1),
        gear_ratio=rng.uniform(1.0, 50.0),
        rotor_inertia=rng.uniform(1e-6, 2e-3),
        gear_efficiency=rng.uniform(0.5, 1.0),
        viscous_friction=rng.uniform(0.01, 2.0) if dissipation else 0.0,
        rolling_resistance=rng.uniform(0.005, 0.05) if dissipation else 0.0,
        rolling_smoothing_speed=rng.uniform(0.005, 0.5),
    )


def _rel_err(model: np.ndarray, derived: np.ndarray) -> np.ndarray:
    return np.abs(model - derived) / np.abs(derived)


N_RANDOM = 200


# ---- the symbolic results themselves --------------------------------------------------------
def test_constraints_from_contact_are_the_rolling_and_no_skid_conditions() -> None:
    A = derive().A
    c, s = sp.cos(psi), sp.sin(psi)
    V = xd * c + yd * s
    rolling_L = (A * qd)[0]  # forward slip of the left wheel
    rolling_R = (A * qd)[1]
    lateral = (A * qd)[2]
    assert sp.simplify(rolling_L - (V - l * psid - r * thLd)) == 0
    assert sp.simplify(rolling_R - (V + l * psid - r * thRd)) == 0
    assert sp.simplify(lateral + (xd * s - yd * c)) == 0


def test_kinetic_energy_is_half_of_the_papers_eq5() -> None:
    """The first-principles T equals the paper's (5) divided by two (with J_y of (6))."""
    Jy = Jky + n**2 * Jry
    L5 = (
        (m1 + 2 * mk) * (xd**2 + yd**2)
        + Jy * (thLd**2 + thRd**2)
        - 2 * m1 * a * (xd * sp.sin(psi) - yd * sp.cos(psi)) * psid
        + (m1 * a**2 + J1 + 2 * mk * l**2 + 2 * Jkz) * psid**2
    )
    assert sp.simplify(derive().T - L5 / 2) == 0


def test_reduced_mass_matrix_is_diagonal_with_eq8_entries() -> None:
    """S^T M S = diag(m, J) with m, J as in the paper's (8): V and omega are not coupled."""
    Jy = Jky + n**2 * Jry
    m = m1 + 2 * mk + 2 * Jy / r**2
    J = J1 + 2 * Jkz + (m - m1) * l**2 + m1 * a**2
    assert sp.simplify(derive().reduced_mass - sp.diag(m, J)) == sp.zeros(2, 2)


def test_reduced_equations_have_the_corrected_eq7_form() -> None:
    """m Vdot - m1 a omega^2 = (M_R + M_L)/r and J omegadot + m1 a V omega = l (M_R - M_L)/r."""
    d = derive()
    V_, w_ = sp.symbols("V omega", real=True)
    Jy = Jky + n**2 * Jry
    m = m1 + 2 * mk + 2 * Jy / r**2
    J = J1 + 2 * Jkz + (m - m1) * l**2 + m1 * a**2
    no_loss = {b_visc: 0, F_roll: 0}
    eq_V = m * d.Vdot.subs(no_loss) - m1 * a * w_**2 - (MR + ML) / r
    eq_w = J * d.omegadot.subs(no_loss) + m1 * a * V_ * w_ - l * (MR - ML) / r
    assert sp.simplify(eq_V) == 0
    assert sp.simplify(eq_w) == 0
    # and the printed (7), (M1 - M2)/r with M1 = left, is NOT what the mechanics gives
    eq_w_printed = J * d.omegadot.subs(no_loss) + m1 * a * V_ * w_ - (ML - MR) / r
    assert sp.simplify(eq_w_printed) != 0


# ---- numeric comparison with the product -----------------------------------------------------
def _random_state(rng: np.random.Generator) -> tuple[float, float, float, float, float]:
    x_, y_ = rng.uniform(-50.0, 50.0, size=2)
    psi_ = rng.uniform(-4 * np.pi, 4 * np.pi)
    V = rng.uniform(0.05, 3.0) * rng.choice([-1.0, 1.0])
    omega = rng.uniform(0.05, 4.0) * rng.choice([-1.0, 1.0])
    return float(x_), float(y_), float(psi_), float(V), float(omega)


@pytest.mark.parametrize("dissipation", [False, True], ids=["lossless", "dissipative"])
def test_state_derivative_matches_lagrange_at_random_points(dissipation: bool) -> None:
    rng = np.random.default_rng(20130 + int(dissipation))
    worst_red = 0.0
    worst_mul = 0.0
    for _ in range(N_RANDOM):
        p = random_params(rng, dissipation=dissipation)
        x_, y_, psi_, V, omega = _random_state(rng)
        M_L, M_R = rng.uniform(-30.0, 30.0, size=2)
        sdot = state_derivative(p, [x_, y_, psi_, V, omega], [M_L, M_R], motor_side=False)[0]
        red = np.array(accelerations_by_reduction(p, psi_, V, omega, M_L, M_R))
        mul = np.array(accelerations_by_multipliers(p, psi_, V, omega, M_L, M_R))
        kin = np.array([V * np.cos(psi_), V * np.sin(psi_), omega])
        np.testing.assert_allclose(sdot[:3], kin, rtol=1e-12)
        worst_red = max(worst_red, float(_rel_err(sdot[3:], red).max()))
        worst_mul = max(worst_mul, float(_rel_err(sdot[3:], mul).max()))
    assert worst_red < 1e-9, worst_red
    assert worst_mul < 1e-9, worst_mul


def test_motor_side_torques_go_through_eta_n() -> None:
    """state_derivative's default (motor side) equals the derivation with M = eta n T."""
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(50):
        p = random_params(rng)
        x_, y_, psi_, V, omega = _random_state(rng)
        T_L, T_R = rng.uniform(-3.0, 3.0, size=2)
        k = p.gear_efficiency * p.gear_ratio
        sdot = state_derivative(p, [x_, y_, psi_, V, omega], [T_L, T_R])[0]
        ref = np.array(accelerations_by_reduction(p, psi_, V, omega, k * T_L, k * T_R))
        worst = max(worst, float(_rel_err(sdot[3:], ref).max()))
    assert worst < 1e-9, worst


def test_derivation_is_sensitive_to_the_offset_a() -> None:
    """Guard against a vacuous check: a != 0 changes the accelerations by far more than 1e-9."""
    rng = np.random.default_rng(3)
    p = random_params(rng)
    p0 = p.with_overrides(com_offset=0.0)
    args = (0.4, 1.5, 2.0, 3.0, -1.0)
    with_a = np.array(accelerations_by_reduction(p, *args))
    without_a = np.array(accelerations_by_reduction(p0, *args))
    assert np.all(_rel_err(with_a, without_a) > 1e-3)
    sdot = state_derivative(p, [0, 0, 0.4, 1.5, 2.0], [3.0, -1.0], motor_side=False)[0]
    np.testing.assert_allclose(sdot[3:], with_a, rtol=1e-9)

"""The printed paper form of eq. (7), (9), (10), kept ONLY here, to show how far it is off.

As printed (the product uses the corrected form, which agrees with the Lagrange and
Newton-Euler derivations of Dhaouadi & Hatab 2013 and with test_lagrange_derivation.py; see
the errata table in docs/model.md):

    Vdot     = a45 omega^2 + m4 (M1 + M2)
    omegadot = a54 V omega + m5_paper (M1 - M2),   m5_paper = 1 / (J r),   M1 = left wheel

The product uses omegadot = a54 V omega + (l / (J r)) (M_R - M_L). The torque-driven part of
omegadot therefore differs by the factor (M1 - M2)/(M_R - M_L) * (1/l) = -1/l: wrong sign
(the robot turns the wrong way for omega counter-clockwise) and wrong size (4x too large for
l = 0.25 m; the printed m5 is not even dimensionally a yaw acceleration per torque).
Vdot and the gyroscopic term a54 V omega are the same in both.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from model import RobotParams, default_robot
from model.direct import simulate
from model.dynamics import state_derivative
from tests.model.test_lagrange_derivation import accelerations_by_reduction


def lumped(p: RobotParams) -> tuple[float, float]:
    Jy = p.wheel_inertia_spin + p.gear_ratio**2 * p.rotor_inertia
    m = p.platform_mass + 2 * p.wheel_mass + 2 * Jy / p.wheel_radius**2
    J = (
        p.platform_inertia
        + 2 * p.wheel_inertia_yaw
        + (m - p.platform_mass) * p.half_track**2
        + p.platform_mass * p.com_offset**2
    )
    return m, J


def paper_printed_rhs(p: RobotParams, s: np.ndarray, M1: float, M2: float) -> np.ndarray:
    """Eq. (9) with (10) exactly as printed: M1 left, M2 right wheel torque [N m]."""
    m, J = lumped(p)
    m1, a, r = p.platform_mass, p.com_offset, p.wheel_radius
    a45, m4, a54, m5_paper = m1 * a / m, 1 / (m * r), -m1 * a / J, 1 / (J * r)
    _, _, psi, V, w = s
    return np.array(
        [
            V * np.cos(psi),
            V * np.sin(psi),
            w,
            a45 * w**2 + m4 * (M1 + M2),
            a54 * V * w + m5_paper * (M1 - M2),
        ]
    )


def test_pure_differential_torque_from_rest_numbers() -> None:
    """M_R = +1, M_L = -1 N m at rest on the default robot (J = 3.01425 kg m^2)."""
    p = default_robot()
    corrected = state_derivative(p, [0, 0, 0, 0, 0], [-1.0, 1.0], motor_side=False)[0, 4]
    paper = paper_printed_rhs(p, np.zeros(5), M1=-1.0, M2=1.0)[4]
    assert corrected == pytest.approx(0.25 * 2 / (3.01425 * 0.1))  # +1.658787 rad/s^2, CCW
    assert corrected == pytest.approx(1.658787, rel=1e-6)
    assert paper == pytest.approx(-2 / (3.01425 * 0.1))  # -6.635150 rad/s^2, clockwise
    assert paper == pytest.approx(-6.635150, rel=1e-6)
    assert paper / corrected == pytest.approx(-1 / p.half_track, rel=1e-12)  # -4.0
    assert paper / corrected == pytest.approx(-4.0, rel=1e-12)


def test_difference_at_random_states_is_the_torque_term_times_minus_one_plus_one_over_l() -> None:
    rng = np.random.default_rng(5)
    worst_V = 0.0
    for _ in range(100):
        p = default_robot().with_overrides(
            half_track=rng.uniform(0.1, 0.5), com_offset=rng.uniform(-0.2, 0.2)
        )
        s = np.array([0.0, 0.0, *rng.uniform(-2, 2, 3)])
        M_L, M_R = rng.uniform(-10, 10, 2)
        corr = state_derivative(p, s, [M_L, M_R], motor_side=False)[0]
        paper = paper_printed_rhs(p, s, M1=M_L, M2=M_R)
        _, J = lumped(p)
        l, r = p.half_track, p.wheel_radius
        torque_part = l * (M_R - M_L) / (J * r)  # the corrected torque term of omegadot
        np.testing.assert_allclose(
            paper[4] - corr[4], -(1 + 1 / l) * torque_part, rtol=1e-10, atol=1e-12
        )
        worst_V = max(worst_V, abs(paper[3] - corr[3]) / abs(corr[3]))
    assert worst_V < 1e-12  # Vdot is the same in both


def test_independent_lagrange_derivation_sides_with_the_corrected_form() -> None:
    p = default_robot().with_overrides(com_offset=0.07)
    psi, V, w, M_L, M_R = 0.3, 0.9, -0.6, 2.0, 5.0
    lagrange = accelerations_by_reduction(p, psi, V, w, M_L, M_R)[1]
    corr = state_derivative(p, [0, 0, psi, V, w], [M_L, M_R], motor_side=False)[0, 4]
    paper = paper_printed_rhs(p, np.array([0, 0, psi, V, w]), M1=M_L, M2=M_R)[4]
    assert corr == pytest.approx(lagrange, rel=1e-12)
    # J = 3.11025 kg m^2; a54 V omega = +0.486135, l (M_R - M_L) / (J r) = +2.411382:
    # corrected 2.897516, printed 0.486135 - 3 / (J r) = -9.159393 rad/s^2
    assert lagrange == pytest.approx(2.897516, rel=1e-6)
    assert paper == pytest.approx(-9.159393, rel=1e-6)
    assert abs(paper - lagrange) / abs(lagrange) == pytest.approx(4.161, rel=1e-3)


def test_length_unit_change_leaves_the_corrected_form_invariant_but_not_the_printed_one() -> None:
    """Metres -> centimetres: yaw accelerations [rad/s^2] must not change. The printed m5
    scales them by 1/100 (it has units 1/(kg m^3), the corrected l/(J r) 1/(kg m^2))."""
    p = default_robot()
    k = 100.0  # 1 m = 100 cm
    p_cm = p.with_overrides(
        wheel_radius=p.wheel_radius * k,
        half_track=p.half_track * k,
        com_offset=p.com_offset * k,
        platform_inertia=p.platform_inertia * k**2,
        wheel_inertia_yaw=p.wheel_inertia_yaw * k**2,
        wheel_inertia_spin=p.wheel_inertia_spin * k**2,
        rotor_inertia=p.rotor_inertia * k**2,
    )
    s = np.array([0.0, 0.0, 0.2, 0.8, 0.5])
    s_cm = s * np.array([k, k, 1, k, 1])
    M = np.array([1.0, 3.0])  # N m = kg m^2 / s^2 -> x k^2 in kg cm^2 / s^2
    corr = state_derivative(p, s, M, motor_side=False)[0]
    corr_cm = state_derivative(p_cm, s_cm, M * k**2, motor_side=False)[0]
    np.testing.assert_allclose(corr_cm[4], corr[4], rtol=1e-12)  # rad/s^2 unchanged
    np.testing.assert_allclose(corr_cm[3], corr[3] * k, rtol=1e-12)  # m/s^2 -> cm/s^2
    paper = paper_printed_rhs(p, s, *M)
    paper_cm = paper_printed_rhs(p_cm, s_cm, *(M * k**2))
    gyro = -p.platform_mass * p.com_offset / lumped(p)[1] * s[3] * s[4]  # same in both units
    assert (paper_cm[4] - gyro) / (paper[4] - gyro) == pytest.approx(1 / k, rel=1e-12)


def test_printed_form_turns_the_robot_the_wrong_way() -> None:
    """Right wheel pushing harder must turn left (psi up). 2 s from rest, M_L = 0.5, M_R = 1.5
    N m at the wheels, a = 0 (J = 2.91425 kg m^2): corrected psi(2) = +1.715707 rad (ends up
    left of the start line), printed psi(2) = -6.862828 rad (right of it)."""
    p = default_robot().with_overrides(com_offset=0.0)
    M_L, M_R = 0.5, 1.5
    k = p.gear_efficiency * p.gear_ratio
    t = np.linspace(0.0, 2.0, 21)
    res = simulate(p, np.zeros(5), [0.0, 2.0], [[M_L / k, M_R / k]] * 2, t)
    sol = solve_ivp(
        lambda _t, s: paper_printed_rhs(p, s, M1=M_L, M2=M_R),
        (0.0, 2.0),
        np.zeros(5),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=t,
    )
    psi_corr, psi_paper = res.states[-1, 2], sol.y[2, -1]
    _, J = lumped(p)
    # a = 0: omegadot constant, psi = omegadot t^2 / 2
    assert psi_corr == pytest.approx(0.5 * 0.25 * 1.0 / (J * 0.1) * 4.0, rel=1e-8)
    assert psi_corr == pytest.approx(1.715707, rel=1e-6)
    assert psi_paper == pytest.approx(-6.862828, rel=1e-6)
    assert psi_paper / psi_corr == pytest.approx(-4.0, rel=1e-8)
    assert res.states[-1, 1] > 0.1 > sol.y[1, -1]  # left of the start vs right of it

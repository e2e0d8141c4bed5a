"""Symmetries of eq. (9) through the direct problem (model.direct.simulate).

- equal torques and omega = 0: a straight line along the heading, with the closed-form speed;
- opposite torques with a = 0 and V = 0: rotation in place at the closed-form yaw rate
  (and with a != 0 the same torques do move Q, so the test can tell the two apart);
- mirror about the x axis: swapping left and right torques from the mirrored initial state
  (y, psi, omega -> -y, -psi, -omega) gives the mirrored path.
"""

from __future__ import annotations

import numpy as np
import pytest

from model import RobotParams, default_robot
from model.direct import simulate


def lumped(p: RobotParams) -> tuple[float, float]:
    """m and J of eq. (8) from the raw fields."""
    Jy = p.wheel_inertia_spin + p.gear_ratio**2 * p.rotor_inertia
    m = p.platform_mass + 2 * p.wheel_mass + 2 * Jy / p.wheel_radius**2
    J = (
        p.platform_inertia
        + 2 * p.wheel_inertia_yaw
        + (m - p.platform_mass) * p.half_track**2
        + p.platform_mass * p.com_offset**2
    )
    return m, J


def test_equal_torques_drive_a_straight_line_with_closed_form_speed() -> None:
    p = default_robot()  # a = 0.05 m
    m, _ = lumped(p)
    T = 0.8  # motor side, both wheels [N m]
    t = np.linspace(0.0, 5.0, 101)
    res = simulate(p, [0.0, 0.0, 0.0, 0.2, 0.0], [0.0, 5.0], [[T, T], [T, T]], t)
    x, y, psi, V, w = res.states.T
    assert np.max(np.abs(y)) < 1e-12
    assert np.max(np.abs(psi)) < 1e-12
    assert np.max(np.abs(w)) < 1e-12
    # Vdot = 2 M / (m r) with M = eta n T: V = V0 + Vdot t, x = V0 t + Vdot t^2 / 2
    acc = 2 * p.gear_efficiency * p.gear_ratio * T / (m * p.wheel_radius)
    assert acc == pytest.approx(2 * 8.0 / 5.45)  # 2.93578 m/s^2 for the default robot
    # CVODES at rtol 1e-10 chained over 100 intervals: observed error 3e-9 relative
    np.testing.assert_allclose(V, 0.2 + acc * t, rtol=2e-8)
    np.testing.assert_allclose(x, 0.2 * t + 0.5 * acc * t**2, rtol=2e-8, atol=1e-12)


def test_equal_torques_keep_a_slanted_heading_and_its_line() -> None:
    """Same with psi0 = 2.2 rad and time-varying equal torques: no cross-track motion."""
    p = default_robot().with_overrides(com_offset=-0.12)
    ts = np.linspace(0.0, 4.0, 41)
    Tk = 0.5 * np.sin(1.3 * ts) + 0.2
    res = simulate(p, [1.0, -2.0, 2.2, 0.5, 0.0], ts, np.column_stack([Tk, Tk]))
    x, y, psi = res.states[:, :3].T
    # cross-track distance from the line through (1, -2) along the heading 2.2 rad
    cross = -(x - 1.0) * np.sin(2.2) + (y + 2.0) * np.cos(2.2)
    assert np.max(np.abs(cross)) < 1e-11
    assert np.max(np.abs(psi - 2.2)) < 1e-12
    along = (x - 1.0) * np.cos(2.2) + (y + 2.0) * np.sin(2.2)
    assert along[-1] > 1.0  # it did move


def test_opposite_torques_with_zero_offset_rotate_in_place() -> None:
    p = default_robot().with_overrides(com_offset=0.0)
    _, J = lumped(p)
    T = 0.3  # right wheel forward, left wheel backward (motor side)
    t = np.linspace(0.0, 3.0, 61)
    res = simulate(p, [0.5, 0.7, 0.4, 0.0, 0.0], [0.0, 3.0], [[-T, T], [-T, T]], t)
    x, y, psi, V, w = res.states.T
    assert np.max(np.abs(x - 0.5)) < 1e-12
    assert np.max(np.abs(y - 0.7)) < 1e-12
    assert np.max(np.abs(V)) < 1e-12
    # omegadot = l (M_R - M_L) / (J r), counter-clockwise for M_R > M_L
    alpha = p.half_track * 2 * p.gear_ratio * T / (J * p.wheel_radius)
    assert alpha == pytest.approx(0.25 * 6.0 / (2.91425 * 0.1))  # 5.1471 rad/s^2
    np.testing.assert_allclose(w, alpha * t, rtol=2e-8)
    np.testing.assert_allclose(psi, 0.4 + 0.5 * alpha * t**2, rtol=2e-8)


def test_opposite_torques_with_offset_do_not_rotate_in_place() -> None:
    """With a != 0 the centripetal term m1 a omega^2 pushes Q forward: not a pure rotation."""
    p = default_robot()  # a = 0.05 m
    T = 0.3
    t = np.linspace(0.0, 3.0, 61)
    res = simulate(p, [0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 3.0], [[-T, T], [-T, T]], t)
    V = res.states[:, 3]
    # early on Vdot = (m1 a / m) omega^2 > 0, so V grows like t^3
    assert V[-1] > 0.5
    assert np.max(np.hypot(res.states[:, 0], res.states[:, 1])) > 0.3


@pytest.mark.parametrize("a", [0.0, 0.07, -0.2])
def test_swapping_left_and_right_torques_mirrors_the_path(a: float) -> None:
    p = default_robot().with_overrides(com_offset=a)
    ts = np.linspace(0.0, 5.0, 51)
    T_L = 0.4 + 0.3 * np.sin(1.1 * ts)
    T_R = 0.2 + 0.5 * np.cos(0.7 * ts + 0.3)
    s0 = np.array([0.3, 0.8, 0.5, 0.6, -0.4])
    mirror = np.array([1.0, -1.0, -1.0, 1.0, -1.0])  # (x, y, psi, V, omega) -> mirrored
    tol = {"rtol": 1e-12, "atol": 1e-14}  # a < 0 is unstable forward: keep rounding small
    res = simulate(p, s0, ts, np.column_stack([T_L, T_R]), **tol)
    res_m = simulate(p, mirror * s0, ts, np.column_stack([T_R, T_L]), **tol)
    np.testing.assert_allclose(res_m.states, res.states * mirror, rtol=1e-9, atol=1e-10)
    # the path really turns, so mirroring is not trivially satisfied
    assert np.ptp(res.states[:, 2]) > 0.5
    assert np.max(np.abs(res.states[:, 1] - res_m.states[:, 1])) > 0.5

"""Direct and inverse problems undo each other, and the inverse problem meets closed forms.

- random smooth torque profiles -> model.direct.simulate -> x(t), y(t) on a 0.005 s grid ->
  model.inverse.torques_from_path recovers the torques (relative error < 1e-4);
- a circle at constant speed (Vdot = omegadot = 0): eq. (15) reduces to
      M_R + M_L = -a45 omega^2 / m4 = -m1 a r omega^2,
      M_R - M_L = -a54 V omega / m5 = m1 a r V omega / l,
  computed here by hand (plus b thetadot and rolling resistance when those are on);
- a turn in place through torques_from_motion (form (a)), and back through the direct problem;
- reverse motion (V < 0) with initial_heading, and a straight forward-stop-reverse cusp.

Tolerances: the inverse problem needs third derivatives of x, y, which a quintic spline on a
0.005 s grid gets to O(h^3) but which also amplify any noise in x, y by about 1/h^3 ~ 1e7.
So the direct problem is run at rtol 1e-13 here; at the default rtol 1e-10 its ~1e-9 m
position noise alone costs ~2.6e-4 relative torque error.
"""

from __future__ import annotations

import numpy as np
import pytest

from model import RobotParams, default_robot
from model.direct import simulate
from model.inverse import torques_from_motion, torques_from_path

TIGHT = {"rtol": 1e-13, "atol": 1e-14}
G = 9.80665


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


def smooth_torques(t: np.ndarray, rng: np.random.Generator, scale: float) -> np.ndarray:
    """Three random sinusoids per wheel, periods 1.25 s .. 10 s (motor side) [N m]."""
    out = np.zeros((t.size, 2))
    for j in range(2):
        for _ in range(3):
            amp, freq, phase = rng.uniform(0.3, 1.0), rng.uniform(0.1, 0.8), rng.uniform(0, 6.3)
            out[:, j] += scale * amp * np.sin(2 * np.pi * freq * t + phase)
    return out


def random_robot(rng: np.random.Generator) -> RobotParams:
    return default_robot().with_overrides(
        platform_mass=rng.uniform(20.0, 80.0),
        half_track=rng.uniform(0.15, 0.35),
        com_offset=rng.uniform(0.03, 0.15) * rng.choice([-1.0, 1.0]),
        platform_inertia=rng.uniform(1.0, 4.0),
        gear_efficiency=rng.uniform(0.8, 1.0),
        viscous_friction=rng.uniform(0.0, 0.1),
    )


def rel_err(recovered: np.ndarray, true: np.ndarray) -> float:
    """Largest error of either wheel relative to that wheel's largest torque."""
    return float(np.max(np.abs(recovered - true).max(axis=0) / np.abs(true).max(axis=0)))


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_random_torques_survive_direct_then_inverse(seed: int) -> None:
    """Random robot and torques; drives towards its centre of mass (forward for a > 0,
    backward for a < 0), the direction in which the yaw motion is stable."""
    rng = np.random.default_rng(seed)
    p = random_robot(rng)
    direction = float(np.sign(p.com_offset))
    t_samples = np.arange(0.0, 6.0 + 1e-9, 0.001)
    # a common bias in the direction of travel keeps |V| away from zero
    T = direction * 0.4 + smooth_torques(t_samples, rng, scale=0.3)
    t = np.arange(0.0, 6.0 + 1e-9, 0.005)
    res = simulate(p, [0.2, -0.1, 0.3, direction * 0.8, 0.2], t_samples, T, t, **TIGHT)
    assert (direction * res.states[:, 3]).min() > 0.3
    inv = torques_from_path(p, t, res.states[:, 0], res.states[:, 1], initial_heading=0.3)
    err = rel_err(inv.motor_torques, res.torques)
    assert err < 1e-4, err  # observed 3e-6 .. 1.4e-5
    np.testing.assert_allclose(inv.V, res.states[:, 3], rtol=0, atol=1e-8)
    np.testing.assert_allclose(inv.psi, res.states[:, 2], rtol=0, atol=1e-8)
    np.testing.assert_allclose(inv.omega, res.states[:, 4], rtol=0, atol=1e-6)
    # wheel and motor sides differ by eta n
    k = p.gear_efficiency * p.gear_ratio
    np.testing.assert_allclose(inv.wheel_torques, k * inv.motor_torques, rtol=1e-14)
    assert not inv.low_speed.any()


def circle(t: np.ndarray, V: float, R: float, ccw: bool = True) -> tuple[np.ndarray, ...]:
    """Q on a circle of radius R at speed V (V < 0: backing round it), starting at the origin
    with heading 0. Returns x, y, omega (signed yaw rate)."""
    w = (V / R) * (1.0 if ccw else -1.0)
    phase = w * t
    x = (V / w) * np.sin(phase)
    y = (V / w) * (1.0 - np.cos(phase))
    return x, y, np.full_like(t, w)


@pytest.mark.parametrize(
    ("V", "R", "ccw"),
    [(1.2, 2.5, True), (0.7, 1.0, False), (1.5, 4.0, True)],
)
def test_circle_at_constant_speed_gives_closed_form_torques(V: float, R: float, ccw: bool) -> None:
    p = default_robot()  # m1 = 40 kg, a = 0.05 m, r = 0.1 m, l = 0.25 m
    t = np.arange(0.0, 5.0 + 1e-9, 0.005)
    x, y, w = circle(t, V, R, ccw)
    inv = torques_from_path(p, t, x, y)
    omega = w[0]
    m1, a, r, l = p.platform_mass, p.com_offset, p.wheel_radius, p.half_track
    total = -m1 * a * r * omega**2  # M_R + M_L
    diff = m1 * a * r * V * omega / l  # M_R - M_L
    if (V, R, ccw) == (1.2, 2.5, True):  # omega = 0.48 rad/s, by hand
        assert total == pytest.approx(-0.04608)
        assert diff == pytest.approx(0.4608)
    expected = np.array([(total - diff) / 2, (total + diff) / 2])
    np.testing.assert_allclose(inv.omega, omega, rtol=1e-8)
    np.testing.assert_allclose(inv.V, V, rtol=1e-8)
    np.testing.assert_allclose(inv.Vdot, 0.0, atol=1e-8)
    np.testing.assert_allclose(inv.omegadot, 0.0, atol=1e-6)  # 5e-7 at the ends
    err = np.abs(inv.wheel_torques - expected).max() / np.abs(expected).max()
    assert err < 1e-5, err  # observed up to 1.2e-6, at the ends of the spline
    motor = np.broadcast_to(expected / (p.gear_efficiency * p.gear_ratio), inv.motor_torques.shape)
    np.testing.assert_allclose(inv.motor_torques, motor, rtol=1e-5)


def test_circle_with_dissipation_adds_the_friction_torques() -> None:
    """With b and C_rr the wheels must also supply b thetadot + F_roll r each."""
    p = default_robot().with_overrides(
        viscous_friction=0.05, rolling_resistance=0.012, gear_efficiency=0.9
    )
    V, R = 1.0, 2.0
    t = np.arange(0.0, 4.0 + 1e-9, 0.005)
    x, y, w = circle(t, V, R)
    omega = w[0]
    inv = torques_from_path(p, t, x, y)
    m1, a, r, l, b = p.platform_mass, p.com_offset, p.wheel_radius, p.half_track, p.viscous_friction
    F_roll = p.rolling_resistance * (m1 + 2 * p.wheel_mass) * G / 2  # per wheel [N]
    # both wheels roll forward fast (0.375 and 0.625 m/s >> v_s = 0.01): tanh = 1 to 1e-30
    total = -m1 * a * r * omega**2 + 2 * b * V / r + 2 * F_roll * r
    diff = m1 * a * r * V * omega / l + 2 * b * l * omega / r
    expected = np.array([(total - diff) / 2, (total + diff) / 2])
    # by hand: omega = 0.5, total = -0.05 + 1.0 + 0.101212 = 1.051212, diff = 0.4 + 0.125
    assert total == pytest.approx(-0.05 + 1.0 + 0.012 * 43 * G * 0.1)
    assert diff == pytest.approx(0.525)
    err = np.abs(inv.wheel_torques - expected).max() / np.abs(expected).max()
    assert err < 1e-6, err
    motor = np.broadcast_to(expected / 9.0, inv.motor_torques.shape)
    np.testing.assert_allclose(inv.motor_torques, motor, rtol=1e-5)


def test_turn_in_place_from_motion_and_back_through_the_direct_problem() -> None:
    p = default_robot()
    _, J = lumped(p)
    assert pytest.approx(3.01425) == J
    t = np.arange(0.0, 3.0 + 1e-9, 0.001)
    A = 2.0
    omega = A * np.sin(t)
    omegadot = A * np.cos(t)
    psi = 0.4 + A * (1 - np.cos(t))
    zeros = np.zeros_like(t)
    inv = torques_from_motion(p, psi, zeros, omega, zeros, omegadot, t=t)
    m1, a, r, l = p.platform_mass, p.com_offset, p.wheel_radius, p.half_track
    total = -m1 * a * r * omega**2  # holds Q still against the centripetal pull of the CoM
    diff = J * r * omegadot / l
    np.testing.assert_allclose(inv.wheel_torques[:, 0], (total - diff) / 2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(inv.wheel_torques[:, 1], (total + diff) / 2, rtol=1e-12, atol=1e-12)
    # at t = 0: M_R - M_L = 3.01425 * 0.1 * 2 / 0.25 = 2.4114 N m, M_R + M_L = 0
    assert inv.wheel_torques[0, 1] - inv.wheel_torques[0, 0] == pytest.approx(2.4114)
    np.testing.assert_allclose(inv.motor_torques, inv.wheel_torques / 10.0, rtol=1e-14)
    # direct problem with these motor torques (linearly interpolated at 1 ms): Q stays put,
    # up to the interpolation error of the convex m1 a r omega^2 (observed 2e-8 m over 3 s)
    res = simulate(p, [1.0, -1.0, 0.4, 0.0, 0.0], t, inv.motor_torques, **TIGHT)
    assert np.max(np.hypot(res.states[:, 0] - 1.0, res.states[:, 1] + 1.0)) < 1e-7
    np.testing.assert_allclose(res.states[:, 2], psi, rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.states[:, 4], omega, rtol=0, atol=1e-6)
    # without the -m1 a r omega^2 term the robot would drift off by centimetres
    drift = simulate(p, [1.0, -1.0, 0.4, 0.0, 0.0], t, inv.motor_torques - total[:, None] / 20)
    assert np.max(np.hypot(drift.states[:, 0] - 1.0, drift.states[:, 1] + 1.0)) > 0.01


def test_reverse_motion_with_initial_heading() -> None:
    rng = np.random.default_rng(42)
    # centre of mass behind the axle (a < 0): backing up is then the stable direction
    p = default_robot().with_overrides(com_offset=-0.08, gear_efficiency=0.92)
    t_samples = np.arange(0.0, 5.0 + 1e-9, 0.001)
    T = -0.35 + smooth_torques(t_samples, rng, scale=0.25)  # backward bias
    t = np.arange(0.0, 5.0 + 1e-9, 0.005)
    psi0 = 0.7
    res = simulate(p, [0.0, 0.0, psi0, -0.8, 0.3], t_samples, T, t, **TIGHT)
    assert res.states[:, 3].max() < -0.3  # |V| well above zero, backwards all the way
    inv = torques_from_path(p, t, res.states[:, 0], res.states[:, 1], initial_heading=psi0)
    assert np.all(inv.V < 0)
    np.testing.assert_allclose(inv.V, res.states[:, 3], rtol=0, atol=1e-8)
    np.testing.assert_allclose(inv.psi, res.states[:, 2], rtol=0, atol=1e-8)
    err = rel_err(inv.motor_torques, res.torques)
    assert err < 1e-4, err
    # without the heading the same x, y read as forward travel facing the other way:
    # V > 0, psi off by pi, and the a-terms make the torques wrong
    fwd = torques_from_path(p, t, res.states[:, 0], res.states[:, 1])
    assert np.all(fwd.V > 0)
    np.testing.assert_allclose(np.cos(fwd.psi - res.states[:, 2]), -1.0, atol=1e-9)
    assert rel_err(fwd.motor_torques, res.torques) > 0.1


def test_forward_stop_reverse_cusp_on_a_line() -> None:
    """x = sin t on a line at 2 rad: forward, stop at t = pi/2, back. Heading stays 2 rad,
    V = cos t changes sign, and M_R + M_L = m r Vdot = -m r sin t, M_R = M_L."""
    p = default_robot()
    m, _ = lumped(p)
    t = np.arange(0.0, np.pi + 1e-9, 0.005)
    s = np.sin(t)
    inv = torques_from_path(p, t, 1.0 + np.cos(2.0) * s, 2.0 + np.sin(2.0) * s)
    np.testing.assert_allclose(inv.psi, 2.0, atol=1e-9)
    np.testing.assert_allclose(inv.V, np.cos(t), atol=1e-9)
    assert inv.low_speed.sum() == 1  # the sample at t = pi/2 (|V| < 1e-3 m/s)
    assert abs(t[inv.low_speed][0] - np.pi / 2) < 0.005
    total = inv.wheel_torques.sum(axis=1)
    np.testing.assert_allclose(total, -m * p.wheel_radius * np.sin(t), atol=1e-7)
    np.testing.assert_allclose(inv.wheel_torques[:, 1], inv.wheel_torques[:, 0], atol=1e-5)


def test_stop_while_heading_crosses_pi_keeps_psi_continuous() -> None:
    """Regression: the robot stops (V = 0 at t = 1, no reversal) while its heading passes
    through pi. x = -s, y = s^2 / 2 with s = (t - 1)^3, heading atan2(s, -1) -> pi.

    Before the fix, the unwrap ran over placeholder zeros in the low-speed gap, so psi spun
    through 2 pi across the stop and Vdot there came out with the wrong sign (error 0.06 m/s^2).
    """
    p = default_robot()
    t = np.arange(0.0, 2.0 + 1e-9, 0.005)
    s = (t - 1.0) ** 3
    inv = torques_from_path(p, t, -s, 0.5 * s**2)
    assert inv.low_speed.sum() == 7  # |V| < 1e-3 m/s for |t - 1| <= 0.015 s
    assert np.max(np.abs(np.diff(inv.psi))) < 0.01
    true_psi = np.unwrap(np.arctan2(s, -1.0))
    np.testing.assert_allclose(inv.psi - true_psi, inv.psi[0] - true_psi[0], atol=1e-5)
    sd, sdd = 3 * (t - 1.0) ** 2, 6 * (t - 1.0)
    root = np.sqrt(1 + s**2)
    Vdot = sdd * root + sd**2 * s / root
    np.testing.assert_allclose(inv.Vdot, Vdot, rtol=1e-8, atol=1e-9)

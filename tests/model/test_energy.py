"""Energy balance of eq. (9): E = m V^2/2 + J omega^2/2 changes only by the work of the torques.

The terms in a (m1 a omega^2 and m1 a V omega) are gyroscopic: they move energy between
translation and rotation but add none. With dissipation, E falls by exactly the power the
model's friction laws take out (see the module docstring of model.params):

    P_diss = sum_i [ b thetadot_i^2 + F_roll r thetadot_i tanh(r thetadot_i / v_s) ],
    F_roll = C_rr (m1 + 2 m_k) g / 2,  thetadot_{L,R} = (V -+ l omega) / r.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

from model import RobotParams, default_robot
from model.direct import simulate
from model.dynamics import kinetic_energy, state_derivative

G = 9.80665


def lumped(p: RobotParams) -> tuple[float, float]:
    """m and J of eq. (8), written out here from the raw fields."""
    Jy = p.wheel_inertia_spin + p.gear_ratio**2 * p.rotor_inertia
    m = p.platform_mass + 2 * p.wheel_mass + 2 * Jy / p.wheel_radius**2
    J = (
        p.platform_inertia
        + 2 * p.wheel_inertia_yaw
        + (m - p.platform_mass) * p.half_track**2
        + p.platform_mass * p.com_offset**2
    )
    return m, J


def energy(p: RobotParams, V: np.ndarray, omega: np.ndarray) -> np.ndarray:
    m, J = lumped(p)
    return 0.5 * m * V**2 + 0.5 * J * omega**2


def torque_power(p: RobotParams, V: np.ndarray, omega: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Power of the wheel torques M = (M_L, M_R): V (M_R + M_L)/r + omega l (M_R - M_L)/r."""
    r, l = p.wheel_radius, p.half_track
    return V * (M[:, 1] + M[:, 0]) / r + omega * l * (M[:, 1] - M[:, 0]) / r


def dissipated_power(p: RobotParams, V: np.ndarray, omega: np.ndarray) -> np.ndarray:
    r, l = p.wheel_radius, p.half_track
    F_roll = p.rolling_resistance * (p.platform_mass + 2 * p.wheel_mass) * G / 2
    total = np.zeros_like(V)
    for td in ((V - l * omega) / r, (V + l * omega) / r):
        total += p.viscous_friction * td**2
        total += F_roll * r * td * np.tanh(r * td / p.rolling_smoothing_speed)
    return total


def smooth_torques(t: np.ndarray, seed: int, scale: float) -> np.ndarray:
    """A few random sinusoids per wheel (motor side) [N m]."""
    rng = np.random.default_rng(seed)
    out = np.zeros((t.size, 2))
    for j in range(2):
        for _ in range(3):
            amp, freq, phase = rng.uniform(0.2, 1.0), rng.uniform(0.1, 0.8), rng.uniform(0, 6.3)
            out[:, j] += scale * amp * np.sin(2 * np.pi * freq * t + phase)
    return out


def test_kinetic_energy_helper_matches_hand_formula() -> None:
    p = default_robot()
    V = np.array([0.0, 1.3, -0.7])
    w = np.array([2.0, -0.4, 0.9])
    np.testing.assert_allclose(kinetic_energy(p, V, w), energy(p, V, w), rtol=1e-14)
    # default robot: m = 54.5 kg, J = 3.01425 kg m^2 -> E(V=1.3, omega=-0.4) = 46.29284 J
    assert energy(p, V, w)[1] == pytest.approx(0.5 * 54.5 * 1.69 + 0.5 * 3.01425 * 0.16)


@pytest.mark.parametrize("a", [0.05, 0.15, -0.1])
def test_zero_torque_conserves_energy_for_nonzero_offset(a: float) -> None:
    p = default_robot().with_overrides(com_offset=a)
    t = np.linspace(0.0, 10.0, 101)
    res = simulate(p, [0.0, 0.0, 0.0, 0.5, 2.0], [0.0, 10.0], np.zeros((2, 2)), t)
    V, w = res.states[:, 3], res.states[:, 4]
    E = energy(p, V, w)
    drift = float(np.max(np.abs(E - E[0])) / E[0])
    # CVODES at rtol 1e-10, atol 1e-12: observed drift 3e-10 .. 1.5e-9 over 10 s
    assert drift < 1e-8, drift
    # the check is not vacuous: the a-terms move a large share of E between V and omega
    m, _ = lumped(p)
    exchanged = float(np.max(np.abs(0.5 * m * V**2 - 0.5 * m * V[0] ** 2)) / E[0])
    assert exchanged > 0.2, exchanged


def test_energy_drift_shrinks_with_integrator_tolerance() -> None:
    """The residual drift is integration error: it falls with the tolerance."""
    p = default_robot().with_overrides(com_offset=0.15)
    t = np.linspace(0.0, 10.0, 101)
    drifts = []
    for rtol in (1e-6, 1e-8, 1e-10, 1e-12):
        res = simulate(
            p,
            [0.0, 0.0, 0.0, 0.5, 2.0],
            [0.0, 10.0],
            np.zeros((2, 2)),
            t,
            rtol=rtol,
            atol=rtol / 100,
        )
        E = energy(p, res.states[:, 3], res.states[:, 4])
        drifts.append(float(np.max(np.abs(E - E[0])) / E[0]))
    assert drifts[0] > 1e-7  # loose tolerance shows a visible drift
    assert drifts[-1] < 1e-9
    assert drifts[-1] < drifts[0] * 1e-3, drifts


def test_power_balance_pointwise_at_random_states() -> None:
    """m V Vdot + J omega omegadot = torque power, from state_derivative at random points."""
    rng = np.random.default_rng(11)
    p = default_robot().with_overrides(com_offset=0.12)
    m, J = lumped(p)
    n_pts = 500
    states = np.column_stack(
        [
            rng.uniform(-5, 5, n_pts),
            rng.uniform(-5, 5, n_pts),
            rng.uniform(-np.pi, np.pi, n_pts),
            rng.uniform(-2, 2, n_pts),
            rng.uniform(-3, 3, n_pts),
        ]
    )
    M = rng.uniform(-20, 20, (n_pts, 2))
    sdot = state_derivative(p, states, M, motor_side=False)
    V, w = states[:, 3], states[:, 4]
    dEdt = m * V * sdot[:, 3] + J * w * sdot[:, 4]
    P = torque_power(p, V, w, M)
    scale = np.abs(V * (M[:, 0] + M[:, 1])).max()
    np.testing.assert_allclose(dEdt, P, rtol=0, atol=1e-12 * scale)
    # the a-terms alone would change E by m V a45 omega^2 + J omega a54 V omega = 0, but each
    # is far from zero on its own
    gyro = m * V * (p.platform_mass * p.com_offset / m) * w**2
    assert np.abs(gyro).max() > 10.0


def test_energy_change_equals_work_of_torques_along_a_simulation() -> None:
    """E(t) - E(0) = integral of the torque power, with motor-side torques and eta < 1."""
    p = default_robot().with_overrides(com_offset=0.08, gear_efficiency=0.85)
    t_samples = np.linspace(0.0, 6.0, 61)  # torque samples every 0.1 s, linear in between
    T = smooth_torques(t_samples, seed=5, scale=1.5)
    t = np.linspace(0.0, 6.0, 1201)  # 20 sub-steps per sample interval: Simpson never straddles
    res = simulate(p, [0.0, 0.0, 0.3, 0.8, -0.5], t_samples, T, t)
    V, w = res.states[:, 3], res.states[:, 4]
    M = p.gear_efficiency * p.gear_ratio * res.torques  # wheel side
    P = torque_power(p, V, w, M)
    work = cumulative_simpson(P, x=t, initial=0.0)
    dE = energy(p, V, w) - energy(p, V[:1], w[:1])
    scale = float(np.abs(dE).max())
    assert scale > 5.0  # several joules of work done
    err = float(np.max(np.abs(dE - work)[::20]))  # at the sample times (Simpson pairs closed)
    assert err < 1e-7 * scale, (err, scale)


def test_dissipation_removes_exactly_the_dissipated_power() -> None:
    """E(t) - E(0) = integral of (torque power - dissipated power) with b > 0 and C_rr > 0.

    A forward torque bias keeps both wheels turning forward (> 3 rad/s), so the smooth sign
    tanh(r thetadot / v_s) of rolling resistance stays flat and Simpson's rule stays accurate.
    """
    p = default_robot().with_overrides(
        com_offset=0.05, viscous_friction=0.4, rolling_resistance=0.015
    )
    t_samples = np.linspace(0.0, 4.0, 41)
    T = 0.5 + smooth_torques(t_samples, seed=9, scale=0.3)
    t = np.linspace(0.0, 4.0, 801)
    res = simulate(p, [0.0, 0.0, 0.0, 1.0, 0.3], t_samples, T, t)
    V, w = res.states[:, 3], res.states[:, 4]
    r, l = p.wheel_radius, p.half_track
    assert min(((V - l * w) / r).min(), ((V + l * w) / r).min()) > 3.0
    M = p.gear_efficiency * p.gear_ratio * res.torques
    P_net = torque_power(p, V, w, M) - dissipated_power(p, V, w)
    work = cumulative_simpson(P_net, x=t, initial=0.0)
    dE = energy(p, V, w) - energy(p, V[:1], w[:1])
    lost = float(cumulative_simpson(dissipated_power(p, V, w), x=t, initial=0.0)[-1])
    assert lost > 100.0  # observed 480 J: the friction terms dominate the balance
    err = float(np.max(np.abs(dE - work)[::20]))  # observed 2.3e-6 J
    assert err < 1e-7 * lost, err
    # ignoring the dissipation would miss the balance by about the whole dissipated energy
    work_no_loss = cumulative_simpson(torque_power(p, V, w, M), x=t, initial=0.0)
    assert abs((dE - work_no_loss)[-1] + lost) < 1e-7 * lost


def test_coasting_with_friction_loses_energy_monotonically() -> None:
    p = default_robot().with_overrides(
        com_offset=0.1, viscous_friction=0.2, rolling_resistance=0.01
    )
    t = np.linspace(0.0, 5.0, 501)
    res = simulate(p, [0.0, 0.0, 0.0, 1.2, 1.0], [0.0, 5.0], np.zeros((2, 2)), t)
    V, w = res.states[:, 3], res.states[:, 4]
    E = energy(p, V, w)
    assert np.all(np.diff(E) < 0)
    # pointwise: dE/dt from eq. (9) equals -P_diss
    m, J = lumped(p)
    sdot = state_derivative(p, res.states, np.zeros((t.size, 2)))
    dEdt = m * V * sdot[:, 3] + J * w * sdot[:, 4]
    np.testing.assert_allclose(dEdt, -dissipated_power(p, V, w), rtol=1e-10)
    # and integrated
    lost = cumulative_simpson(dissipated_power(p, V, w), x=t, initial=0.0)
    np.testing.assert_allclose(E[0] - E, lost, rtol=0, atol=1e-7 * E[0])
    assert E[-1] < 0.7 * E[0]

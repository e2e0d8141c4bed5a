"""The parts of the tracking package, each checked on its own with numbers.

Fast tests on a synthetic reference (a constant-speed circle whose torques come from the
model's own inverse dynamics) and on the session's plans where a plan is needed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from model.direct import simulate
from model.dynamics import state_derivative, wheel_torques_for
from model.params import RobotParams, default_robot
from tests.tracking.conftest import PERTURBED, Planned
from tracking import (
    STATE_NAMES,
    Comparison,
    ControllerOptions,
    Plant,
    PlantPerturbation,
    Reference,
    RunResult,
    SimulationOptions,
    SrmTorqueLoop,
    TrackingController,
    closed_loop,
    compute_gains,
    gains,
    path_errors,
    saturate,
    track,
)
from tracking.estimator import GainEstimator
from tracking.linearize import path_jacobians, world_jacobians
from tracking.lqr import HOLD_STATES, batch_expm, discretise

ROBOT = default_robot()


def circle_reference(
    robot: RobotParams, speed: float = 1.0, rate: float = 0.5, duration: float = 4.0
) -> Reference:
    """Constant V, omega from rest-free start: x = R sin(w t), y = R (1 - cos(w t))."""
    t = np.linspace(0.0, duration, round(duration / 0.01) + 1)
    psi = rate * t
    R = speed / rate
    states = np.column_stack(
        [R * np.sin(psi), R * (1 - np.cos(psi)), psi, np.full_like(t, speed), np.full_like(t, rate)]
    )
    M = wheel_torques_for(robot, states, np.zeros((t.size, 2)))
    T = M / (robot.gear_efficiency * robot.gear_ratio)
    return Reference(t=t, states=states, accelerations=np.zeros((t.size, 2)), torque_t=t, torques=T)


# ---- linearisation ---------------------------------------------------------------------------
def test_jacobians_match_finite_differences() -> None:
    rng = np.random.default_rng(3)
    robot = ROBOT.with_overrides(viscous_friction=0.02, rolling_resistance=0.01)
    s = rng.normal(size=(6, 5)) * np.array([3, 3, 2, 1, 1])
    T = rng.normal(size=(6, 2)) * 0.4
    A, B = world_jacobians(robot, s, T)
    eps = 1e-6
    worst = 0.0
    for k in range(s.shape[0]):
        for j in range(5):
            d = np.zeros(5)
            d[j] = eps
            fd = state_derivative(robot, s[k] + d, T[k]) - state_derivative(robot, s[k] - d, T[k])
            worst = max(worst, float(np.max(np.abs(fd[0] / (2 * eps) - A[k][:, j]))))
        for j in range(2):
            d2 = np.zeros(2)
            d2[j] = eps
            fd = state_derivative(robot, s[k], T[k] + d2) - state_derivative(robot, s[k], T[k] - d2)
            worst = max(worst, float(np.max(np.abs(fd[0] / (2 * eps) - B[k][:, j]))))
    assert worst < 1e-6


def test_path_frame_rows_are_the_unicycle_error_kinematics() -> None:
    s = np.array([[1.0, 2.0, 0.7, 1.2, 0.5]])
    A, B = path_jacobians(ROBOT, s, np.array([[0.3, 0.5]]))
    # de_a/dt = omega_r e_c + e_V,  de_c/dt = -omega_r e_a + V_r e_psi
    np.testing.assert_allclose(A[0, 0], [0.0, 0.5, 0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(A[0, 1], [-0.5, 0.0, 1.2, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(A[0, 2], [0.0, 0.0, 0.0, 0.0, 1.0], atol=1e-12)
    # torques act on V (common) and omega (differential) only: m4 eta n, m5 eta n
    n = ROBOT.gear_ratio * ROBOT.gear_efficiency
    np.testing.assert_allclose(B[0, 3], [ROBOT.m4 * n, ROBOT.m4 * n], rtol=1e-12)
    np.testing.assert_allclose(B[0, 4], [-ROBOT.m5 * n, ROBOT.m5 * n], rtol=1e-12)
    assert np.all(B[0, :3] == 0.0)


def test_batch_expm_matches_scipy() -> None:
    rng = np.random.default_rng(1)
    scales = np.array([0.01, 0.3, 3.0])[rng.integers(0, 3, 40)]
    M = rng.normal(size=(40, 9, 9)) * scales[:, None, None]
    ref = np.stack([scipy.linalg.expm(m) for m in M])
    assert np.max(np.abs(batch_expm(M) - ref)) / np.max(np.abs(ref)) < 1e-11


# ---- gains -----------------------------------------------------------------------------------
def test_gains_shapes_grid_and_holding(planned: dict[str, Planned]) -> None:
    p = planned["square-4m"]
    g = gains(p.result, p.problem.robot, p.problem.limits, ControllerOptions(rate=50.0))
    K = g.gains.shape[0]
    assert g.gains.shape == (K, 2, 7)
    assert g.state_names == STATE_NAMES
    assert math.ceil(p.reference.duration / 0.02 - 1e-9) == K
    np.testing.assert_allclose(np.diff(g.t)[:-1], 0.02, atol=1e-12)
    assert g.t[0] == 0.0 and g.t[-1] < p.reference.duration
    assert np.all(np.isfinite(g.gains))
    # holding: no gain on the states that cannot be controlled at rest
    assert np.all(g.holding[:, [1, 6]] == 0.0)
    # the holding loop is stable on the controllable part at rest
    s = p.reference.states[-1].copy()
    s[3:] = 0.0
    A, B = path_jacobians(p.problem.robot, s[None, :], np.zeros((1, 2)))
    Phi, Gam = discretise(A, B, np.array([g.period]))
    idx = list(HOLD_STATES)
    closed = Phi[0][np.ix_(idx, idx)] - Gam[0][idx] @ g.holding[:, idx]
    radius = float(np.max(np.abs(np.linalg.eigvals(closed))))
    print(f"holding loop spectral radius {radius:.5f}")
    assert radius < 1.0
    # on a straight line the common and differential modes decouple: the rows mirror each
    # other, equal on (e_a, e_V, z_a), opposite on (e_c, e_psi, e_omega, z_c)
    q = planned["straight-10m"]
    gs = gains(q.result, q.problem.robot, q.problem.limits)
    np.testing.assert_allclose(gs.gains[:, 0, [0, 3, 5]], gs.gains[:, 1, [0, 3, 5]], atol=1e-9)
    np.testing.assert_allclose(
        gs.gains[:, 0, [1, 2, 4, 6]], -gs.gains[:, 1, [1, 2, 4, 6]], atol=1e-9
    )


def test_gains_along_the_plan_stabilise_the_linearised_error(planned: dict[str, Planned]) -> None:
    """The TV-LQR on the discretised error dynamics contracts an initial error to a small
    fraction over the plan (linear check of the recursion itself)."""
    p = planned["slalom-10"]
    opts = ControllerOptions()
    g = compute_gains(p.reference, p.problem.robot, p.torque_limit, opts)
    A, B = path_jacobians(p.problem.robot, p.reference.state(g.t), p.reference.torque(g.t))
    Phi, Gam = discretise(A, B, np.full(g.t.size, g.period))
    e = np.array([0.02, 0.02, 0.02, 0.05, 0.05, 0.0, 0.0])
    start = float(np.linalg.norm(e[:5]))
    for k in range(g.t.size):
        e = (Phi[k] - Gam[k] @ g.gains[k]) @ e
    assert float(np.linalg.norm(e[:5])) < 1e-3 * start


# ---- saturation ------------------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(
    tl=st.floats(-5, 5),
    tr=st.floats(-5, 5),
    fl=st.floats(-1, 1),
    fr=st.floats(-1, 1),
    priority=st.booleans(),
)
def test_saturate_never_exceeds_the_limit(
    tl: float, tr: float, fl: float, fr: float, priority: bool
) -> None:
    out = saturate(np.array([tl, tr]), 0.6, priority, np.array([fl, fr]) * 0.6)
    assert np.all(np.abs(out) <= 0.6 + 1e-15)
    if abs(tl) <= 0.6 and abs(tr) <= 0.6:
        np.testing.assert_allclose(out, [tl, tr], atol=1e-15)


def test_steering_priority_keeps_the_turn() -> None:
    # both wheels asked for more than the limit, with a turn: the turn survives
    out = saturate(np.array([0.5, 0.9]), 0.6, True)
    assert out[1] - out[0] == pytest.approx(0.4)
    assert max(abs(out)) == pytest.approx(0.6)
    plain = saturate(np.array([0.5, 0.9]), 0.6, False)
    assert plain[1] - plain[0] == pytest.approx(0.1)
    # a large braking correction against a saturated turn keeps its reserve
    ff = np.array([-0.6, 0.6])
    out = saturate(ff + np.array([-0.4, -0.4]), 0.6, True, ff, reserve=0.3, reserve_threshold=0.1)
    assert 0.5 * (out[0] + out[1]) == pytest.approx(-0.18)


# ---- estimator -------------------------------------------------------------------------------
def _estimator_run(plant: RobotParams) -> GainEstimator:
    ref = circle_reference(ROBOT)
    opts = ControllerOptions(governor=False)
    g = compute_gains(ref, ROBOT, 0.6, opts)
    ctrl = TrackingController(ref, g, ROBOT, opts)
    sim_plant = Plant(plant, g.period)
    s = ref.states[0].copy()
    for _ in range(round(ref.duration / g.period)):
        ctrl.step(s)
        prof = ctrl.torque_profile(sim_plant.n_sub)
        s = sim_plant.advance(s, prof.T)[-1]
    return ctrl.estimator


def test_estimator_stays_at_the_model_on_the_model() -> None:
    est = _estimator_run(ROBOT)
    np.testing.assert_allclose(est.theta, [[1, 0, 0], [1, 0, 0]], atol=1e-6)


def test_estimator_finds_a_heavier_plant(perturbed_runs: dict[str, Comparison]) -> None:
    """On the straight line (pure common mode) the estimate of rho_c = 1 / k_V settles at
    the plant's m r over the model's."""
    plant = PERTURBED.apply(ROBOT)
    expect = (plant.m * plant.wheel_radius) / (ROBOT.m * ROBOT.wheel_radius)
    run = perturbed_runs["straight-10m"].closed_loop
    got = float(run.inflation[np.searchsorted(run.t, 3.0), 0])
    print(f"rho_c estimated {got:.4f}, plant m r / model m r {expect:.4f}")
    assert got == pytest.approx(expect, rel=0.03)


# ---- plant -----------------------------------------------------------------------------------
def test_rk4_plant_matches_cvodes() -> None:
    """The plant's fixed-step RK4 (1 ms) against model.direct.simulate on linear torques."""
    robot = ROBOT.with_overrides(com_offset=0.1, rolling_resistance=0.01)
    plant = Plant(robot, 0.01, 1e-3)
    t = np.linspace(0.0, 2.0, 201)
    T = np.column_stack([0.3 + 0.2 * np.sin(3 * t), 0.4 - 0.3 * np.cos(2 * t)])
    s = np.array([0.0, 0.0, 0.2, 0.1, 0.0])
    ref = simulate(robot, s, t, T)
    out = [s]
    for k in range(200):
        nodes = np.linspace(t[k], t[k + 1], 2 * plant.n_sub + 1)
        prof = np.column_stack([np.interp(nodes, t, T[:, 0]), np.interp(nodes, t, T[:, 1])])
        s = plant.advance(s, prof.T)[-1]
        out.append(s)
    err = float(np.max(np.abs(np.array(out) - ref.states)))
    print(f"RK4 vs CVODES over 2 s: {err:.2e}")
    assert err < 1e-8


# ---- metrics ---------------------------------------------------------------------------------
def test_path_errors_on_a_circle() -> None:
    ref = circle_reference(ROBOT, speed=1.0, rate=0.5)
    R = 2.0
    t = ref.t[::10]
    psi = 0.5 * t
    # 1 cm outside the counter-clockwise circle (to the robot's right), 0.1 s behind
    lag = 0.1
    ang = 0.5 * (t - lag)
    states = np.column_stack(
        [(R + 0.01) * np.sin(ang), R - (R + 0.01) * np.cos(ang), ang + 0.02, 1 + 0 * t, 0.5 + 0 * t]
    )
    err = path_errors(ref, t, states)
    inside = t > 0.2
    np.testing.assert_allclose(err.cross_track[inside], -0.01, atol=1e-5)
    np.testing.assert_allclose(err.along_track[inside], -R * 0.5 * lag, rtol=1e-3)
    np.testing.assert_allclose(err.heading[inside], 0.02, atol=1e-4)
    assert psi.shape == t.shape


# ---- options, hooks, noise -------------------------------------------------------------------
def test_options_validate() -> None:
    with pytest.raises(ValidationError):
        ControllerOptions(governor_speed_band=(0.2, 0.1))
    with pytest.raises(ValidationError):
        PlantPerturbation(platform_mass_scale=0.0)
    with pytest.raises(ValidationError):
        SimulationOptions(position_noise=-1.0)
    assert PlantPerturbation().apply(ROBOT) == ROBOT


def test_srm_torque_loop_delivers_bucket_means_at_the_nodes() -> None:
    """The SRM drives in the loop: node values are the half-substep means of the drives,
    averaged over one substep around each node, and the RK4 (Simpson) impulse of a period is
    the drives' own integral of the torque over it."""
    loop = SrmTorqueLoop(ROBOT)
    state = np.array([0.0, 0.0, 0.0, 1.0, 0.5])  # V = 1 m/s, omega = 0.5 rad/s
    n, r, l = ROBOT.gear_ratio, ROBOT.wheel_radius, ROBOT.half_track
    np.testing.assert_allclose(
        loop.motor_speeds(state), [n * (1.0 - 0.5 * l) / r, n * (1.0 + 0.5 * l) / r]
    )
    h, n_sub = 0.01, 10
    hp = h / n_sub
    offsets = np.arange(2 * n_sub + 1) * (hp / 2)
    command = np.vstack([np.full(2 * n_sub + 1, 0.3), np.linspace(-0.2, -0.25, 2 * n_sub + 1)])
    for k in range(5):
        delivered = loop.deliver(k * h, k * h + offsets, command, state)
        step = loop.last
        assert step is not None
        b = step.motor_torque_mean
        assert b.shape == (2, 2 * n_sub)
        np.testing.assert_array_equal(delivered[:, 0], b[:, 0])
        np.testing.assert_array_equal(delivered[:, -1], b[:, -1])
        np.testing.assert_allclose(delivered[:, 1:-1], 0.5 * (b[:, :-1] + b[:, 1:]), rtol=1e-15)
        simpson = sum(
            hp * (delivered[:, 2 * j] + 4 * delivered[:, 2 * j + 1] + delivered[:, 2 * j + 2]) / 6
            for j in range(n_sub)
        )
        np.testing.assert_allclose(simpson, np.sum(b, axis=1) * hp / 2, rtol=1e-12)
    # after the first period (the phases start de-energised) the mean follows the command
    mean = np.mean(delivered, axis=1)
    print(f"SRM loop at 1 m/s, 0.5 rad/s: mean delivered {mean} N m for (0.3, -0.225) N m")
    np.testing.assert_allclose(mean, [0.3, -0.225], rtol=0.03)
    assert loop.stats.periods == 5
    assert np.all(loop.stats.peak_current <= loop.motor.current_limit)
    with pytest.raises(ValueError, match="drives are at"):
        loop.deliver(0.0, offsets, command, state)  # out of order
    with pytest.raises(ValueError, match="nodes"):
        loop.deliver(5 * h, 5 * h + offsets[:-1], command[:, :-1], state)


def test_srm_torque_loop_option_closes_the_loop() -> None:
    """``SimulationOptions(torque_loop="srm")`` runs the switching-level drives in the loop."""
    ref = circle_reference(ROBOT, duration=3.0)
    limit = 0.6
    g = compute_gains(ref, ROBOT, limit)
    ideal = closed_loop(ref, g, ROBOT, ROBOT)
    srm = closed_loop(ref, g, ROBOT, ROBOT, simulation=SimulationOptions(torque_loop="srm"))

    def distance(run: RunResult) -> float:
        inside = run.t <= ref.duration + 1e-9
        d = run.states[inside, :2] - ref.state(run.t[inside])[:, :2]
        return float(np.max(np.hypot(d[:, 0], d[:, 1])))

    print(
        f"circle, SRM drives in the loop: max cross-track "
        f"{srm.max_cross_track_error * 1e3:.3f} mm (ideal {ideal.max_cross_track_error * 1e3:.3f}"
        f" mm), max |p - p_ref| {distance(srm) * 1e3:.3f} mm (ideal "
        f"{distance(ideal) * 1e3:.3f} mm)"
    )
    assert not np.array_equal(srm.torques, ideal.torques)  # really another torque loop
    assert srm.max_cross_track_error <= 2 * max(ideal.max_cross_track_error, 1e-3)
    assert distance(srm) <= 2 * max(distance(ideal), 1e-3)


class WeakTorqueLoop:
    """A torque loop that delivers 90 % of the command (a mis-calibrated current loop)."""

    name = "weak"

    def deliver(
        self, t0: float, times: np.ndarray, command: np.ndarray, state: np.ndarray
    ) -> np.ndarray:
        return 0.9 * command


def test_custom_torque_loop_in_the_loop(planned: dict[str, Planned]) -> None:
    p = planned["square-4m"]
    c = track(p.result, p.problem.robot, p.torque_limit, torque_loop=WeakTorqueLoop())
    cl = c.closed_loop
    print(
        f"90 % torque loop: final {cl.final_error * 1e3:.3f} mm, "
        f"max cross-track {cl.max_cross_track_error * 1e3:.3f} mm"
    )
    assert cl.final_error <= 0.02 and cl.max_cross_track_error <= 0.05


def test_noise_and_delay_are_seeded_and_bounded(planned: dict[str, Planned]) -> None:
    p = planned["square-4m"]
    sim = SimulationOptions(position_noise=1e-3, measurement_delay=0.01, seed=7)
    a = track(p.result, p.problem.robot, p.torque_limit, PERTURBED, simulation=sim).closed_loop
    b = track(p.result, p.problem.robot, p.torque_limit, PERTURBED, simulation=sim).closed_loop
    np.testing.assert_array_equal(a.states, b.states)
    print(
        f"1 mm noise, 10 ms delay, wrong model: final {a.final_error * 1e3:.3f} mm, "
        f"max cross-track {a.max_cross_track_error * 1e3:.3f} mm"
    )
    assert a.final_error <= 0.02 and a.max_cross_track_error <= 0.05


def test_time_indexed_reference_fails_where_the_governor_holds(
    planned: dict[str, Planned],
) -> None:
    """Why the governor: a time-optimal plan leaves no torque to catch up with, so a purely
    time-indexed reference on the heavier plant runs ahead round the corners."""
    p = planned["square-4m"]
    opts = ControllerOptions(governor=False)
    c = track(p.result, p.problem.robot, p.torque_limit, PERTURBED, opts)
    print(f"time-indexed, wrong model: max cross-track {c.closed_loop.max_cross_track_error:.3f} m")
    assert c.closed_loop.max_cross_track_error > 0.05

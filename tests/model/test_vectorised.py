"""NumPy column evaluation of the model's SX functions and the fixed-step integrators,
against CasADi's own evaluation and CVODES."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from model.direct import interval_end_states, simulate, simulate_fixed_step
from model.dynamics import functions
from model.params import default_robot
from model.vectorised import MIN_COLUMNS, ColumnFunction


@pytest.mark.parametrize("name", ["f_motor", "f_wheel", "inverse_wheel"])
def test_columns_equal_the_casadi_call(name: str) -> None:
    robot = default_robot().with_overrides(viscous_friction=0.01, rolling_resistance=0.02)
    f = functions()[name]
    rng = np.random.default_rng(0)
    for k in (3, MIN_COLUMNS, 5000):
        s = rng.normal(size=(5, k))
        u = rng.normal(size=(2, k))
        want = np.asarray(f(s, u, robot.vector()))
        (got,) = ColumnFunction(f)(s, u, robot.vector())
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=1e-15)


def test_every_supported_operation() -> None:
    x = ca.SX.sym("x", 2)
    ops = [
        ca.sin(x[0]) * ca.cos(x[1]),
        ca.atan2(x[0], x[1]),
        ca.fmax(x[0], x[1]) - ca.fmin(x[0], x[1]),
        ca.if_else(x[0] > x[1], x[0] ** 3, -x[1]),
        ca.sqrt(ca.fabs(x[0])) + ca.exp(-(x[1] ** 2)) + ca.tanh(x[0]) / (1 + x[1] ** 2),
        ca.sign(x[1]) * ca.log(1 + x[0] ** 2) + ca.fabs(x[0]) ** 2.5 * (x[0] > 0),
    ]
    f = ca.Function("ops", [x], [ca.vertcat(*ops)])
    pts = np.random.default_rng(1).normal(size=(2, 400))
    want = np.asarray(f(pts))
    (got,) = ColumnFunction(f)(pts)
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14)


def test_unsupported_inputs_are_refused() -> None:
    x = ca.MX.sym("x")
    with pytest.raises(TypeError):
        ColumnFunction(ca.Function("mx", [x], [2 * x]))
    y = ca.SX.sym("y", 2)
    f = ca.Function("two", [y], [y[0] * y[1]])
    with pytest.raises(ValueError):
        ColumnFunction(f)(np.zeros((3, 100)))


def _profile() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 12.0, 121)
    T = np.column_stack([0.4 * np.sin(1.3 * t), 0.5 * np.cos(0.7 * t) - 0.1])
    return t, T, np.array([0.3, -0.2, 0.4, 0.2, -0.1])


def test_fixed_step_matches_cvodes() -> None:
    """RK4 at <= 5 ms between torque samples 0.1 s apart: micrometres from CVODES at rtol
    1e-10 over 12 s of a turning, accelerating robot (positions move by metres)."""
    robot = default_robot()
    t, T, x0 = _profile()
    out = np.array([0.0, 3.3, 7.77, 12.0])
    ref = simulate(robot, x0, t, T, t_out=out)
    got = simulate_fixed_step(robot, x0, t, T, t_out=out)
    assert np.abs(ref.states[-1, :2] - x0[:2]).max() > 1.0
    np.testing.assert_allclose(got.states, ref.states, rtol=0, atol=2e-6)
    coarse = simulate_fixed_step(robot, x0, t, T, t_out=out, max_step=0.1)
    # the test can fail: one step per sample is much worse
    assert np.abs(coarse.states - ref.states).max() > 10 * np.abs(got.states - ref.states).max()


def test_interval_end_states_match_cvodes() -> None:
    robot = default_robot()
    rng = np.random.default_rng(2)
    n = 300
    x0 = rng.normal(size=(n, 5)) * [1, 1, 1, 0.5, 0.5]
    T0 = rng.uniform(-0.6, 0.6, (n, 2))
    T1 = rng.uniform(-0.6, 0.6, (n, 2))
    h = rng.uniform(0.01, 0.5, n)
    got = interval_end_states(robot, x0, T0, T1, h)
    for j in range(0, n, 30):
        ref = simulate(robot, x0[j], [0.0, h[j]], np.vstack([T0[j], T1[j]]))
        np.testing.assert_allclose(got[j], ref.states[-1], rtol=0, atol=1e-6)

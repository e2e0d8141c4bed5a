"""The NLP layout of :mod:`planners.transcription` against independent NumPy evaluations.

The decision vector holds the five states at every collocation point and the torques at the
mesh points only; these tests pin down what that means: the torques between mesh points are
the linear interpolants, the rate rows are (T_j+1 - T_j) -+ R h_j, the rows of g and their
bounds line up, and the mesh term is the stated convex quadratic.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from planners import PlanProblem
from planners.bounds import ENERGY_MESH_SHARE, mesh_weight, nlp_bounds, nlp_parameters
from planners.collocation import radau_points
from planners.constraints import NZ
from planners.transcription import FAMILIES, Layout, _build_expressions

INTERVALS = (4, 5, 3)
PROBLEM = PlanProblem.from_request(
    {
        "waypoints": [{"x": 0, "y": 0}, {"x": 2, "y": 0}, {"x": 3, "y": 1.5}, {"x": 3, "y": 3}],
        "limits": {
            "motor_torque": 0.6,
            "motor_torque_rate": 9.0,
            "speed": 1.5,
            "motor_speed": 250.0,
            "motor_power": 60.0,
            "lateral_acceleration": 2.0,
        },
        "corridor": 0.4,
    }
)


def _random_w(layout: Layout, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    w = rng.normal(size=layout.n_w)
    w[layout.h_slice()] = rng.uniform(0.1, 0.5, layout.n_intervals)
    return w


def test_pack_unpack_round_trip_and_linear_torques() -> None:
    layout = Layout(INTERVALS, FAMILIES)
    w = _random_w(layout)
    Z, U, h = layout.unpack(w)
    assert Z.shape == (layout.n_points, NZ) and U.shape == (layout.n_intervals, 2)
    np.testing.assert_array_equal(layout.pack(Z, h, w[layout.tau_slice()]), w)
    # torques at the Radau points of interval j: (1 - c) T_j + c T_j+1, with T at mesh points
    c = radau_points()
    TM = w[layout.torque_slice()].reshape(-1, 2)
    for j in range(layout.n_intervals):
        for r in range(4):
            want = (1 - c[r]) * TM[j] + c[r] * TM[j + 1]
            np.testing.assert_allclose(Z[3 * j + r, 5:7], want, rtol=0, atol=1e-15)
        np.testing.assert_allclose(U[j] * h[j], TM[j + 1] - TM[j], rtol=0, atol=1e-15)


def test_rows_and_bounds_line_up() -> None:
    problem = PROBLEM.resolved()
    layout = Layout(INTERVALS, FAMILIES)
    w_sym, q_sym, _, g_sym = _build_expressions(layout)
    tau_ref = np.array([1.5, 1.2, 1.0])
    q = nlp_parameters(problem, 1.0, 0.0, tau_ref, layout.n_intervals)
    assert q.size == layout.n_q
    b = nlp_bounds(problem, layout, np.zeros(len(INTERVALS) + 1), use_duration=False)
    assert b.lbw.size == b.ubw.size == layout.n_w
    assert b.lbg.size == b.ubg.size == g_sym.numel()

    w = _random_w(layout)
    g = np.asarray(ca.Function("g", [w_sym, q_sym], [g_sym])(w, q)).ravel()
    # rate rows: [dT_L - R h, dT_R - R h, dT_L + R h, dT_R + R h] / u_scale per interval
    TM = w[layout.torque_slice()].reshape(-1, 2)
    h = w[layout.h_slice()]
    R = problem.limits.torque_rate
    u_scale = problem.limits.motor_torque / 0.05
    dT = np.diff(TM, axis=0)
    want = np.column_stack([dT - R * h[:, None], dT + R * h[:, None]]) / u_scale
    np.testing.assert_allclose(g[layout.rate_row_slice()], want.ravel(), rtol=1e-12, atol=1e-14)
    assert np.all(b.ubg[layout.rate_row_slice()].reshape(-1, 4)[:, :2] == 0.0)
    assert np.all(b.lbg[layout.rate_row_slice()].reshape(-1, 4)[:, 2:] == 0.0)
    # mesh rows: h_j - 0.5 phi_j tau_k >= 0, h_j - 2 phi_j tau_k <= 0
    phi = layout.nominal_fractions()
    tau = w[layout.tau_slice()][layout.segment_of_interval()]
    mesh = g[layout.mesh_row_slice()].reshape(-1, 2)
    np.testing.assert_allclose(mesh[:, 0], h - 0.5 * phi * tau, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(mesh[:, 1], h - 2.0 * phi * tau, rtol=1e-12, atol=1e-14)
    # the last rows: tau_k - sum of its h_j, then the total duration
    starts = np.concatenate([[0], np.cumsum(INTERVALS)])
    tv = w[layout.tau_slice()]
    sums = [tv[k] - h[starts[k] : starts[k + 1]].sum() for k in range(len(INTERVALS))]
    np.testing.assert_allclose(g[-len(INTERVALS) - 1 : -1], sums, rtol=1e-12, atol=1e-14)
    assert g[-1] == pytest.approx(tv.sum(), rel=1e-14)


def test_mesh_term_is_the_stated_quadratic() -> None:
    problem = PROBLEM.resolved()
    layout = Layout(INTERVALS, ())
    w_sym, q_sym, f_sym, _ = _build_expressions(layout)
    tau_ref = np.array([1.5, 1.2, 1.0])
    q = nlp_parameters(problem, 1.0, 0.0, tau_ref, layout.n_intervals)
    w = _random_w(layout)
    w[layout.torque_slice()] = 0.0  # no torque-rate regularisation: f = sum tau + mesh term
    f = float(ca.Function("f", [w_sym, q_sym], [f_sym])(w, q)) - w[layout.tau_slice()].sum()
    w_mesh, tau_ref_q = layout.mesh_parameters(q)
    np.testing.assert_array_equal(tau_ref_q, tau_ref)
    assert w_mesh == mesh_weight(problem, tau_ref, layout.n_intervals)
    seg = layout.segment_of_interval()
    phi = layout.nominal_fractions()
    h, tau = w[layout.h_slice()], w[layout.tau_slice()][seg]
    want = w_mesh * np.mean(((h - phi * tau) / (phi * tau_ref[seg])) ** 2)
    assert f == pytest.approx(want, rel=1e-12)


def test_mesh_weight_falls_without_an_effective_rate_limit() -> None:
    tau_ref = np.array([3.0])
    slow = PlanProblem.from_request(
        {"waypoints": [{"x": 0, "y": 0}, {"x": 5, "y": 0}], "limits": {"motor_torque": 0.6}}
    )
    free = slow.model_copy(
        update={"limits": slow.limits.model_copy(update={"motor_torque_rate": 1e6})}
    )
    # default rate: t_r = 0.1 s against a mean interval of 3 s / 16: 4 t_r / hbar > 1
    assert mesh_weight(slow, tau_ref, 16) == pytest.approx(1.0)
    # 1e6 N m/s: t_r = 1.2 us, the floor
    assert mesh_weight(free, tau_ref, 16) == pytest.approx(0.1)
    # in between, proportional to 4 t_r / hbar
    assert mesh_weight(slow, tau_ref, 4) == pytest.approx(4 * 0.1 / 0.75)
    # minimum energy: a share of the objective's own scale
    assert mesh_weight(slow, tau_ref, 16, minimum_time=False, energy_ref=2.0) == pytest.approx(
        2.0 * ENERGY_MESH_SHARE
    )

"""The NLP of :mod:`planners.transcription` against independent evaluations.

The decision vector holds the five states at every collocation point, the torques at the
mesh points only, the interval lengths and three bookkeeping variables per interval; the NLP
is assembled from one interval function mapped over all intervals, with the Jacobian and
Hessian scattered from the intervals' own blocks. These tests pin down what that means: the
torques between mesh points are the linear interpolants, the rows of g and their bounds line
up, the bookkeeping rows hold for a packed vector, the assembled derivatives equal CasADi's
own derivatives of the assembled g and f, and the mesh term is the stated convex quadratic.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from model.dynamics import state_derivative
from planners import PlanProblem, plan
from planners.bounds import ENERGY_MESH_SHARE, mesh_weight, nlp_bounds, nlp_parameters
from planners.collocation import (
    derivative_matrix,
    integration_matrix,
    quadrature_weights,
    radau_points,
)
from planners.constraints import BOX_CORRIDOR, CORRIDOR, NZ
from planners.mesh import active_families
from planners.transcription import FAMILIES, Layout, _expressions
from tests.planners.helpers import scenario_request

INTERVALS = (4, 5, 3)
#: every family but the corridors: a layout whose interior positions are eliminated
OPEN = tuple(f for f in FAMILIES if f not in (CORRIDOR.name, BOX_CORRIDOR.name))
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
TAU_REF = np.array([1.5, 1.2, 1.0])


def _random_point(layout: Layout, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A packed decision vector (bookkeeping consistent) from random states and h."""
    rng = np.random.default_rng(seed)
    Z = rng.normal(size=(layout.n_points, NZ))
    h = rng.uniform(0.1, 0.5, layout.n_intervals)
    return layout.pack(Z, h), Z


def _g(layout: Layout, w: np.ndarray, q: np.ndarray) -> np.ndarray:
    ex = _expressions(layout)
    return np.asarray(ca.Function("g", [ex["w"], ex["q"]], [ex["g"]])(w, q)).ravel()


def test_pack_unpack_round_trip_and_linear_torques() -> None:
    layout = Layout(INTERVALS, FAMILIES)
    w, Z0 = _random_point(layout)
    Z, U, h = layout.unpack(w)
    assert Z.shape == (layout.n_points, NZ) and U.shape == (layout.n_intervals, 2)
    np.testing.assert_array_equal(Z[:, :5], Z0[:, :5])
    np.testing.assert_array_equal(layout.pack(Z, h), w)
    # torques at the Radau points of interval j: (1 - c) T_j + c T_j+1, with T at mesh points
    c = radau_points()
    TM = w[layout.torque_index]
    for j in range(layout.n_intervals):
        for r in range(4):
            want = (1 - c[r]) * TM[j] + c[r] * TM[j + 1]
            np.testing.assert_allclose(Z[3 * j + r, 5:7], want, rtol=0, atol=1e-15)
        np.testing.assert_allclose(U[j] * h[j], TM[j + 1] - TM[j], rtol=0, atol=1e-15)
    # bookkeeping: c = time since the segment began, d = its duration, e = time at the end
    seg = layout.segment_of_interval()
    tau = layout.tau(w)
    np.testing.assert_allclose(w[layout.d_index], tau[seg], rtol=1e-14)
    timed = Layout(INTERVALS, (*FAMILIES, "duration"))
    np.testing.assert_allclose(timed.pack(Z, h)[timed.e_index], np.cumsum(h), rtol=1e-14)
    with pytest.raises(ValueError):
        _ = layout.e_index
    last = layout.last_of_segment()
    np.testing.assert_allclose(w[layout.c_index][last], tau, rtol=1e-14)
    # every entry of w has one meaning
    parts = [
        layout.state_index.ravel(),
        layout.torque_index.ravel(),
        layout.h_index,
        layout.c_index,
        layout.d_index,
        layout.fixed_index,
    ]
    every = np.sort(np.concatenate(parts))
    np.testing.assert_array_equal(every, np.arange(layout.n_w))
    # the timed layout adds the clock e_j and e_-1 to every block and to the head
    assert timed.n_w == layout.n_w + layout.n_intervals + 1


def test_rows_and_bounds_line_up() -> None:
    problem = PROBLEM.resolved()
    layout = Layout(INTERVALS, FAMILIES)
    q = nlp_parameters(problem, layout, 1.0, 0.0, TAU_REF)
    assert q.size == layout.n_q
    b = nlp_bounds(problem, layout, np.zeros(len(INTERVALS) + 1), use_duration=False)
    assert b.lbw.size == b.ubw.size == layout.n_w
    assert b.lbg.size == b.ubg.size == layout.n_g

    w, _ = _random_point(layout)
    g = _g(layout, w, q)
    assert g.size == layout.n_g
    # rate rows: (dT_L, dT_R) / (R h) per interval, within [-1, 1]
    TM = w[layout.torque_index]
    h = w[layout.h_index]
    R = problem.limits.torque_rate
    dT = np.diff(TM, axis=0)
    rate = layout.rows("rate")
    np.testing.assert_allclose(g[rate], dT / (R * h[:, None]), rtol=1e-12, atol=1e-14)
    assert np.all(b.lbg[rate] == -1.0) and np.all(b.ubg[rate] == 1.0)
    # mesh rows: h_j / (phi_j tau_k) within [0.5, 2]
    phi = layout.nominal_fractions()
    tau = layout.tau(w)[layout.segment_of_interval()]
    mesh = layout.rows("mesh")
    np.testing.assert_allclose(g[mesh][:, 0], h / (phi * tau), rtol=1e-12, atol=1e-14)
    assert np.all(b.lbg[mesh] == 0.5) and np.all(b.ubg[mesh] == 2.0)
    # the bookkeeping rows vanish on a packed vector, and must
    np.testing.assert_allclose(g[layout.rows("link")], 0.0, atol=1e-13)
    assert np.all(b.lbg[layout.rows("link")] == 0.0) and np.all(b.ubg[layout.rows("link")] == 0.0)
    # defects: sum_r D[i, r] s_r - h f(s_i, T_i) against NumPy's eq. (9)
    Z, _, _ = layout.unpack(w)
    D = derivative_matrix()
    defects = g[layout.rows("defects")].reshape(layout.n_intervals, 3, 5)
    for j in (0, 4, layout.n_intervals - 1):
        pts = Z[3 * j : 3 * j + 4]
        for i in range(1, 4):
            fi = state_derivative(problem.robot, pts[i, :5], pts[i, 5:7])[0]
            want = D[i] @ pts[:, :5] - h[j] * fi
            np.testing.assert_allclose(defects[j, i - 1], want, rtol=1e-12, atol=1e-12)
    # the duration is the last e of a timed layout; a fixed duration is its bound
    fixed = PROBLEM.model_copy(update={"duration": 7.0})
    timed = Layout(INTERVALS, (*FAMILIES, "duration"))
    bd = nlp_bounds(fixed, timed, np.zeros(4), use_duration=True)
    assert bd.lbw[timed.e_index[-1]] == bd.ubw[timed.e_index[-1]] == 7.0
    with pytest.raises(ValueError):
        nlp_bounds(fixed, layout, np.zeros(4), use_duration=True)


@pytest.mark.parametrize("families", [FAMILIES, OPEN], ids=["corridor", "open"])
@pytest.mark.parametrize("timed", [False, True])
def test_assembled_derivatives_equal_casadi_derivatives(
    timed: bool, families: tuple[str, ...]
) -> None:
    """The Jacobian and Hessian scattered from the intervals' blocks (the solver's: compiled
    where model.native compiles them) against CasADi's AD of the assembled g and f of the
    interpreted interval functions (an independent derivation through the mapped graph),
    with and without the interior positions as variables."""
    problem = PROBLEM.resolved()
    layout = Layout(INTERVALS, (*families, "duration") if timed else families)
    ex = _expressions(layout)
    sx = _expressions(layout, interpreted=True)
    w_sym, q_sym = sx["w"], sx["q"]
    lam_f = ca.MX.sym("lf")
    lam_g = ca.MX.sym("lg", layout.n_g)
    lag = lam_f * sx["f"] + ca.dot(lam_g, sx["g"])
    ref = ca.Function(
        "ref",
        [w_sym, q_sym, lam_f, lam_g],
        [
            ca.gradient(sx["f"], w_sym),
            ca.jacobian(sx["g"], w_sym),
            ca.triu(ca.hessian(lag, w_sym)[0]),
        ],
    )
    q = nlp_parameters(problem, layout, 1.0, 0.3, TAU_REF, energy_ref=0.7)
    w, _ = _random_point(layout, seed=3)
    rng = np.random.default_rng(4)
    lg = rng.normal(size=layout.n_g)
    grad_ref, jac_ref, hess_ref = (np.asarray(ca.densify(m)) for m in ref(w, q, 0.7, lg))
    _, grad = ex["grad_f"](w, q)
    _, jac = ex["jac_g"](w, q)
    hess = ex["hess_lag"](w, q, 0.7, lg)
    np.testing.assert_allclose(np.asarray(grad).ravel(), grad_ref.ravel(), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.asarray(ca.densify(jac)), jac_ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.asarray(ca.densify(hess)), hess_ref, rtol=1e-10, atol=1e-9)
    assert float(np.abs(hess_ref).max()) > 1.0  # the check compares something


def test_structure_depends_only_on_the_interval_count() -> None:
    """Two meshes with the same interval count share one solver; the split into segments
    only changes parameters and bounds."""
    a, b = Layout((4, 5, 3), FAMILIES), Layout((6, 3, 3), FAMILIES)
    assert a.key == b.key and a.n_w == b.n_w and a.n_g == b.n_g
    assert Layout((4, 5, 4), FAMILIES).key != a.key


def test_mesh_term_is_the_stated_quadratic() -> None:
    problem = PROBLEM.resolved()
    layout = Layout(INTERVALS, ())
    ex = _expressions(layout)
    q = nlp_parameters(problem, layout, 1.0, 0.0, TAU_REF)
    w, _ = _random_point(layout)
    w[layout.torque_index] = 0.0  # no torque-rate regularisation: f = sum h + mesh term
    h = w[layout.h_index]
    f = float(ca.Function("f", [ex["w"], ex["q"]], [ex["f"]])(w, q)) - h.sum()
    w_mesh, tau_ref_q = layout.mesh_parameters(q)
    np.testing.assert_allclose(tau_ref_q, TAU_REF, rtol=1e-15)
    assert w_mesh == pytest.approx(mesh_weight(problem, TAU_REF, layout.n_intervals), rel=1e-14)
    seg = layout.segment_of_interval()
    phi = layout.nominal_fractions()
    tau = layout.tau(w)[seg]
    want = w_mesh * np.mean(((h - phi * tau) / (phi * TAU_REF[seg])) ** 2)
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


def test_eliminated_positions_solve_their_collocation_equations() -> None:
    """Without a corridor the interior positions are no variables. Unpacked, they are the
    collocation equations of x and y at the interior Radau points solved for them: with e
    the end's position row (p_3 - p_0 - h sum_k B_k f_k), the three position defects of the
    full layout, sum_r D[i, r] p_r - h f_i (eq. 9 in NumPy), are D[i, 3] e, so all vanish
    exactly when e does. The other states round-trip, and the other rows are the collocation
    defects of psi, V and omega."""
    problem = PROBLEM.resolved()
    layout = Layout(INTERVALS, OPEN)
    full = Layout(INTERVALS, FAMILIES)
    assert not layout.shape.positions and full.shape.positions
    N = layout.n_intervals
    assert full.n_w - layout.n_w == 4 * N
    inner = (layout.state_index[:, 0] < 0) & (layout.state_index[:, 1] < 0)
    assert inner.sum() == 2 * N and np.all(layout.state_index[:, 2:] >= 0)
    rng = np.random.default_rng(7)
    Z0 = rng.normal(size=(layout.n_points, NZ))
    Z0[:, 3] = rng.uniform(0.2, 1.5, layout.n_points)
    h = rng.uniform(0.1, 0.5, N)
    w = layout.pack(Z0, h)
    Z, _, h_out = layout.unpack(w)
    np.testing.assert_array_equal(h_out, h)
    np.testing.assert_array_equal(Z[~inner, :5], Z0[~inner, :5])
    np.testing.assert_array_equal(Z[:, 2:5], Z0[:, 2:5])
    assert np.abs(Z[inner, :2] - Z0[inner, :2]).min() > 1e-6  # computed, not the packed ones
    np.testing.assert_array_equal(layout.pack(Z, h), w)
    D = derivative_matrix()
    np.testing.assert_allclose(integration_matrix()[2], quadrature_weights(), rtol=1e-14)
    q = nlp_parameters(problem, layout, 1.0, 0.0, TAU_REF)
    g = _g(layout, w, q)
    defects = g[layout.rows("defects")].reshape(N, -1)
    assert defects.shape[1] == 3 * 3 + 2
    for j in range(N):
        pts = Z[3 * j : 3 * j + 4]
        f = state_derivative(problem.robot, pts[1:, :5], pts[1:, 5:7])
        want = D[1:] @ pts[:, :5] - h[j] * f  # (3, 5): the full layout's defects
        end = defects[j, 9:]
        assert np.abs(end).min() > 1e-3  # a random point: the end row does not hold
        np.testing.assert_allclose(want[:, :2], np.outer(D[1:, 3], end), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(defects[j, :9], want[:, 2:].ravel(), rtol=1e-12, atol=1e-12)


def test_eliminating_the_positions_leaves_the_plan() -> None:
    """The same route planned with the interior positions as variables (a corridor too wide
    to bound anything, so the corridor layout) and eliminated (no corridor): the same NLP, so
    the same duration and path to IPOPT's tolerance."""
    req = scenario_request("square-4m")
    wide = {**req, "corridor": 50.0}
    plans = []
    for r in (req, wide):
        problem = PlanProblem.from_request(r)
        plans.append((active_families(problem), plan(problem)))
    (open_f, a), (wide_f, b) = plans
    assert CORRIDOR.name not in open_f and BOX_CORRIDOR.name not in open_f
    assert CORRIDOR.name in wide_f or BOX_CORRIDOR.name in wide_f
    assert a.status.value == b.status.value == "optimal"
    assert a.duration == pytest.approx(b.duration, rel=2e-5)
    ta, tb = a.trajectory, b.trajectory
    assert ta is not None and tb is not None
    t = np.linspace(0.0, min(ta.t[-1], tb.t[-1]), 400)
    gap = np.hypot(
        np.interp(t, ta.t, ta.x) - np.interp(t, tb.t, tb.x),
        np.interp(t, ta.t, ta.y) - np.interp(t, tb.t, tb.y),
    )
    assert gap.max() < 2e-3, gap.max()

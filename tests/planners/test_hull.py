"""Limits held between collocation points by Bernstein hulls (:mod:`planners.constraints`,
``PointFamily.hull``; :func:`planners.transcription.bernstein_matrix`).

On a mesh interval the states are cubics and the torques lines in tau, so the yaw rate and
the motor speeds are cubics. The NLP bounds their Bernstein coefficients, which bounds the
polynomials at every instant (the convex hull property). These tests check the coefficients
against the monomial-to-Bernstein formula, the rows of g against the polynomials sampled
densely, the refinement's gain estimate against its closed form, and first solves of routes
whose yaw rate and motor speed the collocation points alone let pass the limit between them.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np
import pytest

from examples.general_routes import general_route
from planners import PlanProblem
from planners.bounds import LIMIT_MARGIN, nlp_bounds, nlp_parameters
from planners.collocation import interpolation_matrix
from planners.constraints import BY_LIMIT, NZ, PointFamily, limit_samples
from planners.guess import initial_guess
from planners.mesh import HULL_SAMPLES, hull_gains, mesh_intervals
from planners.solve import solve_on_mesh
from planners.transcription import (
    FAMILIES,
    Layout,
    TranscriptionCache,
    _expressions,
    bernstein_matrix,
    hull_families,
)

INTERVALS = (4, 5, 3)
PROBLEM = PlanProblem.from_request(
    {
        "waypoints": [{"x": 0, "y": 0}, {"x": 2, "y": 0}, {"x": 3, "y": 1.5}, {"x": 3, "y": 3}],
        "limits": {
            "motor_torque": 0.6,
            "speed": 1.5,
            "angular_speed": 2.0,
            "motor_speed": 250.0,
            "motor_power": 60.0,
        },
    }
)


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 6])
def test_bernstein_matrix_gives_the_polynomials_coefficients(degree: int) -> None:
    """beta = M v for the values v_i = p(i / m) of p(tau) = sum_i a_i tau^i equals the
    textbook conversion beta_k = sum_{i <= k} C(k, i) / C(m, i) a_i, and sum_k beta_k
    b_k(tau) reproduces p."""
    rng = np.random.default_rng(degree)
    a = rng.normal(size=degree + 1)
    tau_i = np.linspace(0.0, 1.0, degree + 1)
    v = np.polynomial.polynomial.polyval(tau_i, a)
    beta = bernstein_matrix(degree) @ v
    want = [
        sum(math.comb(k, i) / math.comb(degree, i) * a[i] for i in range(k + 1))
        for k in range(degree + 1)
    ]
    np.testing.assert_allclose(beta, want, rtol=1e-11, atol=1e-12)
    t = np.linspace(0.0, 1.0, 41)
    basis = np.array(
        [math.comb(degree, k) * t**k * (1 - t) ** (degree - k) for k in range(degree + 1)]
    )
    np.testing.assert_allclose(beta @ basis, np.polynomial.polynomial.polyval(t, a), atol=1e-11)


def _row_polynomials(layout: Layout, w: np.ndarray, fam: PointFamily, t: np.ndarray) -> np.ndarray:
    """The family's rows on every interval at the fractions ``t`` (K,) of it: states on
    their cubic, torques on their line, shape (rows, N, K)."""
    Z, _, _ = layout.unpack(w)
    N = layout.n_intervals
    A = interpolation_matrix(t)
    out = []
    for j in range(N):
        pts = Z[3 * j : 3 * j + 4]
        s = A @ pts[:, :5]
        T = (1 - t)[:, None] * pts[0, 5:] + t[:, None] * pts[3, 5:]
        out.append(limit_samples(PROBLEM.robot, np.column_stack([s, T]))[:, fam.columns].T)
    return np.stack(out, axis=1)


def test_hull_rows_bound_the_polynomials_between_the_points() -> None:
    """On a random decision vector, each hull row of g is a Bernstein coefficient of its
    row's polynomial on its interval: the polynomial sampled densely lies
    within the coefficients' range (with the interval's start value beta_0), the last
    coefficient is its end value, and the rows' bounds are the limit tightened by
    the NLP's margin."""
    problem = PROBLEM.resolved()
    layout = Layout(INTERVALS, FAMILIES)
    assert {f.name for f in hull_families(FAMILIES)} == {"angular_speed", "motor_speed"}
    rng = np.random.default_rng(7)
    Z = rng.normal(size=(layout.n_points, NZ))
    w = layout.pack(Z, rng.uniform(0.1, 0.5, layout.n_intervals))
    q = nlp_parameters(problem, layout, 1.0, 0.0, np.array([1.5, 1.2, 1.0]))
    ex = _expressions(layout)
    g = np.asarray(ca.Function("g", [ex["w"], ex["q"]], [ex["g"]])(w, q)).ravel()
    b = nlp_bounds(problem, layout, np.zeros(4), use_duration=False)
    hull = layout.rows("hull")
    rows = g[hull]  # (N, n_hull)
    col, spread = 0, 0.0
    t = np.linspace(0.0, 1.0, 201)
    for fam in hull_families(FAMILIES):
        m = fam.degree
        limit = getattr(problem.limits, str(fam.limit))
        n_rows = fam.columns.stop - fam.columns.start
        for r in range(n_rows):
            n_k = m - 1 if fam.z_columns else m
            beta = rows[:, col : col + n_k]
            p = _row_polynomials(layout, w, fam, t)[r]  # (N, K)
            lo = np.minimum(beta.min(axis=1), p[:, 0])
            hi = np.maximum(beta.max(axis=1), p[:, 0])
            if n_k == m:
                np.testing.assert_allclose(beta[:, -1], p[:, -1], rtol=1e-10, atol=1e-10)
            else:  # the interval's end value is a simple bound, not a row
                lo, hi = np.minimum(lo, p[:, -1]), np.maximum(hi, p[:, -1])
            assert np.all(p.max(axis=1) <= hi + 1e-9)
            assert np.all(p.min(axis=1) >= lo - 1e-9)
            spread = max(spread, float(np.max(hi - p.max(axis=1))))
            keep = limit * (1 - LIMIT_MARGIN)
            np.testing.assert_allclose(b.ubg[hull[:, col : col + n_k]], keep, rtol=1e-15)
            np.testing.assert_allclose(b.lbg[hull[:, col : col + n_k]], -keep, rtol=1e-15)
            col += n_k
    assert col == hull.shape[1]
    assert spread > 1e-3  # the hull is not the polynomial's own range: the check bites


def test_hull_gain_is_three_quarters_of_the_unused_slack_per_multiplier() -> None:
    """At rest (V = omega = 0) the motor speeds are zero on every interval, so the slack to
    the bound is the whole limit: a multiplier of 2 s s/rad on one hull row of interval 1
    predicts a gain of 3/4 x 2 x W_keep there, and nothing elsewhere; no multiplier, no
    gain."""
    problem = PROBLEM.resolved()
    layout = Layout(INTERVALS, ("motor_speed",))
    rng = np.random.default_rng(2)
    Z = rng.normal(size=(layout.n_points, NZ))
    Z[:, 3:5] = 0.0
    w = layout.pack(Z, rng.uniform(0.1, 0.5, layout.n_intervals))
    q = nlp_parameters(problem, layout, 1.0, 0.0, np.array([1.5, 1.2, 1.0]))
    b = nlp_bounds(problem, layout, np.zeros(4), use_duration=False)
    lam = np.zeros(layout.n_g)
    assert not np.any(hull_gains(layout, lam, w, q, b.ubg))
    lam[layout.rows("hull")[1, 2]] = -2.0
    gains = hull_gains(layout, lam, w, q, b.ubg)
    assert problem.limits.motor_speed is not None
    keep = problem.limits.motor_speed * (1 - LIMIT_MARGIN)
    np.testing.assert_allclose(gains[1], 0.75 * 2.0 * keep, rtol=1e-12)
    assert np.count_nonzero(gains) == 1
    assert HULL_SAMPLES >= 9


@pytest.mark.parametrize(
    ("seed", "limit"), [(19, "angular_speed"), (22, "angular_speed"), (5, "motor_speed")]
)
def test_a_first_solve_holds_the_limit_at_every_instant(seed: int, limit: str) -> None:
    """General routes whose first solve, with the limit imposed at the collocation points
    only, let the yaw rate pass it between the points by up to 9.7 % (seed 19, bench/
    README.md) and were refined twice about it (seeds 19, 22 and, for the motor speed, 5).
    With the hull the collocation polynomials, sampled 50 times per interval, stay within
    the limit tightened by the NLP's margin."""
    problem = PlanProblem.from_request(general_route(10, seed)).resolved()
    assert getattr(problem.limits, limit) is not None
    out = solve_on_mesh(
        problem,
        initial_guess(problem),
        mesh_intervals(problem),
        deadline=time.perf_counter() + 120.0,
        cache=TranscriptionCache(),
    )
    assert out.run.status.ok and out.sol is not None
    z, _ = out.sol.evaluate(out.sol.dense_times(50))
    fam = BY_LIMIT[limit]
    assert isinstance(fam, PointFamily)
    values = limit_samples(problem.robot, z)[:, fam.columns]
    ratio = float(np.abs(values).max()) / getattr(problem.limits, limit)
    assert ratio <= 1 - LIMIT_MARGIN + 1e-7
    assert ratio > 0.99  # the limit is reached: the route tests it

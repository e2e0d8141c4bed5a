"""Radau IIA (LGR, degree 3) points, weights and derivative matrix against independent facts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.polynomial import legendre

from planners.collocation import (
    DEGREE,
    derivative_interpolation_matrix,
    derivative_matrix,
    interpolation_matrix,
    lagrange_basis,
    quadrature_weights,
    radau_points,
)


def _radau_roots_from_legendre() -> np.ndarray:
    """Right Radau points (containing +1) on [-1, 1] are the roots of P_3 - P_2;
    mapped to [0, 1] by tau = (x + 1) / 2."""
    coeffs = np.zeros(DEGREE + 1)
    coeffs[DEGREE] = 1.0
    coeffs[DEGREE - 1] = -1.0
    x = np.sort(legendre.legroots(coeffs).real)
    return (x + 1.0) / 2.0


def test_points_are_roots_of_the_right_radau_polynomial() -> None:
    tau = radau_points()
    assert tau.shape == (DEGREE + 1,)
    assert tau[0] == 0.0
    expected = _radau_roots_from_legendre()
    np.testing.assert_allclose(tau[1:], expected, rtol=0, atol=1e-14)
    assert tau[-1] == 1.0  # right Radau: the interval end is collocated
    # and not the Gauss (P_3) or left Radau (P_3 + P_2) points
    gauss = (np.sort(legendre.legroots([0, 0, 0, 1])) + 1) / 2
    left = (np.sort(legendre.legroots([0, 0, 1, 1])) + 1) / 2
    assert np.max(np.abs(tau[1:] - gauss)) > 0.05
    assert np.max(np.abs(tau[1:] - left)) > 0.05


def test_weights_sum_to_one_and_match_closed_form() -> None:
    B = quadrature_weights()
    assert B.shape == (DEGREE,)
    assert B.sum() == pytest.approx(1.0, abs=1e-14)
    s6 = math.sqrt(6.0)
    np.testing.assert_allclose(B, [(16 - s6) / 36, (16 + s6) / 36, 1 / 9], rtol=0, atol=1e-14)


@pytest.mark.parametrize("degree", [0, 1, 2, 3, 4])
def test_quadrature_exact_up_to_degree_four(degree: int) -> None:
    c = radau_points()[1:]
    B = quadrature_weights()
    assert float(B @ c**degree) == pytest.approx(1.0 / (degree + 1), abs=1e-14)


def test_quadrature_not_exact_at_degree_five() -> None:
    # 3-point Radau has degree of exactness 2 s - 2 = 4 (Gauss would be exact here)
    c = radau_points()[1:]
    err = float(quadrature_weights() @ c**5) - 1.0 / 6.0
    assert abs(err) > 1e-4


def test_quadrature_exact_on_a_random_quartic() -> None:
    rng = np.random.default_rng(3)
    p = rng.normal(size=5)  # highest power first
    exact = np.polyval(np.polyint(p), 1.0) - np.polyval(np.polyint(p), 0.0)
    approx = float(quadrature_weights() @ np.polyval(p, radau_points()[1:]))
    assert approx == pytest.approx(exact, abs=1e-13)


def test_lagrange_basis_is_cardinal() -> None:
    tau = radau_points()
    np.testing.assert_allclose(interpolation_matrix(tau), np.eye(4), atol=1e-13)
    assert lagrange_basis().shape == (4, 4)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_derivative_matrix_exact_on_cubics(seed: int) -> None:
    rng = np.random.default_rng(seed)
    p = rng.normal(size=4)  # a random cubic, highest power first
    tau = radau_points()
    D = derivative_matrix()
    assert D.shape == (4, 4)
    np.testing.assert_allclose(D @ np.polyval(p, tau), np.polyval(np.polyder(p), tau), atol=1e-12)
    # on a point set it was not built on: interpolate and differentiate at random taus
    t = rng.uniform(0.0, 1.0, size=7)
    vals = derivative_interpolation_matrix(t) @ np.polyval(p, tau)
    np.testing.assert_allclose(vals, np.polyval(np.polyder(p), t), atol=1e-12)


def test_derivative_matrix_not_exact_on_quartics() -> None:
    tau = radau_points()
    D = derivative_matrix()
    err = D @ tau**4 - 4 * tau**3
    assert np.max(np.abs(err)) > 1e-3


def test_derivative_matrix_rows_sum_to_zero_and_match_interpolation() -> None:
    D = derivative_matrix()
    np.testing.assert_allclose(D.sum(axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(derivative_interpolation_matrix(radau_points()), D, atol=1e-13)


def test_inverse_of_collocation_block_is_the_radau_iia_butcher_matrix() -> None:
    # sum_r D[i, r] z_r = h f_i  <=>  z_i = z_0 + h sum_j A[i, j] f_j with A = inv(D[1:, 1:]);
    # Radau IIA is stiffly accurate: the last row of A is the weight vector b
    A = np.linalg.inv(derivative_matrix()[1:, 1:])
    np.testing.assert_allclose(A[-1], quadrature_weights(), atol=1e-13)
    np.testing.assert_allclose(A.sum(axis=1), radau_points()[1:], atol=1e-13)  # row sums = c
    s6 = math.sqrt(6.0)
    # the (1, 1) entry of the classical Radau IIA (order 5) tableau
    assert A[0, 0] == pytest.approx((88 - 7 * s6) / 360, abs=1e-13)

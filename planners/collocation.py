"""Legendre-Gauss-Radau (Radau IIA) collocation of degree 3 on the unit interval.

On each mesh interval [t_j, t_j + h] the state is the cubic polynomial through the interval's
start point (tau = 0) and the three Radau points tau = (4 - sqrt 6)/10, (4 + sqrt 6)/10, 1;
the last point is the next interval's start, so states are continuous by construction. The
collocation equations of a state z with zdot = f(z, t), for i = 1..3, are

    sum_r D[i, r] z_r = h f(z_i, t_j + tau_i h),

with D the derivative matrix of the Lagrange basis on the four points. Quadrature over the
interval uses the Radau weights B (exact for polynomials of degree <= 4).
The points, basis, D and B are computed here from their definitions, not tabulated.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

DEGREE = 3

FloatArray = NDArray[np.float64]


@cache
def radau_points() -> FloatArray:
    """tau_0 = 0 and the Radau IIA points of degree 3 on [0, 1], shape (4,)."""
    s6 = np.sqrt(6.0)
    return np.array([0.0, (4.0 - s6) / 10.0, (4.0 + s6) / 10.0, 1.0])


@cache
def lagrange_basis() -> FloatArray:
    """Coefficients of the Lagrange basis l_r(tau), shape (4, 4), row r, highest power first."""
    tau = radau_points()
    rows = []
    for r in range(DEGREE + 1):
        others = np.delete(tau, r)
        poly = np.poly(others)
        rows.append(poly / np.polyval(poly, tau[r]))
    return np.array(rows)


@cache
def derivative_matrix() -> FloatArray:
    """D[i, r] = l_r'(tau_i), shape (4, 4)."""
    tau = radau_points()
    basis = lagrange_basis()
    return np.array(
        [[np.polyval(np.polyder(basis[r]), tau[i]) for r in range(4)] for i in range(4)]
    )


@cache
def integration_matrix() -> FloatArray:
    """A (3, 3), the inverse of D[1:, 1:]: the collocation equations of z solved for its
    values at the Radau points, z_i = z_0 + h sum_k A[i, k] f_k (i, k = 1..3; the rows of D
    sum to zero, so D[i, 0] = -sum_k D[i, k]). Its last row is the quadrature weights B."""
    out: FloatArray = np.asarray(np.linalg.inv(derivative_matrix()[1:, 1:]), dtype=np.float64)
    return out


def integrated_values(z0: Any, h: Any, f: Sequence[Any]) -> list[Any]:
    """[z_1, z_2, z_3], z_i = z_0 + h sum_k A[i, k] f_k (:func:`integration_matrix`): the
    collocation equations of a state whose derivative ``f`` (its values f_1..f_3 at the
    Radau points) reads no value of that state, solved for it. Arithmetic only, so z0, h and
    the f_k may be floats, NumPy arrays of a common (broadcast) shape or CasADi expressions."""
    A = integration_matrix()
    return [z0 + h * sum(float(A[i, k]) * f[k] for k in range(DEGREE)) for i in range(DEGREE)]


@cache
def quadrature_weights() -> FloatArray:
    """B_i = integral_0^1 l_i(tau) dtau for the collocation points i = 1..3, shape (3,)."""
    basis = lagrange_basis()
    w = []
    for r in range(1, DEGREE + 1):
        integ = np.polyint(basis[r])
        w.append(np.polyval(integ, 1.0) - np.polyval(integ, 0.0))
    return np.array(w)


def interpolation_matrix(tau: FloatArray) -> FloatArray:
    """Values of the four basis polynomials at ``tau`` (shape (K,)), returns shape (K, 4)."""
    basis = lagrange_basis()
    return np.column_stack([np.polyval(basis[r], tau) for r in range(4)])


def derivative_interpolation_matrix(tau: FloatArray) -> FloatArray:
    """Derivatives d l_r / dtau at ``tau`` (shape (K,)), returns shape (K, 4)."""
    basis = lagrange_basis()
    return np.column_stack([np.polyval(np.polyder(basis[r]), tau) for r in range(4)])

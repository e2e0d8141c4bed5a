"""Torque reference samples that a linear-interpolating torque loop reproduces faithfully.

The planned motor torque T(t) (from eq. 15 on the collocation polynomials) has kinks at
the mesh points, which do not fall on the output grid t_0 < t_1 < ... < t_K. Point samples
T(t_i) joined by straight lines miss the impulse of every kink, and an open-loop robot
integrates those small impulse errors into centimetres of drift. So the samples c_i are
instead the bounded L2 projection of T onto the hat functions phi_i of the grid (the basis of
linear interpolation):

    minimise  integral (sum_i c_i phi_i(t) - T(t))^2 dt   subject to  |c_i| <= T_max,

i.e. M c = b on the free samples, with the tridiagonal mass matrix
M_ii = (h_{i-1} + h_i)/3, M_i,i+1 = h_i/6 and b_i = integral T phi_i dt (trapezoidal rule on
a fine grid that contains the mesh points). The bound is handled by an active-set loop
(fix violators at the bound, release those whose multiplier has the wrong sign), each step
one banded solve, O(K).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded

from model.dynamics import FloatArray

MAX_ACTIVE_SET_STEPS = 50


def hat_loads(t: FloatArray, tf: FloatArray, f: FloatArray) -> FloatArray:
    """b_i = integral f phi_i dt by the trapezoidal rule on ``tf`` (sorted, spans ``t``).

    t: (K,) grid; tf: (F,) fine grid; f: (F, C) values at tf. Returns (K, C).
    """
    n = t.size
    h = np.diff(t)
    i = np.clip(np.searchsorted(t, tf, side="right") - 1, 0, n - 2)
    lam = np.clip((tf - t[i]) / h[i], 0.0, 1.0)
    w = np.zeros_like(tf)
    dtf = np.diff(tf)
    w[:-1] += dtf / 2
    w[1:] += dtf / 2
    b = np.zeros((n, f.shape[1]))
    for c in range(f.shape[1]):
        np.add.at(b[:, c], i, w * (1 - lam) * f[:, c])
        np.add.at(b[:, c], i + 1, w * lam * f[:, c])
    return b


def _mass_bands(t: FloatArray) -> FloatArray:
    h = np.diff(t)
    ab = np.zeros((3, t.size))
    ab[1, :-1] += h / 3
    ab[1, 1:] += h / 3
    ab[0, 1:] = h / 6
    ab[2, :-1] = h / 6
    return ab


def _mass_times(ab: FloatArray, c: FloatArray) -> FloatArray:
    out: FloatArray = ab[1] * c
    out[:-1] += ab[0, 1:] * c[1:]
    out[1:] += ab[2, :-1] * c[:-1]
    return out


def bounded_projection(t: FloatArray, b: FloatArray, bound: float) -> FloatArray:
    """Samples c (K,) minimising the L2 error of their linear interpolant, |c| <= bound.

    t: (K,) grid; b: (K,) loads from :func:`hat_loads`.
    """
    ab = _mass_bands(t)
    fixed = np.zeros(t.size, dtype=int)  # -1 at lower bound, +1 at upper, 0 free
    c = solve_banded((1, 1), ab, b)
    for _ in range(MAX_ACTIVE_SET_STEPS):
        grad = _mass_times(ab, c) - b
        release = ((fixed > 0) & (grad > 0)) | ((fixed < 0) & (grad < 0))
        add = (fixed == 0) & (np.abs(c) > bound)
        if not release.any() and not add.any():
            break
        fixed[release] = 0
        fixed[add] = np.sign(c[add]).astype(int)
        A = ab.copy()
        rhs = b.copy()
        idx = np.flatnonzero(fixed)
        A[1, idx] = 1.0
        # zero the fixed rows' off-diagonals: row i lives in A[0, i+1] and A[2, i-1]
        A[0, idx[idx + 1 < t.size] + 1] = 0.0
        A[2, idx[idx > 0] - 1] = 0.0
        rhs[idx] = fixed[idx] * bound
        c = solve_banded((1, 1), A, rhs)
    clipped: FloatArray = np.clip(c, -bound, bound)
    return clipped

"""Torque reference samples that a linear-interpolating torque loop reproduces faithfully.

The planned motor torque T(t) (from eq. 15 on the collocation polynomials) has kinks at
the mesh points, which do not fall on the output grid t_0 < t_1 < ... < t_K. Point samples
T(t_i) joined by straight lines miss the impulse of every kink, and an open-loop robot
integrates those small impulse errors into centimetres of drift. So the samples c_i are
instead the bounded L2 projection of T onto the hat functions phi_i of the grid (the basis of
linear interpolation):

    minimise  integral (sum_i c_i phi_i(t) - T(t))^2 dt,

i.e. M c = b, with the tridiagonal mass matrix M_ii = (h_{i-1} + h_i)/3,
M_i,i+1 = h_i/6 and b_i = integral T phi_i dt (trapezoidal rule on a fine grid that contains
the mesh points); summing the rows shows that the interpolant keeps the impulse integral T dt
exactly. Where a kink next to a saturated stretch makes the projection overshoot the limit
(by up to about rate x h / 8), the sample is clipped and the clipped impulse is handed to the
nearest samples with room, so the impulse stays exact: a plain bounded least-squares fit
loses it there, and on a 37 s route that alone drifts the open-loop robot by centimetres.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded

from model.dynamics import FloatArray

MAX_SPREAD = 20  # samples either side that may take a clipped excess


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


def quadrature_loads(t: FloatArray, tq: FloatArray, wq: FloatArray, f: FloatArray) -> FloatArray:
    """b_i = integral f phi_i dt by the quadrature rule (nodes ``tq`` (Q,), weights ``wq``
    (Q,)) whose pieces each lie inside one interval of the grid ``t`` (K,); f: (Q, C) values
    at the nodes. Returns (K, C)."""
    n = t.size
    i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, n - 2)
    lam = np.clip((tq - t[i]) / np.diff(t)[i], 0.0, 1.0)
    b = np.zeros((n, f.shape[1]))
    for c in range(f.shape[1]):
        b[:, c] = np.bincount(i, weights=wq * (1 - lam) * f[:, c], minlength=n)
        b[:, c] += np.bincount(i + 1, weights=wq * lam * f[:, c], minlength=n)
    return b


def _mass_bands(t: FloatArray) -> FloatArray:
    h = np.diff(t)
    ab = np.zeros((3, t.size))
    ab[1, :-1] += h / 3
    ab[1, 1:] += h / 3
    ab[0, 1:] = h / 6
    ab[2, :-1] = h / 6
    return ab


def projection(t: FloatArray, b: FloatArray) -> FloatArray:
    """Unbounded L2 projection: solve M c = b (tridiagonal), shape (K,)."""
    c: FloatArray = solve_banded((1, 1), _mass_bands(t), b)
    return c


def impulse_preserving_clip(t: FloatArray, c: FloatArray, bound: float | FloatArray) -> FloatArray:
    """Clip ``c`` to [-bound_i, bound_i] and hand each clipped excess to the nearest samples
    (1, then 2, ... up to ``MAX_SPREAD`` away, before after) that have room, so that the
    interpolant's integral (impulse) is unchanged: sample i carries the weight
    w_i = (h_{i-1} + h_i) / 2 in that integral, so an excess e_i moves as e_i w_i / w_j.
    ``bound``: one value, or one per sample (K,) (a limit that depends on the state, such as
    the power limit's P / |omega_m|), every value >= 0."""
    out = c.copy()
    lim = np.broadcast_to(np.asarray(bound, dtype=float), out.shape)
    h = np.diff(t)
    w = np.zeros(t.size)
    w[:-1] += h / 2
    w[1:] += h / 2
    n = t.size
    for i in np.flatnonzero(np.abs(out) > lim):
        excess = (out[i] - np.sign(out[i]) * lim[i]) * w[i]  # impulse to move [N m s]
        out[i] = np.sign(out[i]) * lim[i]
        for step in range(1, MAX_SPREAD + 1):
            for j in (i - step, i + step):
                if excess == 0.0 or not 0 <= j < n:
                    continue
                room = (np.sign(excess) * lim[j] - out[j]) * w[j]
                if room * excess <= 0.0:
                    continue
                take = excess if abs(excess) <= abs(room) else room
                out[j] += take / w[j]
                excess -= take
    return out


def bounded_projection(t: FloatArray, b: FloatArray, bound: float | FloatArray) -> FloatArray:
    """Samples c (K,): the L2 projection of the module docstring, then clipped to
    |c| <= bound with the clipped impulse moved to neighbouring samples.

    t: (K,) grid; b: (K,) loads from :func:`hat_loads`; bound: one value or one per sample
    (K,) (:func:`impulse_preserving_clip`).
    """
    return impulse_preserving_clip(t, projection(t, b), bound)

"""A planned path, edge by edge, as the NURBS curves of VDA 5050's ``trajectory`` field.

Each edge (the path between two waypoints) becomes a clamped cubic B-spline, i.e. a NURBS
of degree p = 3 whose weights are all 1:

    C(u) = sum_j N_{j,3}(u) P_j,  u in [0, 1],

over the knot vector ``[0, 0, 0, 0, u_1, ..., u_{n-4}, 1, 1, 1, 1]`` with the n - 4 interior
knots spread evenly in arc length. The fit is linear least squares of C(u_k) against the
plan's path points Q_k, parametrised by their arc-length fraction u_k = s_k / L, under hard
end conditions:

- P_0 = A and P_{n-1} = B, the edge's nodes (the curve starts and ends exactly there);
- P_1 = A + a d_0 and P_{n-2} = B - b d_1 with the unit travel directions d_0, d_1 of the
  plan at the ends and free lengths a, b (the end tangents C'(0) = 3 a d_0 / u_{p+1} and
  C'(1) point exactly along the plan's direction of travel);

the unknowns are a, b and the interior control points P_2 .. P_{n-3}. n grows from 4 until
the curve is within the tolerance of the path, or until the cap on control points; the
deviation achieved is always reported (:class:`EdgeFit`).

The deviation is the symmetric (Hausdorff) distance between the curve and the plan's
polyline (its samples joined by straight lines), the curve sampled every quarter
tolerance. The search for the fewest control points aims at :data:`FIT_TARGET` times the
tolerance, a margin for what lies between the curve's samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline
from scipy.spatial import cKDTree

DEGREE = 3
#: fewest control points of a cubic with both end tangents prescribed
MIN_CONTROL_POINTS = DEGREE + 1
#: path points closer than this along the path are one point (in-place rotation) [m]
STATIONARY = 1e-7
#: most curve points of one edge in the deviation (bounds its cost on long edges)
MAX_DENSE = 20_000
#: the fraction of the tolerance the search for the fewest control points aims at
FIT_TARGET = 0.9
#: nearest polyline vertices whose segments are searched for a point's distance
NEIGHBOURS = 3


@dataclass(frozen=True)
class EdgeFit:
    """One edge's curve: ``knots`` (n + 4,), ``control_points`` (n, 2) [m], the
    ``deviation`` [m] achieved against the path and whether it is within ``tolerance``."""

    knots: NDArray[np.float64]
    control_points: NDArray[np.float64]
    deviation: float
    tolerance: float
    length: float

    @property
    def within_tolerance(self) -> bool:
        return self.deviation <= self.tolerance


def travel_path(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    heading: NDArray[np.float64],
    v: NDArray[np.float64],
) -> tuple[NDArray[np.float64], float, float]:
    """The moving part of an edge's samples: its points (m, 2) with the stationary ones
    (in-place rotation) merged, and the directions of travel at its start and end [rad]
    (the heading, plus pi where the robot drives backwards)."""
    pts = np.column_stack([x, y])
    step = np.hypot(np.diff(x), np.diff(y))
    moving = np.flatnonzero(step > STATIONARY)
    if moving.size == 0:
        raise ValueError("the edge has no length")
    first, last = int(moving[0]), int(moving[-1]) + 1
    keep = np.concatenate([[first], moving + 1])
    # the direction of travel where translation starts and ends: the heading there, turned
    # by pi when the robot reverses (v < 0 on the first / last moving interval)
    back0 = v[first] + v[first + 1] < 0.0
    back1 = v[last - 1] + v[last] < 0.0
    d0 = float(heading[first]) + (np.pi if back0 else 0.0)
    d1 = float(heading[last]) + (np.pi if back1 else 0.0)
    out = pts[keep]
    out[0], out[-1] = pts[0], pts[-1]  # the nodes themselves, not a point a hair away
    return out, d0, d1


def _knots(n: int) -> NDArray[np.float64]:
    inner = np.linspace(0.0, 1.0, n - DEGREE + 1)
    return np.concatenate([np.zeros(DEGREE), inner, np.ones(DEGREE)])


def _solve(
    q: NDArray[np.float64],
    u: NDArray[np.float64],
    d0: NDArray[np.float64],
    d1: NDArray[np.float64],
    n: int,
    length: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Least-squares control points (n, 2) of the constrained cubic through q at u."""
    knots = _knots(n)
    basis = BSpline.design_matrix(u, knots, DEGREE).toarray()  # (m, n)
    a_pt, b_pt = q[0], q[-1]
    inner = n - 4
    # fixed part: P_0 = A, P_{n-1} = B, and the A, B parts of P_1 and P_{n-2}
    fixed = np.outer(basis[:, 0] + basis[:, 1], a_pt) + np.outer(
        basis[:, n - 2] + basis[:, n - 1], b_pt
    )
    rhs = (q - fixed).T.reshape(-1)  # x rows then y rows
    m = q.shape[0]
    cols = np.zeros((2 * m, 2 + 2 * inner))
    for k in range(2):
        rows = slice(k * m, (k + 1) * m)
        cols[rows, 0] = basis[:, 1] * d0[k]
        cols[rows, 1] = -basis[:, n - 2] * d1[k]
        cols[rows, 2 + k * inner : 2 + (k + 1) * inner] = basis[:, 2 : n - 2]
    z, *_ = np.linalg.lstsq(cols, rhs, rcond=None)
    # a and b must keep the tangents pointing along the travel: where the least-squares
    # lengths come out non-positive, the arc-length value |C'| = L is used instead
    natural_a = length * (knots[DEGREE + 1] - knots[1]) / DEGREE
    natural_b = length * (1.0 - knots[n - 1]) / DEGREE
    if z[0] <= 0.0 or z[1] <= 0.0:
        a = z[0] if z[0] > 0.0 else natural_a
        b = z[1] if z[1] > 0.0 else natural_b
        rhs2 = rhs - cols[:, 0] * a - cols[:, 1] * b
        if inner:
            zi, *_ = np.linalg.lstsq(cols[:, 2:], rhs2, rcond=None)
        else:
            zi = np.zeros(0)
        z = np.concatenate([[a, b], zi])
    p = np.empty((n, 2))
    p[0], p[-1] = a_pt, b_pt
    p[1] = a_pt + z[0] * d0
    p[n - 2] = b_pt - z[1] * d1
    if inner:
        p[2 : n - 2, 0] = z[2 : 2 + inner]
        p[2 : n - 2, 1] = z[2 + inner :]
    return knots, p


def _to_polyline(points: NDArray[np.float64], line: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance [m] of each of ``points`` (k, 2) to the polyline ``line`` (m, 2): to the
    segments beside its nearest vertices (an upper bound of the exact distance, equal to it
    where the polyline's vertices are dense against its curvature, as here)."""
    m = line.shape[0]
    near = min(NEIGHBOURS, m)
    _, idx = cKDTree(line).query(points, k=near)
    idx = np.asarray(idx).reshape(points.shape[0], near)
    best = np.full(points.shape[0], np.inf)
    for j0 in np.concatenate([idx - 1, idx], axis=1).T:
        j = np.clip(j0, 0, max(m - 2, 0))
        a = line[j]
        b = line[np.minimum(j + 1, m - 1)]
        ab = b - a
        den = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
        w = np.clip(np.sum((points - a) * ab, axis=1) / den, 0.0, 1.0)
        d = np.hypot(*(points - (a + w[:, None] * ab)).T)
        best = np.minimum(best, d)
    return best


def deviation(
    knots: NDArray[np.float64],
    control: NDArray[np.float64],
    path: NDArray[np.float64],
    tolerance: float,
) -> float:
    """Symmetric distance [m] between the curve and the polyline ``path`` (m, 2): the curve
    sampled every quarter tolerance (at most :data:`MAX_DENSE` points), each of its points to
    the path and each path point to the sampled curve."""
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    k = int(min(MAX_DENSE, max(64, np.ceil(4.0 * length / tolerance))))
    c = BSpline(knots, control, DEGREE)(np.linspace(0.0, 1.0, k))
    return float(max(np.max(_to_polyline(c, path)), np.max(_to_polyline(path, c))))


def fit_edge(
    path: NDArray[np.float64], d0: float, d1: float, tolerance: float, max_control_points: int
) -> EdgeFit:
    """The cubic NURBS of one edge: ``path`` (m, 2) its moving points from node to node,
    ``d0``/``d1`` the directions of travel at its ends [rad], ``tolerance`` [m]; the fewest
    control points (at least 4, at most ``max_control_points``) within the tolerance, or
    the closest fit with ``max_control_points``."""
    if max_control_points < MIN_CONTROL_POINTS:
        raise ValueError(f"a cubic needs at least {MIN_CONTROL_POINTS} control points")
    step = np.hypot(*np.diff(path, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(step)])
    length = float(s[-1])
    u = s / length
    t0 = np.array([np.cos(d0), np.sin(d0)])
    t1 = np.array([np.cos(d1), np.sin(d1)])
    best: EdgeFit | None = None

    def good(fit: EdgeFit) -> bool:
        return fit.deviation <= FIT_TARGET * tolerance

    def attempt(n: int) -> EdgeFit:
        knots, p = _solve(path, u, t0, t1, n, length)
        return EdgeFit(knots, p, deviation(knots, p, path, tolerance), tolerance, length)

    # grow the count geometrically until within the tolerance, then bisect down to the fewest
    lo, n = MIN_CONTROL_POINTS - 1, MIN_CONTROL_POINTS
    while True:
        n = min(n, max_control_points, max(MIN_CONTROL_POINTS, path.shape[0] + 2))
        fit = attempt(n)
        if best is None or fit.deviation < best.deviation:
            best = fit
        if good(fit) or n >= max_control_points or n >= path.shape[0] + 2:
            break
        lo, n = n, int(np.ceil(1.6 * n))
    if good(fit):
        hi = n
        best = fit
        while hi - lo > 1:
            mid = (lo + hi) // 2
            trial = attempt(mid)
            if good(trial):
                hi, best = mid, trial
            else:
                lo = mid
    return best

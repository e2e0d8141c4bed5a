"""Random dense routes: a smooth path sent as many closely spaced points, drawn from a seed.

A grid or lattice planner hands the fleet a path as points every few centimetres to a few
decimetres, not as the corners of a polyline. These routes are such paths: a curve whose
heading wanders smoothly,

    psi(s) = psi_0 + sum_k a_k sin(2 pi s / lambda_k + phi_k),   s in [0, L] [m],

with ``WAVES`` terms (wavelengths ``lambda_k`` uniform in ``WAVELENGTH_RANGE`` [m],
amplitudes keeping the curvature |psi'(s)| <= ``MAX_CURVATURE`` [1/m]), sampled at
``n_waypoints`` points of one spacing drawn uniformly from ``SPACING_RANGE`` [m], so
L = (n - 1) spacing. The waypoints are the curve's points; nothing else is given, and the
limits are the fleet's defaults (:data:`examples.warehouse_routes.LIMITS`). The same
(n, seed) always gives the same request; different seeds give routes never seen before.

Used by ``bench/dense_bench.py`` and by the planner's tests.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from examples.warehouse_routes import LIMITS

SPACING_RANGE = (0.05, 0.3)  # m
WAVES = 3
WAVELENGTH_RANGE = (2.0, 12.0)  # m
MAX_CURVATURE = 1.0  # 1/m: a turn of radius 1 m at the tightest
SUBSTEPS = 20  # integration steps of the curve per waypoint spacing


def dense_route(n_waypoints: int, seed: int) -> dict[str, Any]:
    """The plan request of a random dense route of ``n_waypoints`` (>= 2) points."""
    if n_waypoints < 2:
        raise ValueError("a route needs at least two waypoints")
    rng = np.random.default_rng([n_waypoints, seed, 7])
    spacing = round(float(rng.uniform(*SPACING_RANGE)), 3)
    lam = rng.uniform(*WAVELENGTH_RANGE, size=WAVES)
    phase = rng.uniform(0.0, 2 * math.pi, size=WAVES)
    weight = rng.uniform(0.2, 1.0, size=WAVES)
    # |psi'| = |sum a_k (2 pi / lam_k) cos(...)| <= sum |a_k| 2 pi / lam_k <= MAX_CURVATURE
    amp = weight * MAX_CURVATURE / np.sum(weight * 2 * math.pi / lam)
    psi0 = float(rng.uniform(-math.pi, math.pi))
    length = (n_waypoints - 1) * spacing
    s = np.linspace(0.0, length, (n_waypoints - 1) * SUBSTEPS + 1)
    psi = psi0 + np.sum(
        amp[:, None] * np.sin(2 * math.pi * s[None, :] / lam[:, None] + phase[:, None]), axis=0
    )
    # positions by the trapezoidal rule on (cos psi, sin psi), then every SUBSTEPS-th point
    ds = np.diff(s)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (np.cos(psi[1:]) + np.cos(psi[:-1])) * ds)])
    y = np.concatenate([[0.0], np.cumsum(0.5 * (np.sin(psi[1:]) + np.sin(psi[:-1])) * ds)])
    x0, y0 = float(rng.integers(-20, 21)), float(rng.integers(-20, 21))
    waypoints = [
        {"x": round(x0 + float(x[i]), 4), "y": round(y0 + float(y[i]), 4)}
        for i in range(0, s.size, SUBSTEPS)
    ]
    return {"waypoints": waypoints, "limits": dict(LIMITS)}

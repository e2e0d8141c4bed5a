"""Kinematic consistency of a sampled planar trajectory (no dynamics involved).

A differential-drive robot moves along its heading: xdot = V cos psi, ydot = V sin psi.
A planned trajectory whose position samples disagree with the integral of its own speed
and heading cannot be followed by any robot to better than that disagreement. With samples
t_k and

    D_k = p_{k+1} - p_k - int_{t_k}^{t_{k+1}} V (cos psi, sin psi) dt   (trapezoidal rule),

the disagreement accumulated over a window of w samples starting at k is
|sum_{i=k}^{k+w-1} D_i|. The trapezoidal rule adds O(V omega^2 dt^3) per step (micrometres
at 10 ms steps on our robots), so the measure is the trajectory's own inconsistency.
"""

from __future__ import annotations

import numpy as np

from model.dynamics import FloatArray


def window_inconsistency(
    t: FloatArray, x: FloatArray, y: FloatArray, psi: FloatArray, v: FloatArray, window: float
) -> tuple[FloatArray, FloatArray]:
    """Accumulated position disagreement over every window of ``window`` seconds.

    Args:
        t: (K,) increasing sample times [s]; x, y [m], psi [rad], v [m/s]: (K,) samples.
        window: window length [s]; it spans round(window / median step) steps, at least
            one and at most K - 1.

    Returns:
        (starts, d): the start time [s] of each window and its disagreement
        |sum of D_k over the window| [m], both of shape (K - w,).
    """
    dt = np.diff(t)
    vx = v * np.cos(psi)
    vy = v * np.sin(psi)
    D = np.column_stack(
        [
            np.diff(x) - 0.5 * (vx[1:] + vx[:-1]) * dt,
            np.diff(y) - 0.5 * (vy[1:] + vy[:-1]) * dt,
        ]
    )
    C = np.vstack([np.zeros(2), np.cumsum(D, axis=0)])
    w = max(1, min(round(window / float(np.median(dt))), C.shape[0] - 1))
    d = C[w:] - C[:-w]
    return np.asarray(t[: d.shape[0]], dtype=float), np.hypot(d[:, 0], d[:, 1])

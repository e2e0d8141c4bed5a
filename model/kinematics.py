"""Differential-drive kinematics: wheel and motor speeds, and the kinematic consistency of a
sampled planar trajectory (no dynamics involved).

With forward speed V [m/s] and yaw rate omega [rad/s] of the platform, wheel radius r [m],
half track l [m] and gear ratio n [-] (motor speed / wheel speed):

    wheel spin rates   thetadot_L = (V - l omega) / r,   thetadot_R = (V + l omega) / r  [rad/s]
    motor speeds       omega_m,i = n thetadot_i                                         [rad/s]

:func:`wheel_speeds` and :func:`motor_speeds` are the only definitions of the two formulas.
They use arithmetic alone, so the arguments may be floats, NumPy arrays of any (common,
broadcast) shape, or CasADi expressions (the NLP's limit rows are built from them).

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

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def planar_velocity(V: Any, psi: Any, trig: Any) -> tuple[Any, Any]:
    """(xdot, ydot) = V (cos psi, sin psi) [m/s]: the robot moves along its heading.
    ``trig`` is the module whose cos and sin apply to the arguments (``numpy`` for floats
    and arrays, ``casadi`` for expressions); the only definition of the formula."""
    return V * trig.cos(psi), V * trig.sin(psi)


def wheel_speeds(V: Any, omega: Any, wheel_radius: Any, half_track: Any) -> tuple[Any, Any]:
    """(thetadot_L, thetadot_R) = ((V - l omega) / r, (V + l omega) / r) [rad/s], in the
    shape of ``V`` and ``omega``."""
    l, r = half_track, wheel_radius
    return (V - l * omega) / r, (V + l * omega) / r


def motor_speeds(
    V: Any, omega: Any, gear_ratio: Any, wheel_radius: Any, half_track: Any
) -> tuple[Any, Any]:
    """(omega_m,L, omega_m,R) = n (V -+ l omega) / r [rad/s], in the shape of ``V`` and
    ``omega`` (motor side of the gear)."""
    left, right = wheel_speeds(V, omega, wheel_radius, half_track)
    return gear_ratio * left, gear_ratio * right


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

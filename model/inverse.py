"""The paper's inverse problem, eq. (14)-(15), with the brief's corrections.

(a) :func:`torques_from_motion`: from (psi, V, omega) and (Vdot, omegadot) to wheel and motor
    torques, by solving the last two rows of eq. (9) for the torques (eq. 15). This is the
    form to use when the robot turns in place (V = 0), where (14) is undefined.

(b) :func:`torques_from_path`: from timed samples x(t), y(t). Derivatives come from an
    interpolating quintic B-spline through the samples (``scipy.interpolate.make_interp_spline``
    with k = 5, "not-a-knot" ends): the interpolant's error is O(h^6) in position and
    O(h^{6-k}) in its k-th derivative on smooth data, so the third derivative needed by
    omegadot is O(h^3), well above the required second order. Then

        psi   = atan2(ydot, xdot)  (+ pi while reversing), unwrapped
        V     = s sqrt(xdot^2 + ydot^2), s = +1 forward, -1 reverse
        omega = (xdot yddot - ydot xddot) / (xdot^2 + ydot^2)                         (14)
        Vdot  = xddot cos psi + yddot sin psi (defined at rest too)
        omegadot = d/dt of (14), which needs the third derivatives.

    Reverse motion: the heading of a robot is continuous, while the direction of travel
    jumps by pi at a cusp. Starting from ``initial_heading`` (default: the direction of travel
    at the first moving sample) the sign s is chosen sample by sample so that psi stays
    within pi/2 of the previous heading. Near standstill (|v| < ``min_speed``), heading and
    yaw rate are not defined by x, y alone: those samples are flagged in ``low_speed`` and
    psi, omega, omegadot there are linearly interpolated from the neighbouring moving samples
    (held at the ends). A turn in place is invisible in x, y: use (a) for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import make_interp_spline

from model.dynamics import FloatArray, wheel_torques_for
from model.params import RobotParams

DEFAULT_MIN_SPEED = 1e-3  # m/s


@dataclass(frozen=True)
class InverseResult:
    """Inverse dynamics along a trajectory; all arrays have N rows.

    t [s]; psi [rad]; V [m/s]; omega [rad/s]; Vdot [m/s^2]; omegadot [rad/s^2];
    wheel_torques (N, 2) [N m] (left, right) at the wheels; motor_torques (N, 2) [N m]
    on the motor side (wheel torque / (eta n)); low_speed (N,) bool: heading undefined.
    """

    t: FloatArray
    psi: FloatArray
    V: FloatArray
    omega: FloatArray
    Vdot: FloatArray
    omegadot: FloatArray
    wheel_torques: FloatArray
    motor_torques: FloatArray
    low_speed: np.ndarray


def torques_from_motion(
    params: RobotParams,
    psi: ArrayLike,
    V: ArrayLike,
    omega: ArrayLike,
    Vdot: ArrayLike,
    omegadot: ArrayLike,
    t: ArrayLike | None = None,
) -> InverseResult:
    """Eq. (15): torques from a state trajectory and its time derivatives (form (a)).

    Inputs are 1-D arrays of equal length N (x and y are not needed: (9) does not depend on
    them). Returns an :class:`InverseResult`; ``t`` defaults to the sample index.
    """
    arrays = [np.asarray(a, dtype=float).reshape(-1) for a in (psi, V, omega, Vdot, omegadot)]
    n = arrays[0].size
    if any(a.size != n for a in arrays) or n == 0:
        raise ValueError("psi, V, omega, Vdot, omegadot must be 1-D arrays of one length")
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise ValueError("inverse dynamics inputs must be finite")
    ps, v, w, vd, wd = arrays
    states = np.column_stack([np.zeros(n), np.zeros(n), ps, v, w])
    M = wheel_torques_for(params, states, np.column_stack([vd, wd]))
    tt = np.arange(n, dtype=float) if t is None else np.asarray(t, dtype=float).reshape(-1)
    return InverseResult(
        t=tt,
        psi=ps,
        V=v,
        omega=w,
        Vdot=vd,
        omegadot=wd,
        wheel_torques=M,
        motor_torques=M / (params.gear_efficiency * params.gear_ratio),
        low_speed=np.zeros(n, dtype=bool),
    )


def _fill_gaps(values: FloatArray, bad: np.ndarray, t: FloatArray) -> FloatArray:
    if not bad.any() or bad.all():
        return values if not bad.all() else np.zeros_like(values)
    good = ~bad
    out = values.copy()
    out[bad] = np.interp(t[bad], t[good], values[good])
    return out


def path_derivatives(
    t: FloatArray, x: FloatArray, y: FloatArray
) -> tuple[list[FloatArray], list[FloatArray]]:
    """Derivatives 0..3 of x and y at the sample times from interpolating quintic splines."""
    k = 5 if t.size >= 6 else max(1, t.size - 1)
    sx = make_interp_spline(t, x, k=k)
    sy = make_interp_spline(t, y, k=k)
    dx = [np.asarray(sx(t, nu=j), dtype=float) if j <= k else np.zeros_like(t) for j in range(4)]
    dy = [np.asarray(sy(t, nu=j), dtype=float) if j <= k else np.zeros_like(t) for j in range(4)]
    return dx, dy


def torques_from_path(
    params: RobotParams,
    t: ArrayLike,
    x: ArrayLike,
    y: ArrayLike,
    *,
    initial_heading: float | None = None,
    min_speed: float = DEFAULT_MIN_SPEED,
) -> InverseResult:
    """Eq. (14)-(15) from timed x(t), y(t) samples (form (b)); see the module docstring.

    Args:
        t: shape (N,), strictly increasing [s], N >= 6 for the quintic spline.
        x, y: shape (N,) positions of Q [m].
        initial_heading: heading at t[0] [rad]; decides forward vs reverse at the start.
        min_speed: below this speed [m/s] the heading is taken from the neighbours.
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    xx = np.asarray(x, dtype=float).reshape(-1)
    yy = np.asarray(y, dtype=float).reshape(-1)
    if not (tt.size == xx.size == yy.size):
        raise ValueError("t, x and y must have the same length")
    if tt.size < 6:
        raise ValueError("at least 6 samples are needed for the quintic spline")
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(xx)) and np.all(np.isfinite(yy))):
        raise ValueError("t, x and y must be finite")
    if not np.all(np.diff(tt) > 0):
        raise ValueError("t must be strictly increasing")
    (_, x1, x2, x3), (_, y1, y2, y3) = path_derivatives(tt, xx, yy)
    speed2 = x1**2 + y1**2
    speed = np.sqrt(speed2)
    low = speed < min_speed
    travel = np.arctan2(y1, x1)

    # forward/reverse sign by heading continuity (see module docstring)
    sign = np.ones_like(tt)
    moving = np.flatnonzero(~low)
    if moving.size:
        prev = travel[moving[0]] if initial_heading is None else float(initial_heading)
        for i in moving:
            fwd = travel[i]
            d = np.angle(np.exp(1j * (fwd - prev)))
            if abs(d) > np.pi / 2:
                sign[i] = -1.0
                prev = prev + float(np.angle(np.exp(1j * (fwd + np.pi - prev))))
            else:
                prev = prev + float(d)
    heading_raw = travel + np.where(sign < 0, np.pi, 0.0)
    safe = np.where(low, 1.0, speed2)
    with np.errstate(invalid="ignore", divide="ignore"):
        cross = x1 * y2 - y1 * x2
        omega = cross / safe
        dcross = x1 * y3 - y1 * x3
        dspeed2 = 2.0 * (x1 * x2 + y1 * y2)
        omegadot = (dcross * safe - cross * dspeed2) / safe**2
    # unwrap over the moving samples only: placeholders in a low-speed gap would hide a
    # crossing of +-pi during the stop (then psi would spin through 2 pi across the gap)
    psi = np.zeros_like(tt)
    psi[moving] = np.unwrap(heading_raw[moving])
    if initial_heading is not None and moving.size:
        psi += 2 * np.pi * np.round((initial_heading - psi[moving[0]]) / (2 * np.pi))
    psi = _fill_gaps(psi, low, tt)
    if initial_heading is not None and low[0]:
        psi[: moving[0] if moving.size else psi.size] = initial_heading
    omega = _fill_gaps(omega, low, tt)
    omegadot = _fill_gaps(omegadot, low, tt)
    # xddot = Vdot cos psi - V omega sin psi, yddot = Vdot sin psi + V omega cos psi, so the
    # projection below is Vdot exactly, and stays defined at rest (V = 0).
    Vdot = x2 * np.cos(psi) + y2 * np.sin(psi)
    V = sign * speed
    res = torques_from_motion(params, psi, V, omega, Vdot, omegadot, t=tt)
    return InverseResult(
        t=tt,
        psi=psi,
        V=V,
        omega=omega,
        Vdot=Vdot,
        omegadot=omegadot,
        wheel_torques=res.wheel_torques,
        motor_torques=res.motor_torques,
        low_speed=low,
    )

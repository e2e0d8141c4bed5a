"""Initial guess: a smooth path through the waypoints with a limit-respecting time scaling.

Path: a piecewise cubic Hermite curve through the waypoints. The tangent direction at a
waypoint is its ``heading`` when given, otherwise the bisector of the incoming and outgoing
chord directions (the chord direction at the ends); the tangent length on segment k is the
chord length |W_k+1 - W_k|, so each piece is a well-shaped cubic.

Time scaling (a forward-backward pass over arc length s, as in classical time-optimal path
parameterisation with constant bounds): the speed cap at each path sample is

    v_cap(s) = min(v_max, sqrt(a_lat / |kappa|), omega_max / |kappa|,
                   W r / (n (1 + l |kappa|)), 0.8 v_torque(kappa)),

with v = 0 at the ends and at stop waypoints (at the start: the start state's speed, or 0
when it is not moving forward). Acceleration is bounded by a fraction of what
the torque limit gives on a straight line, a = 0.6 (2 eta n T_max) / (r m). The guess torques
come from the inverse dynamics of :mod:`model.dynamics` along the scaled path, clipped to the
limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.dynamics import FloatArray, wheel_torques_for
from model.kinematics import motor_speeds
from planners.problem import PlanProblem

SAMPLES_PER_SEGMENT = 200


@dataclass(frozen=True)
class PathGuess:
    """Densely sampled guess. t, x, y, psi, V, omega, T_L, T_R: shape (M,);
    waypoint_times: shape (S + 1,); segment: shape (M,) segment index of each sample."""

    t: FloatArray
    x: FloatArray
    y: FloatArray
    psi: FloatArray
    V: FloatArray
    omega: FloatArray
    T_L: FloatArray
    T_R: FloatArray
    waypoint_times: FloatArray

    def at(self, times: FloatArray) -> FloatArray:
        """Interpolated collocation state (x, y, psi, V, omega, T_L, T_R), shape (K, 7)."""
        cols = [self.x, self.y, self.psi, self.V, self.omega, self.T_L, self.T_R]
        return np.column_stack([np.interp(times, self.t, c) for c in cols])

    def restrict(self, first: int, last: int) -> PathGuess:
        """The part from waypoint ``first`` to waypoint ``last``, its clock starting at 0."""
        t0, t1 = float(self.waypoint_times[first]), float(self.waypoint_times[last])
        keep = (self.t > t0) & (self.t < t1)
        t = np.concatenate([[t0], self.t[keep], [t1]])
        z = self.at(t)
        return PathGuess(
            t=t - t0,
            x=z[:, 0],
            y=z[:, 1],
            psi=z[:, 2],
            V=z[:, 3],
            omega=z[:, 4],
            T_L=z[:, 5],
            T_R=z[:, 6],
            waypoint_times=self.waypoint_times[first : last + 1] - t0,
        )


def _tangents(problem: PlanProblem) -> FloatArray:
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    chords = np.diff(pts, axis=0)
    unit = chords / np.linalg.norm(chords, axis=1, keepdims=True)
    n = len(pts)
    tang = np.zeros((n, 2))
    for k, wpt in enumerate(problem.waypoints):
        if wpt.heading is not None:
            tang[k] = [np.cos(wpt.heading), np.sin(wpt.heading)]
        elif k == 0:
            tang[k] = unit[0]
        elif k == n - 1:
            tang[k] = unit[-1]
        else:
            b = unit[k - 1] + unit[k]
            nb = np.linalg.norm(b)
            tang[k] = b / nb if nb > 1e-6 else unit[k]
    return tang


def _speed_profile(
    s: FloatArray, v_cap: FloatArray, accel: float, zero_at: np.ndarray
) -> FloatArray:
    """The fastest speed profile under ``v_cap`` with |dV/dt| <= ``accel``, at rest at
    ``zero_at``: in u = V^2 the forward pass u_i+1 <= u_i + 2 a (s_i+1 - s_i) unrolls to
    u_i = min_j<=i (cap_j + 2 a (s_i - s_j)), a running minimum (the backward pass alike)."""
    u = v_cap.copy() ** 2
    u[zero_at] = 0.0
    u = np.minimum(u, 2 * accel * s + np.minimum.accumulate(u - 2 * accel * s))
    r = s[-1] - s
    u = np.minimum(u, 2 * accel * r + np.minimum.accumulate((u - 2 * accel * r)[::-1])[::-1])
    out: FloatArray = np.sqrt(np.maximum(u, 0.0))
    return out


def initial_guess(problem: PlanProblem, *, coast: bool = True) -> PathGuess:
    """The guess of the module docstring for ``problem``. With a moving start and ``coast``,
    the speed leaves the first waypoint at the start's speed and falls no faster than
    full braking on a straight line allows, sqrt(v0^2 - 2 a s), wherever the caps ahead
    would slow it sooner (the optimum from a state read off a fast plan cuts them);
    without ``coast`` the caps rule from the start."""
    robot, lim = problem.robot, problem.limits
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    tang = _tangents(problem)
    S = len(pts) - 1
    u = np.linspace(0.0, 1.0, SAMPLES_PER_SEGMENT + 1)
    # cubic Hermite basis (h00, h10, h01, h11) and its first and second derivatives in u,
    # each of shape (4, U): rows weight (W_k, m_k, W_k+1, m_k+1)
    bases = (
        np.array([2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2]),
        np.array([6 * u**2 - 6 * u, 3 * u**2 - 4 * u + 1, -6 * u**2 + 6 * u, 3 * u**2 - 2 * u]),
        np.array([12 * u - 6, 6 * u - 4, -12 * u + 6, 6 * u - 2]),
    )
    pieces: tuple[list[FloatArray], ...] = ([], [], [])
    for k in range(S):
        L = float(np.linalg.norm(pts[k + 1] - pts[k]))
        ctrl = np.array([pts[k], tang[k] * L, pts[k + 1], tang[k + 1] * L])  # (4, 2)
        sl = slice(0 if k == 0 else 1, None)
        for basis, out in zip(bases, pieces, strict=True):
            out.append((basis.T @ ctrl)[sl])
    P, dP, ddP = (np.vstack(p) for p in pieces)
    speed_u = np.maximum(np.linalg.norm(dP, axis=1), 1e-9)
    kappa = (dP[:, 0] * ddP[:, 1] - dP[:, 1] * ddP[:, 0]) / speed_u**3
    seg_len = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg_len)])
    wp_idx = np.arange(S + 1) * SAMPLES_PER_SEGMENT

    a_straight = (
        2
        * robot.gear_efficiency
        * robot.gear_ratio
        * lim.motor_torque
        / (robot.wheel_radius * robot.m)
    )
    accel = 0.6 * a_straight
    ak = np.abs(kappa) + 1e-9
    caps = [np.full_like(s, lim.speed if lim.speed is not None else 3.0)]
    if lim.lateral_acceleration is not None:
        caps.append(np.sqrt(lim.lateral_acceleration / ak))
    if lim.angular_speed is not None:
        caps.append(lim.angular_speed / ak)
    if lim.motor_speed is not None:
        # the outer motor's speed at V = 1 m/s on curvature |kappa| (omega = |kappa| V)
        _, outer = motor_speeds(1.0, ak, robot.gear_ratio, robot.wheel_radius, robot.half_track)
        caps.append(lim.motor_speed / outer)
    # turning needs differential torque: keep the centripetal demand within half the torque
    caps.append(np.sqrt(0.5 * a_straight / ak))
    v_cap = np.min(np.vstack(caps), axis=0)
    stops = [0, S] + [k for k, w in enumerate(problem.waypoints) if w.stop]
    start = problem.start
    if start is not None and start.v > 0.0:
        # a moving start: the profile leaves the first waypoint at the start's speed
        stops.remove(0)
        v_cap[0] = start.v
    v = _speed_profile(s, v_cap, accel, wp_idx[stops])
    if coast and start is not None and start.v > 0.0:
        # the robot is at start.v now and brakes at most as hard as the torque limit lets it
        # on a straight line: the guess keeps that speed over the path's first metres rather
        # than slowing at once for the caps ahead (which the optimum may well cut)
        braking = np.sqrt(np.maximum(start.v**2 - 2.0 * a_straight * s, 0.0))
        v = np.maximum(v, braking)
    dt = 2.0 * np.diff(s) / np.maximum(v[:-1] + v[1:], 1e-6)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    psi = np.unwrap(np.arctan2(dP[:, 1], dP[:, 0]))
    omega = kappa * v
    Vdot = np.gradient(v, t)
    omegadot = np.gradient(omega, t)
    states = np.column_stack([P[:, 0], P[:, 1], psi, v, omega])
    M = wheel_torques_for(robot, states, np.column_stack([Vdot, omegadot]))
    T = np.clip(M / (robot.gear_efficiency * robot.gear_ratio), -lim.motor_torque, lim.motor_torque)
    return PathGuess(
        t=t,
        x=P[:, 0],
        y=P[:, 1],
        psi=psi,
        V=v,
        omega=omega,
        T_L=T[:, 0],
        T_R=T[:, 1],
        waypoint_times=t[wp_idx],
    )

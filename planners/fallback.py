"""A plan that needs no optimisation: drive each leg straight, stop, turn on the spot.

When the time limit leaves no room to optimise (or to finish optimising) a route, the planner
still answers with a drivable plan. This one follows the polyline of the waypoints: at each
waypoint the robot comes to rest, turns on the spot to the next leg's direction (through the
waypoint's heading when one is given), and drives the leg on a straight line, every motion
a rest-to-rest profile of constant-jerk pieces (an S-curve: jerk, hold the acceleration,
jerk back, cruise, and the mirror image to stop). Such a plan satisfies every limit by
construction, with margins (``TORQUE_SHARE`` of the torque, ``RATE_SHARE`` of the torque
rate, ``SPEED_SHARE`` of the speeds), it stays on the corridor's centre line and stops at
every stop. It is checked like every plan.

Each constant-jerk piece is one mesh interval: on it the travelled distance (or the
heading) is a cubic in time and the speed a quadratic, so the collocation polynomials
represent the motion exactly (:class:`~planners.sampling.Solution`); the torques are eq. (15)
of that motion.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from model.dynamics import wheel_torques_for
from model.kinematics import motor_speeds
from planners.collocation import radau_points
from planners.mesh import active_families
from planners.problem import PlanProblem
from planners.sampling import Solution
from planners.transcription import Layout

TORQUE_SHARE = 0.9
RATE_SHARE = 0.85
SPEED_SHARE = 0.98
#: share of the torque a turn on the spot may spend on the a45 omega^2 term of eq. (9)
CENTRIPETAL_SHARE = 0.3
#: longest plan [s] (the longest duration a request may ask for)
MAX_DURATION = 3600.0
#: speed [m/s] and yaw rate [rad/s] caps when no limit bounds them
FREE_SPEED = 5.0
FREE_YAW_RATE = 10.0


@dataclass(frozen=True)
class _Piece:
    """One constant-jerk piece: ``kind`` "line" (distance q along direction ``theta`` from
    (x0, y0)) or "turn" (heading q at (x0, y0)); q, its rate and acceleration at the start,
    the jerk, and the duration [s]."""

    segment: int
    kind: str
    x0: float
    y0: float
    theta: float
    q0: float
    v0: float
    a0: float
    jerk: float
    h: float


def _s_curve(
    distance: float, v_max: float, a_max: float, j_max: float
) -> list[tuple[float, float]]:
    """(duration, jerk) of the pieces of a rest-to-rest move over ``distance`` (> 0) with
    |rate| <= v_max, |acceleration| <= a_max and |jerk| <= j_max."""

    def phases(v: float) -> tuple[float, float, float]:
        """(t_jerk, t_hold, a_peak) of accelerating from rest to v."""
        if v * j_max >= a_max * a_max:
            return a_max / j_max, v / a_max - a_max / j_max, a_max
        a = math.sqrt(v * j_max)
        return a / j_max, 0.0, a

    def ramp_distance(v: float) -> float:
        tj, ta, _ = phases(v)
        return v * (2 * tj + ta)  # accelerating and braking, each covers v (2 tj + ta) / 2

    v = v_max
    if ramp_distance(v) > distance:
        # the peak rate v that ramp_distance(v) = distance: with the acceleration capped
        # (v j >= a^2) the distance is v^2 / a + v a / j, a quadratic in v; without,
        # 2 v^(3/2) / sqrt(j)
        a_j = a_max / j_max
        v = 0.5 * a_max * (math.sqrt(a_j * a_j + 4.0 * distance / a_max) - a_j)
        if v * j_max < a_max * a_max:
            v = (0.5 * distance * math.sqrt(j_max)) ** (2.0 / 3.0)
        v = min(v, v_max)
    tj, ta, a = phases(v)
    cruise = max(0.0, (distance - ramp_distance(v)) / v) if v > 0 else 0.0
    jm = a / tj if tj > 0 else 0.0
    out = [(tj, jm), (ta, 0.0), (tj, -jm), (cruise, 0.0), (tj, -jm), (ta, 0.0), (tj, jm)]
    return [(t, j) for t, j in out if t > 1e-9]


def _pieces(
    segment: int, kind: str, x0: float, y0: float, theta: float, q0: float, sign: float,
    moves: list[tuple[float, float]],
) -> list[_Piece]:  # fmt: skip
    """Integrate the (duration, jerk) moves into pieces; ``sign`` -1 runs q backwards."""
    out = []
    q, v, a = q0, 0.0, 0.0
    for h, j in moves:
        js = sign * j
        out.append(_Piece(segment, kind, x0, y0, theta, q, v, a, js, h))
        q += v * h + a * h * h / 2 + js * h**3 / 6
        v += a * h + js * h * h / 2
        a += js * h
    return out


def _limits(problem: PlanProblem) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(v, a, jerk) caps of a straight move and (omega, alpha, jerk) caps of a turn."""
    robot, lim = problem.robot, problem.limits
    eta_n = robot.gear_efficiency * robot.gear_ratio
    r, l, n = robot.wheel_radius, robot.half_track, robot.gear_ratio
    M_max = TORQUE_SHARE * lim.motor_torque * eta_n  # wheel torque budget [N m]
    dM = RATE_SHARE * lim.torque_rate * eta_n  # wheel torque rate budget [N m/s]
    rolling = robot.rolling_resistance * (robot.platform_mass + 2 * robot.wheel_mass) * 9.81 * r / 2

    def friction(wheel_speed: float) -> float:
        return robot.viscous_friction * wheel_speed + rolling

    # the motor speed per unit of V driving straight, and per unit of omega on the spot
    _, straight = motor_speeds(1.0, 0.0, n, r, l)
    _, spin = motor_speeds(0.0, 1.0, n, r, l)
    v = min(FREE_SPEED if lim.speed is None else lim.speed, FREE_SPEED)
    if lim.motor_speed is not None:
        v = min(v, lim.motor_speed / straight)
    if lim.motor_power is not None:
        v = min(v, lim.motor_power / (straight * lim.motor_torque))
    v *= SPEED_SHARE
    a = 2 * robot.m4 * max(M_max - friction(v / r), 0.1 * M_max)
    j = 2 * robot.m4 * dM
    w = FREE_YAW_RATE if lim.angular_speed is None else lim.angular_speed
    if lim.motor_speed is not None:
        w = min(w, lim.motor_speed / spin)
    if lim.motor_power is not None:
        w = min(w, lim.motor_power / (spin * lim.motor_torque))
    if lim.lateral_acceleration is not None:
        pass  # V omega = 0 on the spot
    if abs(robot.a45) > 0:
        w = min(w, math.sqrt(CENTRIPETAL_SHARE * 2 * robot.m4 * M_max / abs(robot.a45)))
    w *= SPEED_SHARE
    spare = M_max - abs(robot.a45) * w * w / (2 * robot.m4) - friction(l * w / r)
    alpha = 2 * robot.m5 * max(spare, 0.1 * M_max)
    jerk_w = 2 * robot.m5 * dM * (1 - CENTRIPETAL_SHARE)
    return (v, a, j), (w, alpha, jerk_w)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def stop_and_turn(
    problem: PlanProblem, start_heading: float | None = None, duration: float | None = None
) -> Solution:
    """The plan of the module docstring for ``problem`` (at rest at its start, in
    ``start_heading`` if given, else in its first waypoint's heading or its first leg's
    direction). With ``duration`` [s] the plan is slowed down uniformly to take exactly that
    long (time scaled by k >= 1: speeds / k, accelerations / k^2, jerks / k^3, so every limit
    holds still better); a ValueError if it needs longer."""
    line, turn = _limits(problem)
    wps = problem.waypoints
    pts = np.array([[w.x, w.y] for w in wps])
    d = np.diff(pts, axis=0)
    chords = np.arctan2(d[:, 1], d[:, 0])
    lengths = np.linalg.norm(d, axis=1)
    if start_heading is not None:
        psi = float(start_heading)
    elif wps[0].heading is not None:
        psi = float(wps[0].heading)
    else:
        psi = float(chords[0])
    pieces: list[_Piece] = []

    def turn_to(segment: int, target: float, x: float, y: float) -> float:
        """Turn from the current heading to ``target`` (the short way); the new heading."""
        delta = _wrap(target - psi)
        if abs(delta) > 1e-9:
            moves = _s_curve(abs(delta), *turn)
            pieces.extend(
                _pieces(segment, "turn", x, y, 0.0, psi, math.copysign(1.0, delta), moves)
            )
        return psi + delta

    for k in range(len(lengths)):
        x0, y0 = float(pts[k, 0]), float(pts[k, 1])
        psi = turn_to(k, float(chords[k]), x0, y0)
        moves = _s_curve(float(lengths[k]), *line)
        pieces.extend(_pieces(k, "line", x0, y0, psi, 0.0, 1.0, moves))
        nxt = wps[k + 1].heading
        if nxt is not None:
            psi = turn_to(k, float(nxt), float(pts[k + 1, 0]), float(pts[k + 1, 1]))
    natural = sum(p.h for p in pieces)
    if not math.isfinite(natural) or natural > MAX_DURATION:
        raise ValueError(f"stopping at every waypoint would take {natural:.4g} s")
    if duration is not None:
        if natural > duration * (1 + 1e-9):
            raise ValueError(
                f"stopping at every waypoint takes {natural:.4g} s, more than {duration:.4g} s"
            )
        k_t = duration / natural
        pieces = [
            dataclasses.replace(
                p, h=p.h * k_t, v0=p.v0 / k_t, a0=p.a0 / k_t**2, jerk=p.jerk / k_t**3
            )
            for p in pieces
        ]
    return _solution(problem, pieces, len(lengths))


def _solution(problem: PlanProblem, pieces: list[_Piece], n_segments: int) -> Solution:
    counts = np.bincount([p.segment for p in pieces], minlength=n_segments)
    if np.any(counts == 0):
        raise ValueError("every segment needs at least one piece")
    timed = ("duration",) if problem.duration is not None else ()
    layout = Layout(tuple(int(c) for c in counts), (*active_families(problem), *timed))
    cols = np.array(
        [[p.x0, p.y0, p.theta, p.q0, p.v0, p.a0, p.jerk, p.h, p.kind == "line"] for p in pieces]
    )
    x0, y0, theta, q0, v0, a0, jerk, h, line = cols.T
    line = line.astype(bool)
    c = radau_points()
    # every piece at its Radau points (tau h), the first piece at its start too
    tau = c[None, 1:] * h[:, None]  # (n, 3)
    q = q0[:, None] + v0[:, None] * tau + a0[:, None] * tau**2 / 2 + jerk[:, None] * tau**3 / 6
    rate = v0[:, None] + a0[:, None] * tau + jerk[:, None] * tau**2 / 2
    acc = a0[:, None] + jerk[:, None] * tau
    L = line[:, None]
    x = np.where(L, x0[:, None] + q * np.cos(theta)[:, None], x0[:, None])
    y = np.where(L, y0[:, None] + q * np.sin(theta)[:, None], y0[:, None])
    psi = np.where(L, theta[:, None], q)
    V = np.where(L, rate, 0.0)
    om = np.where(L, 0.0, rate)
    Vd = np.where(L, acc, 0.0)
    omd = np.where(L, 0.0, acc)
    first = pieces[0]
    start = [first.x0, first.y0, first.theta if first.kind == "line" else first.q0, 0.0, 0.0]
    S = np.vstack([start, np.column_stack([a.ravel() for a in (x, y, psi, V, om)])])
    a_start = [first.a0, 0.0] if first.kind == "line" else [0.0, first.a0]
    A = np.vstack([a_start, np.column_stack([Vd.ravel(), omd.ravel()])])
    robot = problem.robot
    T = wheel_torques_for(robot, S, A) / (robot.gear_efficiency * robot.gear_ratio)
    return Solution.from_parts(layout, np.column_stack([S, T]), h)

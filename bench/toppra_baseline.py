"""The fleet bench's baseline: TOPP-RA on a cubic spline through the same waypoints.

A not-a-knot cubic spline x(u), y(u) through the waypoints, u the cumulative chord length,
is time-parameterised by TOPP-RA (the ``toppra`` package) under the motor-torque limit of
the corrected eq. (9) (solved for the motor torques, which are affine in the path
acceleration and quadratic in the path speed, as TOPP-RA requires) and the speed limit, on
``GRIDPOINTS`` grid points spread over the route by path parameter. One spline passes every
waypoint (the heading stays continuous, as a differential-drive robot's must, also through a
stop), with its end tangents along the start and goal headings where given; a stop waypoint
splits it into pieces that start and end at rest. The robot must have no dissipation (the
TOPP-RA form needs the torques quadratic in the path speed). TOPP-RA knows nothing of the
torque-rate limit, so its plans are not drivable by ours; its compute time is the yardstick
of the fleet bench's speed targets, and its duration the yardstick of their quality.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from model.dynamics import FloatArray
from planners import PlanProblem

GRIDPOINTS = 400


@dataclass(frozen=True)
class ToppraResult:
    """TOPP-RA's duration [s] (nan if it failed) and its wall time [s]."""

    duration: float
    seconds: float


def _spline(problem: PlanProblem) -> tuple[CubicSpline, FloatArray]:
    """The cubic spline through all waypoints, x(u), y(u) with u the cumulative chord
    length, its end tangents along the given start and goal headings (not-a-knot where none
    is given), and the knots u."""
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])

    def end(heading: float | None) -> Any:
        if heading is None:
            return "not-a-knot" if len(pts) > 3 else (2, np.zeros(2))
        return (1, np.array([math.cos(heading), math.sin(heading)]))

    bc = (end(problem.waypoints[0].heading), end(problem.waypoints[-1].heading))
    return CubicSpline(u, pts, bc_type=bc), u


def toppra_plan(problem: PlanProblem, gridpoints: int = GRIDPOINTS) -> ToppraResult:
    """TOPP-RA's minimum time for ``problem``'s waypoints on a cubic spline (module doc).

    One spline passes every waypoint (so the heading is continuous, as a differential-drive
    robot's must be); the path is split at the stop waypoints into pieces that TOPP-RA
    parameterises from rest to rest, with ``gridpoints`` grid points spread over the route
    by path parameter."""
    import toppra
    import toppra.algorithm as talgo
    import toppra.constraint as tcon

    toppra.setup_logging("WARNING")
    robot, lim = problem.robot, problem.limits
    if robot.viscous_friction or robot.rolling_resistance:
        raise ValueError("the TOPP-RA baseline assumes a robot without dissipation")
    t0 = time.perf_counter()
    xy, u = _spline(problem)
    eta_n = robot.gear_efficiency * robot.gear_ratio
    a45, m4, a54, m5 = robot.a45, robot.m4, robot.a54, robot.m5
    v_max = lim.speed if lim.speed is not None else 10.0

    def inv_dyn(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        # eq. (9) solved for the motor torques with V = xd cos psi + yd sin psi, omega = psid:
        # w = (T_L, T_R, V^2) in TOPP-RA's A(q) qdd + qd' B(q) qd form
        c, s = math.cos(q[2]), math.sin(q[2])
        V = qd[0] * c + qd[1] * s
        om = qd[2]
        Vd = qdd[0] * c + qdd[1] * s + om * (qd[1] * c - qd[0] * s)
        ssum = (Vd - a45 * om * om) / m4
        sdif = (qdd[2] - a54 * V * om) / m5
        return np.array([(ssum - sdif) / (2 * eta_n), (ssum + sdif) / (2 * eta_n), V * V])

    F = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]])
    g = np.array([lim.motor_torque] * 4 + [v_max**2])
    cuts = sorted({0, len(u) - 1} | {k for k, w in enumerate(problem.waypoints) if w.stop})
    duration = 0.0
    for a, b in itertools.pairwise(cuts):
        n = max(8, round(gridpoints * (u[b] - u[a]) / u[-1]))
        ud = np.linspace(u[a], u[b], n)
        d1 = xy(ud, 1)
        psi = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
        path = toppra.SplineInterpolator(ud - ud[0], np.column_stack([xy(ud), psi]))
        con = tcon.SecondOrderConstraint(
            inv_dyn,
            lambda _q: F,
            lambda _q: g,
            dof=3,
            discretization_scheme=tcon.DiscretizationType.Interpolation,
        )
        inst = talgo.TOPPRA(
            [con], path, gridpoints=ud - ud[0], parametrizer="ParametrizeConstAccel"
        )
        traj = inst.compute_trajectory(0.0, 0.0)
        if traj is None:
            return ToppraResult(math.nan, time.perf_counter() - t0)
        duration += float(traj.path_interval[1])
    return ToppraResult(duration, time.perf_counter() - t0)

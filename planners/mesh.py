"""Mesh sizing: intervals per segment from its length and turning, bucketed for reuse."""

from __future__ import annotations

import math

import numpy as np

from planners.problem import PlanProblem
from planners.transcription import FAMILIES

MIN_INTERVALS = 4
MAX_INITIAL_INTERVALS = 64
MAX_INTERVALS = 128  # after refinement
METRES_PER_INTERVAL = 0.75
RADIANS_PER_INTERVAL = math.pi / 8
INTERVAL_BUCKETS = (4, 5, 6, 8, 10, 12, 14, 16, 20, 24, 28, 32, 40, 48, 56, 64, 80, 96, 112, 128)


def active_families(problem: PlanProblem, *, use_corridor: bool = True) -> tuple[str, ...]:
    """The optional constraint families of :data:`FAMILIES` this problem needs."""
    lim = problem.limits
    present = {
        "motor_speed": lim.motor_speed is not None,
        "motor_power": lim.motor_power is not None,
        "lateral_acceleration": lim.lateral_acceleration is not None,
        "corridor": problem.corridor is not None and use_corridor,
    }
    return tuple(f for f in FAMILIES if present[f])


def bucket(n: int) -> int:
    for b in INTERVAL_BUCKETS:
        if b >= n:
            return b
    return INTERVAL_BUCKETS[-1]


def mesh_intervals(problem: PlanProblem) -> tuple[int, ...]:
    """Intervals per segment: 2 + length / 0.75 m + turning / (pi/8), bucketed, in [4, 64].

    Refinement (in :func:`planners.solve.plan`) may double a segment up to 128.

    Turning of a segment is half the heading change at each of its ends (chord directions,
    or the given headings at the ends).
    """
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    d = np.diff(pts, axis=0)
    length = np.linalg.norm(d, axis=1)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(ang))))  # at interior waypoints
    out = []
    for k in range(len(length)):
        t_in = turn[k - 1] / 2 if k > 0 else 0.0
        t_out = turn[k] / 2 if k < len(turn) else 0.0
        if k == 0 and problem.waypoints[0].heading is not None:
            t_in = abs(float(np.angle(np.exp(1j * (ang[0] - problem.waypoints[0].heading)))))
        if k == len(length) - 1 and problem.waypoints[-1].heading is not None:
            t_out = abs(float(np.angle(np.exp(1j * (problem.waypoints[-1].heading - ang[-1])))))
        n = 2 + length[k] / METRES_PER_INTERVAL + (t_in + t_out) / RADIANS_PER_INTERVAL
        out.append(bucket(int(min(max(math.ceil(n), MIN_INTERVALS), MAX_INITIAL_INTERVALS))))
    return tuple(out)

"""Mesh sizing: intervals per segment from its length and turning, bucketed for reuse."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from model.dynamics import NP, FloatArray
from planners.constraints import PATH_FAMILIES, limit_columns
from planners.problem import PlanProblem
from planners.sampling import Solution
from planners.transcription import H_MIN_FRACTION, Layout, hull_families

MIN_INTERVALS = 4
#: at most this many intervals on a segment to begin with (a leg of 190 m at 0.75 m each),
#: and after refinement: a 300 m leg into a stop capped at 64 and 128 intervals (2.3 m
#: each at best) still passed the torque limit by 0.2 % between the points where it
#: brakes; with 256 and 512 it is optimal, in less time
MAX_INITIAL_INTERVALS = 256
MAX_INTERVALS = 512  # after refinement
METRES_PER_INTERVAL = 0.75
RADIANS_PER_INTERVAL = math.pi / 8
#: refine when halving the shortest allowed intervals is predicted to improve the objective
#: (duration or torque-squared integral) by more than this fraction of it (see
#: :func:`mesh_limited_segments`)
MESH_GAIN_TOLERANCE = 3.5e-3
INTERVAL_BUCKETS = (
    *(4, 5, 6, 8, 10, 12, 14, 16, 20, 24, 28, 32, 40, 48, 56, 64, 80, 96, 112, 128),
    *(160, 192, 224, 256, 320, 384, 448, 512),
)


def active_families(problem: PlanProblem, *, use_corridor: bool = True) -> tuple[str, ...]:
    """The optional constraint families (:data:`planners.constraints.PATH_FAMILIES`) this
    problem needs, in their order."""
    return tuple(
        name
        for name, fam in PATH_FAMILIES.items()
        if fam.active(problem, use_corridor=use_corridor)
    )


def bucket(n: int) -> int:
    for b in INTERVAL_BUCKETS:
        if b >= n:
            return b
    return INTERVAL_BUCKETS[-1]


def total_buckets(up_to: int) -> tuple[int, ...]:
    """The interval totals of :func:`fit_to_bucket` up to ``up_to``."""
    return tuple(b for b in _total_buckets() if b <= up_to)


def _total_buckets() -> tuple[int, ...]:
    """Interval counts an NLP may have: 4..16 in steps of 2, then about 8 % apart."""
    out = list(range(4, 17, 2))
    while out[-1] < 100_000:
        out.append(max(out[-1] + 2, round(out[-1] * TOTAL_BUCKET_STEP / 2) * 2))
    return tuple(out)


#: ratio between consecutive total interval counts of :func:`fit_to_bucket`
TOTAL_BUCKET_STEP = 1.08


def fit_to_bucket(intervals: tuple[int, ...], need: ArrayLike | None = None) -> tuple[int, ...]:
    """``intervals`` with intervals added until their total is one of a few counts (about
    8 % apart), so that requests of nearby sizes share one built NLP (its structure is the
    total and the families, :mod:`planners.transcription`). Each interval goes to the segment
    whose ``need`` (default: its count) per interval it has is largest."""
    counts = list(intervals)
    total = sum(counts)
    target = next(b for b in _total_buckets() if b >= total)
    weight = np.asarray(counts if need is None else need, dtype=float)
    while total < target:
        k = int(np.argmax(weight / np.asarray(counts, dtype=float)))
        counts[k] += 1
        total += 1
    return tuple(counts)


def interval_need(problem: PlanProblem) -> FloatArray:
    """The unrounded interval count of each segment (see :func:`mesh_intervals`), (S,)."""
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    d = np.diff(pts, axis=0)
    length = np.linalg.norm(d, axis=1)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(ang))))  # at interior waypoints
    need = np.empty(length.size)
    for k in range(length.size):
        # a turn is shared by the segments either side; at a stop each turns on the spot
        t_in = turn[k - 1] / (1 if problem.waypoints[k].stop else 2) if k > 0 else 0.0
        t_out = turn[k] / (1 if problem.waypoints[k + 1].stop else 2) if k < len(turn) else 0.0
        if k == 0 and problem.waypoints[0].heading is not None:
            t_in = abs(float(np.angle(np.exp(1j * (ang[0] - problem.waypoints[0].heading)))))
        if k == len(length) - 1 and problem.waypoints[-1].heading is not None:
            t_out = abs(float(np.angle(np.exp(1j * (problem.waypoints[-1].heading - ang[-1])))))
        need[k] = 2 + length[k] / METRES_PER_INTERVAL + (t_in + t_out) / RADIANS_PER_INTERVAL
    return need


def mesh_intervals(problem: PlanProblem) -> tuple[int, ...]:
    """Intervals per segment: 2 + length / 0.75 m + turning / (pi/8), bucketed, in
    [MIN_INTERVALS, MAX_INITIAL_INTERVALS] = [4, 256].

    Refinement (in :func:`planners.solve.plan`) may double a segment up to MAX_INTERVALS.

    Turning of a segment is half the heading change at each of its ends (chord directions,
    or the given headings at the ends).
    """
    need = interval_need(problem)
    return tuple(
        bucket(int(min(max(math.ceil(n), MIN_INTERVALS), MAX_INITIAL_INTERVALS))) for n in need
    )


def mesh_gains(
    layout: Layout,
    lam_g: FloatArray,
    w: FloatArray,
    q: FloatArray,
    ubg: FloatArray | None = None,
) -> FloatArray:
    """Per segment, the objective gain predicted from halving its shortest allowed intervals.

    The moving mesh keeps h_j / (phi_j tau_k) >= H_MIN (the mesh row). Where that bound is
    active, the row's multiplier lambda_j is the sensitivity of the objective to it, so
    halving the smallest allowed interval (what doubling the segment's intervals does: the
    bound relaxed by H_MIN / 2) is predicted, to first order, to gain

        G_k = sum_{j in k} (|lambda_j| + pi_j phi_j tau_k) H_MIN / 2,

    where pi_j = max(0, -dP/dh_j), dP/dh_j = 2 w_mesh (h_j - phi_j tau_k) / (N (phi_j
    tau_ref,k)^2), is the pull of the convex mesh term (:mod:`planners.transcription`) on an
    interval the solution wants shorter than its nominal share: it acts like a soft bound.

    G has the objective's units (the duration [s], or the torque-squared integral over
    T_max^2 [s]). Typical cause for minimum time: a torque ramp at the rate limit inside a
    segment (for example where the speed limit is reached), which a coarse interval
    stretches; for minimum energy, torques that change fastest near the ends. ``lam_g`` are
    CasADi's constraint multipliers (negative for an active lower bound), ``w`` the decision
    vector, ``q`` the parameter vector of the solve (the estimate is that of IPOPT's
    objective, whose time or energy weight is 1). With ``ubg`` (the solve's upper row
    bounds) the gains of the intervals whose hull rows hold the plan back are added
    (:func:`hull_gains`). Shape (S,).
    """
    lam = np.asarray(lam_g, dtype=float)[layout.rows("mesh")[:, 0]]  # < 0: the lower bound
    tau = layout.tau(w)
    seg = layout.segment_of_interval()
    phi = layout.nominal_fractions()
    h = np.asarray(w, dtype=float)[layout.h_index]
    w_mesh, tau_ref = layout.mesh_parameters(q)
    scale = phi * tau_ref[seg]
    pull = 2.0 * w_mesh / layout.n_intervals * (h - phi * tau[seg]) / scale**2
    gain = (np.maximum(-lam, 0.0) + np.maximum(-pull, 0.0) * phi * tau[seg]) * H_MIN_FRACTION / 2
    if ubg is not None:
        gain = gain + hull_gains(layout, lam_g, w, q, ubg)
    return np.bincount(seg, weights=gain, minlength=layout.n_segments).astype(float)


#: tau points per interval where :func:`hull_gains` samples a row's polynomial
HULL_SAMPLES = 17


def hull_gains(
    layout: Layout, lam_g: FloatArray, w: FloatArray, q: FloatArray, ubg: FloatArray
) -> FloatArray:
    """Per interval (N,), the objective gain predicted from halving it where a family's
    hull rows hold the solution back (:class:`planners.constraints.PointFamily`, ``hull``).

    A hull row bounds a Bernstein coefficient beta_k of a row's polynomial p(tau) on a
    mesh interval; where it is active (multiplier lambda_k) the polynomial itself
    keeps a slack to the bound B that the plan cannot use, the gap between the hull and
    the curve. Halving the interval shrinks it about fourfold (it is second order in the
    interval's length), so the
    bound is predicted to relax by 3/4 of the mean slack B - |p| over the interval:

        G_j = sum_k |lambda_k| (3/4) mean_j(B - |p(tau)|),

    B read off the row's bounds, p sampled at HULL_SAMPLES points of the interval
    (:meth:`planners.sampling.Solution.evaluate`)."""
    families = hull_families(layout.families)
    N = layout.n_intervals
    out = np.zeros(N)
    if not families:
        return out
    hull = layout.rows("hull")
    lam = np.abs(np.asarray(lam_g, dtype=float)[hull])  # (N, n_hull)
    if not np.any(lam > 0.0):
        return out
    bound = np.abs(np.asarray(ubg, dtype=float)[hull])
    sol = Solution.from_w(layout, w)
    tau = np.linspace(0.0, 1.0, HULL_SAMPLES)
    z, _ = sol.evaluate((sol.t_start[:, None] + sol.h[:, None] * tau[None, :]).ravel())
    values = limit_columns(tuple(float(v) for v in np.asarray(q).reshape(-1)[:NP]))
    (rows,) = values(z.T)
    # mean |p| over each interval, per row of limit_function: (rows, N)
    mean = np.abs(np.asarray(rows)).reshape(-1, N, HULL_SAMPLES).mean(axis=2)
    col = 0
    for fam in families:
        per_row = fam.hull_rows() // (fam.columns.stop - fam.columns.start)
        for r in range(fam.columns.start, fam.columns.stop):
            idx = slice(col, col + per_row)
            slack = np.maximum(bound[:, idx] - mean[r][:, None], 0.0)
            out += 0.75 * np.sum(lam[:, idx] * np.where(np.isfinite(slack), slack, 0.0), 1)
            col += per_row
    return out


def mesh_limited_segments(gains: ArrayLike, objective: float) -> set[int]:
    """Segments whose shortest allowed intervals hold the objective back: if the predicted
    gains (:func:`mesh_gains`, (S,)) sum to more than ``MESH_GAIN_TOLERANCE`` x
    ``objective``, the segments holding at least half of it."""
    return segments_holding_half(gains, MESH_GAIN_TOLERANCE * float(objective))


def segments_holding_half(per_segment: ArrayLike, threshold: float) -> set[int]:
    """The largest contributors of ``per_segment`` (S,) that together hold at least half of
    its sum, or none if the sum is at most ``threshold``."""
    per_segment = np.asarray(per_segment, dtype=float)
    total = float(np.sum(per_segment))
    if total <= threshold:
        return set()
    order = np.argsort(per_segment)[::-1]
    share = np.cumsum(per_segment[order]) / total
    return {int(k) for k in order[: int(np.searchsorted(share, 0.5)) + 1]}

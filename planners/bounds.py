"""Bounds, parameters and the initial decision vector of one NLP solve.

Waypoint positions, headings, stops and every limit enter the cached NLP of
:mod:`planners.transcription` only through the bounds and the parameter vector built here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from model.dynamics import FloatArray
from planners.collocation import DEGREE, radau_points
from planners.constraints import MOTOR_TORQUE, POINT_FAMILIES, TORQUE_RATE
from planners.guess import PathGuess
from planners.problem import START_TOLERANCE, PlanProblem
from planners.transcription import (
    H_MAX_FRACTION,
    H_MIN_FRACTION,
    MESH_WEIGHT,
    MESH_WEIGHT_MIN,
    NS,
    Layout,
    hull_families,
    point_row_families,
)

#: the NLP imposes the point limits tightened by this fraction, so that the polynomials
#: between collocation points (and the torques of eq. 15 on them) stay within DENSE_TOLERANCE
LIMIT_MARGIN = 1e-3
REG_WEIGHT = 1e-3
#: weight [s] of the rest term w_rest ((T_L + T_R) / T_max)^2 at each interior stop of a
#: forward-only plan (planners.transcription, module docstring). 0.3 s holds the torque sum there to
#: 0.1-1.5 % of T_max on warehouse routes at 0.6-5 N m and 0.3-1.5 m/s, where V then stays
#: >= 0 on the dense grid; 0.1 s left 5 N m at 0.3 m/s dipping to -1.7 mm/s before a stop,
#: 1 s cost the 10-waypoint fleet routes with stops 16 % more IPOPT iterations (0.3 s: 3-4 %;
#: bench/README.md)
REST_WEIGHT = 0.3
#: the heading at every point of a segment stays within this much [rad] of the range of
#: the guess's headings at the segment's two waypoints (:func:`nlp_bounds`)
HEADING_SLACK = 1.5 * math.pi
#: weight of the mesh term for minimum energy, as a share of the guess's objective value
ENERGY_MESH_SHARE = 5e-3


@dataclass
class Bounds:
    lbw: FloatArray
    ubw: FloatArray
    lbg: FloatArray
    ubg: FloatArray


def nlp_bounds(
    problem: PlanProblem,
    layout: Layout,
    psi_guess: FloatArray,
    *,
    use_duration: bool,
    use_corridor: bool = True,
    torque_scale: float = 1.0,
    start: FloatArray | None = None,
    end: FloatArray | str = "goal",
    duration: float | None = None,
    tighten: Mapping[str, FloatArray] | None = None,
) -> Bounds:
    """Bounds on w and on the rows g of :mod:`planners.transcription` for ``problem``.

    ``psi_guess`` (S + 1,) are the guess's headings at the waypoints [rad]: a given heading
    is met in the turn nearest to it. The first waypoint is the route's start at rest
    unless ``start`` gives its full state (x, y, psi, V, omega, T_L, T_R) (7,); the last is
    the goal at rest (``end="goal"``), a stop (``"stop"``: V = omega = 0, torques free) or
    the full state ``end`` (7,). With ``use_duration`` the duration is ``duration`` (default
    the problem's). A problem's own start state (:attr:`PlanProblem.start`) serves when
    ``start`` is None.

    A given start state may sit at a limit (a state read off a plan), which the NLP imposes
    tightened by ``LIMIT_MARGIN``. A time-optimal plan rides its limits, so a state read
    off one lies on the edge of what can still be driven, and the margin alone would make
    the rest of the route infeasible from it: with the problem's own moving start the first
    segment's bounds are the limits themselves (no margin), and the first interval's are
    widened by :data:`planners.problem.START_TOLERANCE` (as much as the start may exceed
    them).

    ``tighten`` maps a family with path rows (:func:`planners.checks.row_families`) to a
    factor per segment (S,), 0 < f <= 1, on its rows' bounds over that segment's intervals:
    ``f limit keep`` at the path points, where the planner found the polynomial passing
    the limit between them by the factor 1 / f after refining the mesh
    (:func:`planners.solve._refine`).

    The bounds of each limit come from its family (:mod:`planners.constraints`): the
    simple bounds on z at every point and the rows of g of the active families at every
    path point; the torque-rate rows per interval.

    The heading psi at every point of segment k is bounded to
    [min(psi_k, psi_k+1) - HEADING_SLACK, max(psi_k, psi_k+1) + HEADING_SLACK] with psi_k
    the guess's headings at the waypoints. The eq. 9 rows read psi only through cos psi and
    sin psi, so a heading that winds by 2 pi somewhere meets them as well as one that does
    not, and on long intervals IPOPT's early steps could wind it: a 50 m x 50 m L took 230
    iterations to a plan that spun through 19 rad on its straight legs (73.4 s instead of
    67.6 s, its torques 16 % over the limit between the points, 4 m of re-simulation
    error), and a 300 m leg with a 6 degree bend into a 200 m one spun through 52 rad.
    A heading more than pi from the path's direction is a loop, never faster than turning
    on the spot; reversing (psi = direction + pi) stays inside the 1.5 pi."""
    lim = problem.limits
    S = layout.n_segments
    keep = 1.0 - LIMIT_MARGIN
    lbw = np.full(layout.n_w, -np.inf)
    ubw = np.full(layout.n_w, np.inf)
    si, ti = layout.state_index, layout.torque_index
    #: the simple bounds: the families bounding a column of z, and that column's indices
    on_z = [(fam, c) for fam in POINT_FAMILIES for c in fam.z_columns]
    for point_fam, c in on_z:
        z_lo, z_hi = point_fam.nlp_bounds(problem, keep, torque_scale)
        lbw[layout.z_index(c)], ubw[layout.z_index(c)] = z_lo, z_hi
    # the heading within HEADING_SLACK of the guess's range on each segment (docstring)
    seg_pt = layout.segment_of_point()
    lo_seg = np.minimum(psi_guess[:-1], psi_guess[1:]) - HEADING_SLACK
    hi_seg = np.maximum(psi_guess[:-1], psi_guess[1:]) + HEADING_SLACK
    lbw[si[:, 2]], ubw[si[:, 2]] = lo_seg[seg_pt], hi_seg[seg_pt]
    lbw[layout.h_index], ubw[layout.h_index] = 1e-4, 1e3
    lbw[layout.c_index], ubw[layout.c_index] = 0.0, 1e5
    if layout.shape.timed:
        lbw[layout.e_index], ubw[layout.e_index] = 0.0, 1e5
    lbw[layout.d_index], ubw[layout.d_index] = 1e-3, 1e4
    lbw[layout.fixed_index] = ubw[layout.fixed_index] = 0.0
    bp = layout.boundary_points()
    free_ends = TORQUE_RATE.free_ends(lim)
    for k, wpt in enumerate(problem.waypoints):
        i = si[int(bp[k])]
        lbw[i[0:2]] = ubw[i[0:2]] = (wpt.x, wpt.y)
        if wpt.heading is not None:
            target = wpt.heading + 2 * math.pi * round((psi_guess[k] - wpt.heading) / (2 * math.pi))
            lbw[i[2]] = ubw[i[2]] = target
        if wpt.stop or k in (0, S):
            lbw[i[3:5]] = ubw[i[3:5]] = 0.0
        if k in (0, S) and not free_ends:
            m = ti[int(bp[k]) // DEGREE]
            lbw[m] = ubw[m] = 0.0
    own = start is None
    if own:
        start = problem.start_vector()
    #: factors on each interval's limits for the problem's own moving start (None: none)
    widen = _start_widening(layout, keep) if own and start is not None else None
    if start is not None:
        z0 = np.array(start, dtype=float)
        if own:
            # the first waypoint's heading in the turn the guess (and the bounds) use
            z0[2] = lbw[si[0, 2]]
        if widen is not None:
            per_point = np.concatenate([[1.0], np.repeat(widen, DEGREE)])
            per_mesh_point = np.concatenate([[1.0], widen])
            for point_fam, c in on_z:
                if point_fam.widened:
                    factor = per_point if c < NS else per_mesh_point
                    lbw[layout.z_index(c)] *= factor
                    ubw[layout.z_index(c)] *= factor
        lbw[si[0]] = ubw[si[0]] = z0[:5]
        lbw[ti[0]] = ubw[ti[0]] = z0[5:7]
    last_pt, last_mesh = int(bp[S]), int(bp[S]) // DEGREE
    if isinstance(end, str):
        if end == "stop":
            lbw[ti[last_mesh]], ubw[ti[last_mesh]] = MOTOR_TORQUE.nlp_bounds(
                problem, keep, torque_scale
            )
        elif end != "goal":
            raise ValueError(f"unknown end condition {end!r}")
    else:
        z1 = np.asarray(end, dtype=float)
        lbw[si[last_pt]] = ubw[si[last_pt]] = z1[:5]
        lbw[ti[last_mesh]] = ubw[ti[last_mesh]] = z1[5:7]
    fixed = duration if duration is not None else problem.duration
    if use_duration and fixed is not None:
        if not layout.shape.timed:
            raise ValueError("a fixed duration needs a layout with the 'duration' family")
        lbw[layout.e_index[-1]] = ubw[layout.e_index[-1]] = fixed

    #: per family with path rows: its rows' (lower, upper) per interval (N, rows), and
    #: whether it has them at the Radau points too (transcription's path row order)
    per_family: list[tuple[FloatArray, FloatArray, bool]] = []
    for fam in point_row_families(layout.families):
        lo_cols: list[FloatArray] = []
        hi_cols: list[FloatArray] = []
        for lo_k, hi_k in fam.path_bounds(problem, layout, keep, use_corridor=use_corridor):
            if widen is not None and fam.widened:
                # the first segment's limit rows untightened (docstring)
                lo_k, hi_k = lo_k * widen, hi_k * widen
            if tighten is not None and fam.name in tighten:
                factor = np.asarray(tighten[fam.name], dtype=float)[layout.segment_of_interval()]
                lo_k, hi_k = lo_k * factor, hi_k * factor
            lo_cols.append(lo_k)
            hi_cols.append(hi_k)
        per_family.append((np.column_stack(lo_cols), np.column_stack(hi_cols), fam.rows_at_points))
        # a family with rows at the midpoint only holds the Radau points by simple bounds
        for c, lo_c, hi_c in fam.point_bounds(problem, layout) if use_corridor else []:
            idx = si[1:, c].reshape(layout.n_intervals, DEGREE)
            assert np.all(idx >= 0)  # a corridor's layout keeps every position (Shape)
            lbw[idx] = np.maximum(lbw[idx], lo_c[:, None])
            ubw[idx] = np.minimum(ubw[idx], hi_c[:, None])
    lbg = np.zeros(layout.n_g)
    ubg = np.zeros(layout.n_g)
    if per_family:
        at_points = [(lo, hi) for lo, hi, every in per_family if every]
        lo_pt = [lo for lo, _ in at_points] * DEGREE + [lo for lo, _, _ in per_family]
        hi_pt = [hi for _, hi in at_points] * DEGREE + [hi for _, hi, _ in per_family]
        path = layout.rows("path")
        lbg[path] = np.column_stack(lo_pt)
        ubg[path] = np.column_stack(hi_pt)
    # hull rows: each column's interior control points within that column's simple bounds
    hull = layout.rows("hull")
    col = 0
    for fam in hull_families(layout.families):
        lo_h, hi_h = fam.nlp_bounds(problem, keep, torque_scale)
        factor = widen if widen is not None and fam.widened else np.ones(layout.n_intervals)
        width = fam.hull_rows()
        lbg[hull[:, col : col + width]] = (lo_h * factor)[:, None]
        ubg[hull[:, col : col + width]] = (hi_h * factor)[:, None]
        col += width
    # mesh rows: H_MIN <= h / (phi d) <= H_MAX
    mesh = layout.rows("mesh")
    lbg[mesh], ubg[mesh] = H_MIN_FRACTION, H_MAX_FRACTION
    # torque-rate rows per interval: -1 <= (dT_L, dT_R) / (R h) <= 1
    rate_rows = layout.rows("rate")
    lbg[rate_rows] = TORQUE_RATE.ROW_LOWER
    ubg[rate_rows] = TORQUE_RATE.ROW_UPPER
    return Bounds(lbw, ubw, lbg, ubg)


def _start_widening(layout: Layout, keep: float) -> FloatArray:
    """Factor on each interval's tightened limits (N,) for a moving start (see
    :func:`nlp_bounds`): 1 / keep on the first segment (the limits themselves),
    (1 + START_TOLERANCE) / keep on its first interval, 1 elsewhere."""
    out = np.where(layout.segment_of_interval() == 0, 1.0 / keep, 1.0)
    out[0] = (1.0 + START_TOLERANCE) / keep
    return out


def mesh_weight(
    problem: PlanProblem,
    tau_ref: FloatArray,
    n_intervals: int,
    *,
    minimum_time: bool = True,
    energy_ref: float = 0.0,
) -> float:
    """Weight w_mesh [s] of the convex mesh term (:mod:`planners.transcription`).

    Minimum time: with a torque-rate limit R the torque needs at least t_r = 2 T_max / R to
    swing across its range, and where t_r is comparable with the mean interval
    hbar = sum tau_ref / N the optimum has no reason to put mesh points closer than the mesh
    already has them: the full weight MESH_WEIGHT serves. Without an effective rate limit
    the optimal torques jump, and a jump can only sit in a short interval that the mesh must
    be free to make, so

        w_mesh = MESH_WEIGHT x clip(4 t_r / hbar, MESH_WEIGHT_MIN / MESH_WEIGHT, 1).

    Minimum energy (a fixed duration): the objective int (T_L^2 + T_R^2) dt / T_max^2 is
    often a fraction of the duration, and a weight of seconds would bias it by percents
    (5 % on a random 3-waypoint request), so the weight follows the objective's scale:
    w_mesh = ENERGY_MESH_SHARE x ``energy_ref``, the initial guess's value of that integral
    [s] (2-4 x the optimum's).
    """
    if not minimum_time:
        return ENERGY_MESH_SHARE * max(float(energy_ref), 1e-6)
    t_r = 2.0 * problem.limits.motor_torque / TORQUE_RATE.value(problem.limits)
    hbar = float(np.sum(tau_ref)) / max(n_intervals, 1)
    ratio = 4.0 * t_r / max(hbar, 1e-9)
    return MESH_WEIGHT * float(np.clip(ratio, MESH_WEIGHT_MIN / MESH_WEIGHT, 1.0))


def guess_energy(problem: PlanProblem, guess: PathGuess) -> float:
    """int (T_L^2 + T_R^2) dt / T_max^2 [s] of the guess (trapezoidal rule on its samples)."""
    sq = guess.T_L**2 + guess.T_R**2
    return float(np.sum(0.5 * (sq[1:] + sq[:-1]) * np.diff(guess.t))) / (
        problem.limits.motor_torque**2
    )


def rest_weights(problem: PlanProblem, layout: Layout) -> FloatArray:
    """w_rest,j [s] of each interval (N,): REST_WEIGHT where the interval ends at an interior
    stop of a forward-only plan, else 0 (the rest term of :mod:`planners.transcription`).

    Only interior stops: the robot leaves them again, so V >= 0 on both sides and a
    continuous torque make Vdot = 0 there. At the last waypoint it need only be <= 0: the
    goal's torques are zero already unless the rate limit is lifted, and then the
    minimum-time plan brakes at full torque into it (a straight 10 m line without a rate
    limit came out 0.42 % slower than its closed form with the goal weighted); a window's
    end at rest is planned again by the next window. With ``allow_reverse`` the speed may
    pass through zero at a stop, and every weight is 0."""
    out = np.zeros(layout.n_intervals)
    if problem.allow_reverse:
        return out
    ends = np.cumsum(layout.intervals) - 1
    for k in range(layout.n_segments - 1):
        if problem.waypoints[k + 1].stop:
            out[ends[k]] = REST_WEIGHT
    return out


def nlp_parameters(
    problem: PlanProblem,
    layout: Layout,
    w_time: float,
    w_energy: float,
    tau_ref: FloatArray,
    energy_ref: float = 0.0,
) -> FloatArray:
    """Parameter vector q (see :mod:`planners.transcription`) for ``problem`` on ``layout``.

    ``tau_ref`` (S,) [s] are reference segment durations (those of the initial guess) that
    scale the mesh term, ``energy_ref`` [s] the guess's torque-squared integral (see
    :func:`mesh_weight`; used when w_time = 0).
    """
    tau_ref = np.maximum(np.asarray(tau_ref, dtype=float), 1e-3)
    lim = problem.limits
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    u_scale = lim.motor_torque / 0.05
    n = layout.n_intervals
    w_mesh = mesh_weight(problem, tau_ref, n, minimum_time=w_time > 0.0, energy_ref=energy_ref)
    return np.concatenate(
        [
            problem.robot.vector(),
            [lim.motor_torque, w_time, w_energy, REG_WEIGHT, u_scale, TORQUE_RATE.value(lim)],
            [w_mesh / n],
            layout.interval_parameters(tau_ref, pts, rest_weights(problem, layout)),
        ]
    )


def initial_decision(layout: Layout, guess: PathGuess) -> FloatArray:
    """Decision vector from a guess: each segment's points at the guess's own times."""
    seg_int = layout.segment_of_interval()
    tau = np.diff(guess.waypoint_times)
    c = radau_points()
    h = tau[seg_int] * layout.nominal_fractions()
    starts = np.concatenate([[0.0], np.cumsum(h)[:-1]])
    times = np.concatenate([[0.0], (starts[:, None] + h[:, None] * c[None, 1:]).ravel()])
    return layout.pack(guess.at(times), h)

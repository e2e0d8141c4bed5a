"""Tracking errors of a run against the planned path.

The planned path is the polyline through the plan's positions p_0, ..., p_K-1 (the
trajectory samples, 10 ms apart by default, so the chord error of the polyline is
below kappa v^2 dt^2 / 8, a few micrometres). For each tracked sample p(t_i), in time order:

- projection: the nearest point q_i of the polyline among the segments in a window around
  the previous sample's projection (from ``back`` segments behind to ``ahead`` segments
  ahead), so that a path that crosses or revisits itself (a figure of eight, a closed
  square) is followed along, never jumped across; the first sample searches from segment 0;
- cross-track error e_c = n_hat . (p - q), signed, positive to the left of the plan's
  heading at q (n_hat = (-sin psi_q, cos psi_q), psi_q interpolated on the segment);
- along-track error e_a = s(q) - s_ref(t_i), the arc length of the projection minus the
  arc length the plan had reached at the same time t_i (negative: behind schedule);
- heading error e_psi = wrap(psi - psi_q).

After the end of the plan s_ref(t) = s(t_f). ``final_error`` is |p(t_end) - p_goal|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.dynamics import FloatArray
from model.kinematics import window_inconsistency
from tracking.reference import Reference


@dataclass(frozen=True)
class PathErrors:
    """Errors at the tracked samples, all (N,): cross_track, along_track [m], heading [rad];
    projection: (N,) plan time of the projection q_i [s]."""

    cross_track: FloatArray
    along_track: FloatArray
    heading: FloatArray
    projection: FloatArray


def _wrap(a: FloatArray) -> FloatArray:
    return np.asarray(np.arctan2(np.sin(a), np.cos(a)), dtype=float)


def path_errors(
    reference: Reference,
    t: FloatArray,
    states: FloatArray,
    *,
    back: int = 50,
    ahead: int = 300,
) -> PathErrors:
    """Cross-track, along-track and heading errors of ``states`` (N, 5) at times ``t`` (N,).

    See the module docstring for the definitions. ``back``/``ahead``: the search window in
    plan segments around the previous projection.
    """
    P = reference.states[:, :2]
    psi = reference.states[:, 2]
    seg = np.diff(P, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    arc = np.concatenate([[0.0], np.cumsum(seg_len)])
    n_seg = seg.shape[0]
    s_ref = np.interp(np.minimum(t, reference.duration), reference.t, arc)
    N = t.size
    ec = np.empty(N)
    ea = np.empty(N)
    eh = np.empty(N)
    proj = np.empty(N)
    j_prev = 0
    for i in range(N):
        p = states[i, :2]
        lo = max(0, j_prev - back)
        hi = min(n_seg, j_prev + ahead + 1)
        a = P[lo:hi]
        d = seg[lo:hi]
        L2 = seg_len[lo:hi] ** 2
        lam = np.where(L2 > 0, np.einsum("ij,ij->i", p - a, d) / np.maximum(L2, 1e-300), 0.0)
        lam = np.clip(lam, 0.0, 1.0)
        q = a + lam[:, None] * d
        dist2 = np.sum((p - q) ** 2, axis=1)
        m = int(np.argmin(dist2))
        j = lo + m
        lm = float(lam[m])
        j_prev = j
        qp = q[m]
        psi_q = psi[j] + lm * (psi[j + 1] - psi[j])
        n_hat = np.array([-np.sin(psi_q), np.cos(psi_q)])
        ec[i] = float(n_hat @ (p - qp))
        ea[i] = arc[j] + lm * seg_len[j] - s_ref[i]
        eh[i] = float(_wrap(np.array([states[i, 2] - psi_q]))[0])
        proj[i] = reference.t[j] + lm * (reference.t[j + 1] - reference.t[j])
    return PathErrors(cross_track=ec, along_track=ea, heading=eh, projection=proj)


def kinematic_inconsistency(reference: Reference, window: float = 0.5) -> float:
    """How far the plan's positions stray from its own kinematics within ``window`` [s], [m].

    The largest accumulated disagreement of :func:`model.kinematics.window_inconsistency`
    (positions against the integral of the plan's own V (cos psi, sin psi), trapezoidal
    rule) over any run of samples spanning ``window``. A physical robot that follows the
    plan's heading and speed cannot follow positions that disagree with them, so this bounds
    from below what any tracking controller can achieve against the plan's samples over
    that time scale.
    """
    s = reference.states
    _, d = window_inconsistency(reference.t, s[:, 0], s[:, 1], s[:, 2], s[:, 3], window)
    return float(np.max(d))

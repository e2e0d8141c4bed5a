"""A plan as a VDA 5050 (2.0) ``order`` message (docs/exports.md).

Nodes are the waypoints, in order, with even ``sequenceId`` 0, 2, 4, ...; node ``i`` has
``nodeId`` ``wp<i>`` and a ``nodePosition`` (x, y [m], ``mapId``, and ``theta`` [rad] in
[-pi, pi] where the plan's heading there is one value: a waypoint the robot drives through,
or a stop where it does not turn on the spot). Edges join consecutive nodes with odd
``sequenceId`` 1, 3, ...; edge ``i`` (``wp<i>-wp<i+1>``) carries

- ``trajectory``: the planned path on it as a cubic NURBS (:mod:`app.services.nurbs`):
  ``degree`` 3, ``knotVector`` (n + 4 knots in [0, 1]), ``controlPoints`` (x, y,
  ``weight`` 1);
- ``length``: the planned path's length [m];
- ``maxSpeed``: the largest ground speed of a driven wheel on the edge, max over the
  samples of r max(|w_L|, |w_R|) [m/s] (the standard's speed is the vehicle's fastest
  point; of the points the model knows, the outer wheel is the fastest);
- ``maxRotationSpeed``: max |omega| on the edge [rad/s];
- ``orientation`` pi (``TANGENTIAL``) where the robot drives the whole edge backwards.

Every node and edge is ``released`` (the whole plan is base, no horizon) and has no actions.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

import numpy as np

from app.schemas.export import VDA5050_VERSION, Vda5050ExportRequest
from app.services.nurbs import EdgeFit, fit_edge, travel_path
from planners import PlanProblem

if TYPE_CHECKING:
    from app.services.exports import Samples

#: positions closer than this to a waypoint are the robot at it [m]
AT_NODE = 1e-6
#: a heading that moves less than this at a stop is one value [rad]
STILL_HEADING = 1e-4
#: speeds below this are at rest (the solver's bound relaxation leaves ~1e-8 m/s) [m/s]
BACKWARDS = 1e-6


def wrap(angle: float) -> float:
    """``angle`` [rad] in [-pi, pi]."""
    out = math.remainder(angle, 2.0 * math.pi)
    return max(-math.pi, min(math.pi, out))


def _timestamp(req: Vda5050ExportRequest) -> str:
    ts = req.timestamp or datetime.now(UTC)
    if ts.tzinfo is None:
        ts = ts.replace(tzinfo=UTC)
    ts = ts.astimezone(UTC)
    return ts.strftime("%Y-%m-%dT%H:%M:%S.") + f"{ts.microsecond // 1000:03d}Z"


def _edge_slice(s: Samples, t0: float, t1: float) -> slice:
    i0 = int(np.searchsorted(s.t, t0, side="left"))
    i1 = int(np.searchsorted(s.t, t1, side="right"))
    return slice(max(0, i0 - 1), min(s.t.size, i1 + 1))


def _node_theta(s: Samples, k: int, x: float, y: float) -> float | None:
    """The plan's heading at waypoint ``k`` when it is one value there."""
    tk = float(s.waypoint_times[k])
    i = int(np.clip(np.searchsorted(s.t, tk), 0, s.t.size - 1))
    at = np.hypot(s.x - x, s.y - y) < AT_NODE
    lo = hi = i
    while lo > 0 and at[lo - 1]:
        lo -= 1
    while hi < s.t.size - 1 and at[hi + 1]:
        hi += 1
    if not at[i]:
        return wrap(float(np.interp(tk, s.t, s.heading)))
    span = s.heading[lo : hi + 1]
    if float(np.max(span) - np.min(span)) > STILL_HEADING:
        return None  # the robot turns on the spot here: arrival and departure differ
    return wrap(float(np.interp(tk, s.t, s.heading)))


def _points(s: Samples, sl: slice, t0: float, t1: float) -> tuple[np.ndarray, ...]:
    """The samples of one edge with its exact end states at t0, t1 (interpolated)."""
    keep = (s.t[sl] > t0) & (s.t[sl] < t1)
    cols = []
    for arr in (s.x, s.y, s.heading, s.v):
        ends = np.interp([t0, t1], s.t, arr)
        cols.append(np.concatenate([[ends[0]], arr[sl][keep], [ends[1]]]))
    return tuple(cols)


def export(req: Vda5050ExportRequest, problem: PlanProblem, s: Samples) -> dict[str, Any]:
    """The ``order`` message and the fit's report (``fit``, ``warnings``)."""
    wps = problem.waypoints
    r = problem.robot.wheel_radius
    nodes: list[dict[str, Any]] = []
    edges: list[dict[str, Any]] = []
    fits: list[tuple[str, EdgeFit]] = []
    warnings: list[str] = []
    for k, wp in enumerate(wps):
        pos: dict[str, Any] = {"x": float(wp.x), "y": float(wp.y), "mapId": req.map_id}
        theta = _node_theta(s, k, wp.x, wp.y)
        if theta is not None:
            pos["theta"] = theta
        nodes.append(
            {
                "nodeId": f"wp{k}",
                "sequenceId": 2 * k,
                "released": True,
                "nodePosition": pos,
                "actions": [],
            }
        )
    for k in range(len(wps) - 1):
        t0, t1 = float(s.waypoint_times[k]), float(s.waypoint_times[k + 1])
        sl = _edge_slice(s, t0, t1)
        x, y, heading, v = _points(s, sl, t0, t1)
        x[0], y[0], x[-1], y[-1] = wps[k].x, wps[k].y, wps[k + 1].x, wps[k + 1].y
        path, d0, d1 = travel_path(x, y, heading, v)
        fit = fit_edge(path, d0, d1, req.nurbs_tolerance, req.max_control_points)
        edge_id = f"wp{k}-wp{k + 1}"
        fits.append((edge_id, fit))
        inside = (s.t >= t0) & (s.t <= t1)
        wheel = r * np.maximum(np.abs(s.wheel_left[inside]), np.abs(s.wheel_right[inside]))
        edge: dict[str, Any] = {
            "edgeId": edge_id,
            "sequenceId": 2 * k + 1,
            "released": True,
            "startNodeId": f"wp{k}",
            "endNodeId": f"wp{k + 1}",
            "maxSpeed": float(np.max(wheel, initial=0.0)),
            "maxRotationSpeed": float(np.max(np.abs(s.omega[inside]), initial=0.0)),
            "length": fit.length,
            "trajectory": {
                "degree": 3,
                "knotVector": [float(u) for u in fit.knots],
                "controlPoints": [
                    {"x": float(px), "y": float(py), "weight": 1.0} for px, py in fit.control_points
                ],
            },
            "actions": [],
        }
        moving = np.abs(v) > BACKWARDS
        if np.any(moving) and np.all(v[moving] < 0.0):
            edge["orientation"] = math.pi
            edge["orientationType"] = "TANGENTIAL"
        elif np.any(v[moving] < -BACKWARDS):
            warnings.append(
                f"edge {edge_id}: the robot drives it partly backwards; the NURBS follows the "
                "path, its orientation is not stated"
            )
        if not fit.within_tolerance:
            warnings.append(
                f"edge {edge_id}: {fit.control_points.shape[0]} control points (the limit) "
                f"reach {1e3 * fit.deviation:.3g} mm, not the asked "
                f"{1e3 * fit.tolerance:.3g} mm"
            )
        edges.append(edge)
    order = {
        "headerId": req.header_id,
        "timestamp": _timestamp(req),
        "version": VDA5050_VERSION,
        "manufacturer": req.manufacturer,
        "serialNumber": req.serial_number,
        "orderId": req.order_id,
        "orderUpdateId": req.order_update_id,
        "nodes": nodes,
        "edges": edges,
    }
    worst = max((f.deviation for _, f in fits), default=0.0)
    return {
        "order": order,
        "fit": {
            "tolerance": req.nurbs_tolerance,
            "max_deviation": worst,
            "within_tolerance": all(f.within_tolerance for _, f in fits),
            "edges": [
                {
                    "edge_id": eid,
                    "control_points": int(f.control_points.shape[0]),
                    "deviation": f.deviation,
                    "within_tolerance": f.within_tolerance,
                    "length": f.length,
                }
                for eid, f in fits
            ],
        },
        "warnings": warnings,
    }

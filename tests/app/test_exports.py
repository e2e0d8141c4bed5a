"""Exports of a plan (docs/exports.md), checked against the standards' own artefacts:

- every VDA 5050 order is validated by the 2.0 order validator that the npm package
  ``vda-5050-lib`` ships (generated from the standard's JSON schema), run with Node.js;
- every edge's NURBS is evaluated by an independent NURBS library (``geomdl``): it starts
  and ends at its nodes, stays within the tolerance of the planned path (the plan's samples
  joined by straight lines) over its whole length, and its end tangents follow the plan's
  direction of travel within 1 degree; on every suite scenario;
- the ROS 2 messages build the message types of ``rosbags``' ROS 2 type store, survive CDR
  serialisation unchanged, and the path's poses are the plan's samples exactly;
- bad inputs are 422 naming the field.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from functools import cache
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from geomdl import NURBS

from app.schemas.export import Ros2ExportRequest, Vda5050ExportRequest
from app.schemas.plan import PlanResponse
from app.services.exports import Samples, build_export_task, run_export
from app.workers.protocol import WorkerConfig
from tests.app.conftest import SCENARIOS, report, scenario

NODE_DIR = Path(__file__).parent / "vda5050"
SUITE = sorted(p.stem for p in SCENARIOS.glob("*.json"))
IDS = {"order_id": "order-1", "order_update_id": 0, "map_id": "hall-1"}
TOLERANCE = 0.005


def _body(name: str) -> dict[str, Any]:
    req = scenario(name)
    req.pop("currents", None)
    req.pop("gains", None)
    return req


@cache
def _vda(name: str, max_control_points: int = 100) -> dict[str, Any]:
    req = Vda5050ExportRequest.model_validate(
        {**_body(name), **IDS, "include_plan": True, "max_control_points": max_control_points}
    )
    out, _ = run_export(build_export_task(req, 10_000, 200_000), 60.0, WorkerConfig())
    return out


@cache
def _ros(name: str) -> dict[str, Any]:
    req = Ros2ExportRequest.model_validate(
        {**_body(name), "include_plan": True, "start_time": {"sec": 1700000000, "nanosec": 5}}
    )
    out, _ = run_export(build_export_task(req, 10_000, 200_000), 60.0, WorkerConfig())
    return out


def _validate_orders(orders: list[dict[str, Any]]) -> list[dict[str, Any]]:
    if shutil.which("node") is None or not (NODE_DIR / "node_modules").is_dir():
        pytest.fail("Node.js and tests/app/vda5050/node_modules are needed (make test installs)")
    run = subprocess.run(
        ["node", str(NODE_DIR / "validate.js")],
        input=json.dumps(orders),
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    result: list[dict[str, Any]] = json.loads(run.stdout)
    return result


# --- geometry of the checks (plain NumPy, no code of the service) -------------------------


def _to_segments(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Exact distance of each point (k, 2) to the polyline (m, 2), over all its segments."""
    a, b = line[:-1], line[1:]
    ab = b - a
    den = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
    out = np.empty(points.shape[0])
    for i in range(0, points.shape[0], 512):
        p = points[i : i + 512, None, :]
        w = np.clip(np.sum((p - a) * ab, axis=2) / den, 0.0, 1.0)
        d = np.linalg.norm(p - (a + w[..., None] * ab), axis=2)
        out[i : i + 512] = d.min(axis=1)
    return out


def _edge_samples(plan: PlanResponse, k: int) -> dict[str, np.ndarray]:
    """The plan's samples on edge k with its exact end states interpolated at the waypoint
    times."""
    tr = plan.trajectory
    t = np.asarray(tr.t)
    t0, t1 = plan.waypoint_times[k], plan.waypoint_times[k + 1]
    inner = (t > t0) & (t < t1)
    out = {}
    for name in ("x", "y", "heading", "v"):
        col = np.asarray(getattr(tr, name))
        ends = np.interp([t0, t1], t, col)
        out[name] = np.concatenate([[ends[0]], col[inner], [ends[1]]])
    return out


def _travel_directions(e: dict[str, np.ndarray]) -> tuple[float, float]:
    """The plan's direction of travel where it leaves the start node and reaches the end
    node: the heading where translation starts / ends (plus pi driving backwards)."""
    pts = np.column_stack([e["x"], e["y"]])
    off0 = np.linalg.norm(pts - pts[0], axis=1) > 1e-7
    off1 = np.linalg.norm(pts - pts[-1], axis=1) > 1e-7
    i0 = int(np.argmax(off0)) - 1
    i1 = len(pts) - int(np.argmax(off1[::-1]))
    back0 = e["v"][i0 + 1] < 0
    back1 = e["v"][i1 - 1] < 0
    return float(e["heading"][i0] + np.pi * back0), float(e["heading"][i1] + np.pi * back1)


def _angle_between(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 2 * math.pi))


def _curve(edge: dict[str, Any]) -> NURBS.Curve:
    tr = edge["trajectory"]
    c = NURBS.Curve()
    c.degree = tr["degree"]
    c.ctrlpts = [[p["x"], p["y"]] for p in tr["controlPoints"]]
    c.weights = [p["weight"] for p in tr["controlPoints"]]
    c.knotvector = tr["knotVector"]
    return c


def _check_edges(out: dict[str, Any], tolerance: float) -> tuple[float, float, int]:
    """Every edge's NURBS against the plan: (largest deviation [m], largest end-tangent
    error [deg], control points in all); asserts the ends at the nodes."""
    order, plan = out["order"], PlanResponse.model_validate(out["plan_full"])
    nodes = {n["nodeId"]: n["nodePosition"] for n in order["nodes"]}
    worst_dev, worst_tan, cps = 0.0, 0.0, 0
    for k, edge in enumerate(order["edges"]):
        curve = _curve(edge)
        cps += len(edge["trajectory"]["controlPoints"])
        e = _edge_samples(plan, k)
        path = np.column_stack([e["x"], e["y"]])
        length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
        # geomdl evaluates the curve at its own parameters, every tolerance / 10 or finer
        curve.sample_size = int(max(200, 10 * length / tolerance))
        pts = np.asarray(curve.evalpts)
        start, end = nodes[edge["startNodeId"]], nodes[edge["endNodeId"]]
        first, last = curve.evaluate_single(0.0), curve.evaluate_single(1.0)
        assert np.allclose(first, [start["x"], start["y"]], atol=1e-9, rtol=0)
        assert np.allclose(last, [end["x"], end["y"]], atol=1e-9, rtol=0)
        assert abs(length - edge["length"]) <= 1e-4  # [m]: the ends at the nodes or interpolated
        dev = max(float(_to_segments(pts, path).max()), float(_to_segments(path, pts).max()))
        worst_dev = max(worst_dev, dev)
        # the reported deviation is not below what the independent evaluation finds
        reported = out["fit"]["edges"][k]["deviation"]
        assert dev <= reported * 1.02 + 1e-6, (edge["edgeId"], dev, reported)
        d0, d1 = _travel_directions(e)
        for u, want in ((0.0, d0), (1.0, d1)):
            tangent = np.asarray(curve.derivatives(u, order=1)[1])
            err = _angle_between(math.atan2(tangent[1], tangent[0]), want)
            worst_tan = max(worst_tan, math.degrees(err))
    return worst_dev, worst_tan, cps


@pytest.mark.parametrize("name", SUITE)
def test_vda5050_order_edges_follow_the_plan(name: str) -> None:
    out = _vda(name)
    order = out["order"]
    n = len(scenario(name)["waypoints"])
    assert [x["sequenceId"] for x in order["nodes"]] == list(range(0, 2 * n, 2))
    assert [x["sequenceId"] for x in order["edges"]] == list(range(1, 2 * n - 2, 2))
    assert all(x["released"] for x in order["nodes"] + order["edges"])
    dev, tan, cps = _check_edges(out, TOLERANCE)
    assert out["fit"]["within_tolerance"], out["fit"]
    assert dev <= TOLERANCE, dev
    assert tan <= 1.0, tan
    plan = PlanResponse.model_validate(out["plan_full"])
    tr = plan.trajectory
    for k, edge in enumerate(order["edges"]):  # maxSpeed and maxRotationSpeed bound the plan
        t0, t1 = plan.waypoint_times[k], plan.waypoint_times[k + 1]
        on = (np.asarray(tr.t) >= t0) & (np.asarray(tr.t) <= t1)
        assert np.max(np.abs(np.asarray(tr.v)[on])) <= edge["maxSpeed"] + 1e-9
        assert np.max(np.abs(np.asarray(tr.omega)[on])) <= edge["maxRotationSpeed"] + 1e-12
    for node, wp in zip(order["nodes"], scenario(name)["waypoints"], strict=True):
        pos = node["nodePosition"]
        assert (pos["x"], pos["y"], pos["mapId"]) == (wp["x"], wp["y"], IDS["map_id"])
        if wp.get("heading") is not None:
            assert _angle_between(pos["theta"], wp["heading"]) < 1e-6
        if "theta" in pos:
            assert -math.pi <= pos["theta"] <= math.pi
    report(
        f"VDA 5050 {name}: {len(order['edges'])} edges, {cps} control points, NURBS within "
        f"{1e3 * dev:.2f} mm of the plan (geomdl; tolerance {1e3 * TOLERANCE:.0f} mm), end "
        f"tangents within {tan:.3f} deg"
    )


def test_vda5050_orders_pass_the_standards_validator() -> None:
    orders = [_vda(name)["order"] for name in SUITE]
    results = _validate_orders(orders)
    assert all(r["valid"] for r in results), [r["errors"] for r in results]
    # the validator can fail: orders broken in the ways an exporter could break them
    broken = json.loads(json.dumps(orders[0]))
    del broken["nodes"][0]["nodePosition"]["mapId"]
    wrong_type = json.loads(json.dumps(orders[0]))
    wrong_type["edges"][0]["trajectory"]["knotVector"] = "0 0 0 0 1 1 1 1"
    no_ids = {k: v for k, v in orders[0].items() if k != "orderUpdateId"}
    assert [r["valid"] for r in _validate_orders([broken, wrong_type, no_ids])] == [False] * 3


def test_vda5050_fewer_control_points_report_the_tolerance_reached() -> None:
    out = _vda("square-4m", 4)
    assert all(len(e["trajectory"]["controlPoints"]) <= 4 for e in out["order"]["edges"])
    assert not out["fit"]["within_tolerance"]
    assert out["fit"]["max_deviation"] > TOLERANCE
    assert any("control points (the limit)" in w for w in out["warnings"])
    dev, _, _ = _check_edges(out, TOLERANCE)  # the reported figure is the achieved one
    assert dev <= out["fit"]["max_deviation"] * 1.02 + 1e-6
    assert _validate_orders([out["order"]])[0]["valid"]


# --- ROS 2 ---------------------------------------------------------------------------------


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _to_msg(ts: Any, typename: str, data: dict[str, Any]) -> Any:
    """The rosbags message of ``typename`` from its JSON form, field by field of the .msg
    definition (a field missing or extra is an error)."""
    from rosbags.typesys.store import Nodetype

    fields = ts.fielddefs[typename][1]
    assert set(data) == {name for name, _ in fields}, (typename, sorted(data))
    values = {}
    for name, (kind, spec) in fields:
        value = data[name]
        if kind == Nodetype.NAME:
            values[name] = _to_msg(ts, spec, value)
        elif kind == Nodetype.BASE:
            values[name] = value
        elif kind == Nodetype.SEQUENCE:
            (sub_kind, sub), _ = spec
            if sub_kind == Nodetype.NAME:
                values[name] = [_to_msg(ts, sub, v) for v in value]
            elif sub[0] == "string":
                values[name] = list(value)
            else:
                values[name] = np.asarray(value, dtype=sub[0])
        else:  # pragma: no cover - Path and JointTrajectory use no arrays of fixed size
            raise AssertionError(f"{typename}.{name}: {kind}")
    return ts.types[typename](**values)


def _to_json(msg: Any) -> Any:
    if hasattr(msg, "__dataclass_fields__"):
        return {
            k: _to_json(getattr(msg, k)) for k in msg.__dataclass_fields__ if k != "__msgtype__"
        }
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, list):
        return [_to_json(v) for v in msg]
    return msg


@pytest.mark.parametrize("name", ["square-4m", "stop-and-go", "docking"])
def test_ros2_messages_are_real_messages_of_the_plan(name: str) -> None:
    out = _ros(name)
    ts = _typestore()
    for key, typename in (
        ("path", "nav_msgs/msg/Path"),
        ("joint_trajectory", "trajectory_msgs/msg/JointTrajectory"),
    ):
        msg = _to_msg(ts, typename, out[key])
        raw = ts.serialize_cdr(msg, typename)
        back = ts.deserialize_cdr(raw, typename)
        assert _to_json(back) == out[key], key  # CDR and back, unchanged
    plan = PlanResponse.model_validate(out["plan_full"])
    tr = plan.trajectory
    poses = out["path"]["poses"]
    points = out["joint_trajectory"]["points"]
    assert len(poses) == len(points) == len(tr.t)
    start_ns = 1700000000 * 10**9 + 5
    for k, (pose, point) in enumerate(zip(poses, points, strict=True)):
        p, q = pose["pose"]["position"], pose["pose"]["orientation"]
        assert (p["x"], p["y"], p["z"]) == (tr.x[k], tr.y[k], 0.0)
        yaw = 2.0 * math.atan2(q["z"], q["w"])
        assert _angle_between(yaw, tr.heading[k]) < 1e-12
        assert abs(q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 - 1.0) < 1e-12
        stamp = pose["header"]["stamp"]["sec"] * 10**9 + pose["header"]["stamp"]["nanosec"]
        rel = point["time_from_start"]["sec"] * 10**9 + point["time_from_start"]["nanosec"]
        assert stamp == start_ns + round(tr.t[k] * 1e9) == start_ns + rel
        assert point["velocities"] == [tr.wheel_speed_left[k], tr.wheel_speed_right[k]]
    # efforts are the torque references, linear between their own times
    tq = plan.torques
    eff = np.asarray([pt["effort"] for pt in points])
    assert np.allclose(eff[:, 0], np.interp(tr.t, tq.t, tq.left), atol=1e-12)
    assert np.allclose(eff[:, 1], np.interp(tr.t, tq.t, tq.right), atol=1e-12)
    # kinematics: v = r (w_L + w_R) / 2, so the wheel angles at the end give the distance
    from model.params import default_robot

    r = default_robot().wheel_radius if "robot" not in scenario(name) else None
    if r is not None and not scenario(name).get("allow_reverse"):
        pos = np.asarray([pt["positions"] for pt in points])
        travelled = r * 0.5 * (pos[-1, 0] + pos[-1, 1])
        length = float(np.sum(np.hypot(np.diff(tr.x), np.diff(tr.y))))
        assert abs(travelled - length) <= 2e-3 * length, (travelled, length)
    report(
        f"ROS 2 {name}: Path of {len(poses)} poses and JointTrajectory of {len(points)} points "
        "built as rosbags' nav_msgs/msg/Path and trajectory_msgs/msg/JointTrajectory, CDR "
        "round trip unchanged"
    )


def test_samples_of_a_plan_are_read_as_the_plan_gives_them() -> None:
    out = _ros("square-4m")
    s = Samples.of(out["plan_full"])
    assert s.t.size == len(out["plan_full"]["trajectory"]["t"])
    assert s.waypoint_times.size == len(scenario("square-4m")["waypoints"])


# --- over HTTP ------------------------------------------------------------------------------


def test_http_exports(client: httpx.Client) -> None:
    body = {**_body("square-4m"), **IDS, "timestamp": "2026-12-17T09:30:00Z"}
    r = client.post("/v1/plan/export/vda5050", json=body)
    assert r.status_code == 200, r.text
    data = r.json()
    assert data["order"]["timestamp"] == "2026-12-17T09:30:00.000Z"
    assert data["plan"]["status"] in ("optimal", "acceptable") and data["plan_full"] is None
    assert _validate_orders([data["order"]])[0]["valid"]
    assert data["fit"]["within_tolerance"]
    r = client.post("/v1/plan/export/ros2", json={**_body("square-4m"), "frame_id": "odom"})
    assert r.status_code == 200, r.text
    data = r.json()
    assert data["path"]["header"]["frame_id"] == "odom"
    assert data["joint_trajectory"]["joint_names"] == ["left_wheel_joint", "right_wheel_joint"]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"nurbs_tolerance": 0}, "nurbs_tolerance"),
        ({"nurbs_tolerance": -0.001}, "nurbs_tolerance"),
        ({"max_control_points": 3}, "max_control_points"),
        ({"order_id": None}, "order_id"),
        ({"order_update_id": None}, "order_update_id"),
        ({"map_id": None}, "map_id"),
        ({"order_id": ""}, "order_id"),
        ({"currents": True}, "currents"),
        ({"timestamp": "yesterday"}, "timestamp"),
    ],
)
def test_http_vda5050_bad_inputs_name_the_field(
    client: httpx.Client, change: dict[str, Any], field: str
) -> None:
    body = {**_body("square-4m"), **IDS}
    for key, value in change.items():
        if value is None:
            body.pop(key)
        else:
            body[key] = value
    r = client.post("/v1/plan/export/vda5050", json=body)
    assert r.status_code == 422, r.text
    p = r.json()
    assert p["code"] == "validation_error"
    assert field in {e["field"] for e in p["errors"]}, p


def test_http_ros2_bad_inputs_name_the_field(client: httpx.Client) -> None:
    for change, field in (
        ({"start_time": {"sec": -1}}, "start_time.sec"),
        ({"start_time": {"nanosec": 10**9}}, "start_time.nanosec"),
        ({"joint_names": ["only_one"]}, "joint_names"),
        ({"frame_id": ""}, "frame_id"),
    ):
        r = client.post("/v1/plan/export/ros2", json={**_body("square-4m"), **change})
        assert r.status_code == 422, r.text
        assert field in {e["field"] for e in r.json()["errors"]}, r.text

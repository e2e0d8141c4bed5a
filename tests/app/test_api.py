"""The endpoints on a live server (uvicorn on loopback with its worker pool)."""

from __future__ import annotations

import concurrent.futures as cf
import json
import statistics
import time
from typing import Any

import httpx
import numpy as np
import pytest

from app.schemas.common import Problem
from app.schemas.inverse import InverseResponse
from app.schemas.plan import PlanResponse
from app.schemas.robot import RobotInfo
from app.schemas.simulate import SimulateResponse
from tests.app.conftest import LiveServer, report, scenario

PROBLEM = "application/problem+json"


def problem(r: httpx.Response, status: int, code: str) -> Problem:
    assert r.status_code == status, r.text
    assert r.headers["content-type"] == PROBLEM
    p = Problem.model_validate(r.json())
    assert p.status == status and p.code == code
    assert p.type.endswith(code) and p.title and p.detail
    assert "Traceback" not in r.text
    assert p.request_id == r.headers["x-request-id"]
    return p


@pytest.fixture(scope="module")
def square(server: LiveServer) -> dict[str, Any]:
    r = httpx.post(f"{server.url}/v1/plan", json=scenario("square-4m"), timeout=120)
    assert r.status_code == 200, r.text
    out: dict[str, Any] = r.json()
    return out


def test_plan_square_returns_a_drivable_plan_with_currents(square: dict[str, Any]) -> None:
    plan = PlanResponse.model_validate(square)
    assert plan.status in ("optimal", "acceptable")
    traj, tq = plan.trajectory, plan.torques
    n = len(traj.t)
    assert n == len(tq.t) == len(tq.left) == len(traj.x) == len(traj.omega)
    assert traj.t[0] == 0.0 and traj.t[-1] == pytest.approx(plan.duration)
    assert len(plan.waypoint_times) == 5
    assert max(map(abs, tq.left + tq.right)) <= 0.6 * (1 + 1e-3)
    assert max(plan.verification.limit_ratios.values()) <= 1 + 1e-3
    assert plan.verification.resim_final_error < 0.05
    cur = plan.currents
    assert cur is not None and cur.phases == 4
    assert len(cur.left) == len(cur.right) == 4
    assert all(len(c) == len(cur.t) for c in cur.left + cur.right)
    assert cur.output_period == pytest.approx(0.01)
    assert all(p > 0 for p in cur.peak.left + cur.peak.right)
    assert cur.energy.copper.left > 0
    assert plan.solver.time_limit == 30.0


def test_plan_alias_and_currents_off(client: httpx.Client) -> None:
    body = {**scenario("straight-10m"), "currents": False}
    a = client.post("/plan", json=body)
    b = client.post("/v1/plan", json=body)
    assert a.status_code == b.status_code == 200
    assert a.json()["currents"] is None
    assert a.json()["duration"] == pytest.approx(b.json()["duration"], rel=1e-6)
    assert "solver;dur=" in a.headers["server-timing"]


def test_currents_options_and_size_cap(client: httpx.Client) -> None:
    body = {
        **scenario("straight-10m"),
        "currents": {"output_period": 0.001, "max_buckets": 500, "envelope": True},
    }
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 200, r.text
    plan = PlanResponse.model_validate(r.json())
    cur = plan.currents
    assert cur is not None and len(cur.t) <= 501
    assert cur.output_period > 0.001
    assert any("lengthened" in w for w in plan.warnings)
    assert cur.current_max is not None and cur.torque_mean is not None
    for lo, hi in zip(cur.current_min.left[0], cur.current_max.left[0], strict=True):  # type: ignore[union-attr]
        assert lo <= hi


def test_validation_errors_list_the_fields(client: httpx.Client) -> None:
    body = scenario("square-4m")
    body["limits"]["motor_torque"] = -1
    body["waypoints"][2]["headng"] = 1.0
    p = problem(client.post("/v1/plan", json=body), 422, "validation_error")
    fields = {e.field for e in p.errors or []}
    assert fields == {"limits.motor_torque", "waypoints.2.headng"}
    types = {e.type for e in p.errors or []}
    assert types == {"greater_than_equal", "extra_forbidden"}


def test_nan_infinity_and_bad_json_are_rejected(client: httpx.Client) -> None:
    text = json.dumps(scenario("square-4m")).replace('"speed": 1.5', '"speed": NaN')
    assert "NaN" in text
    headers = {"content-type": "application/json"}
    p = problem(client.post("/v1/plan", content=text, headers=headers), 422, "validation_error")
    assert [e.field for e in p.errors or []] == ["limits.speed"]
    text = text.replace("NaN", "Infinity")
    problem(client.post("/v1/plan", content=text, headers=headers), 422, "validation_error")
    problem(client.post("/v1/plan", content=b"{oops", headers=headers), 422, "validation_error")


def test_cross_field_errors_of_the_planner_are_validation_errors(client: httpx.Client) -> None:
    body = scenario("square-4m")
    body["waypoints"][1] = {"x": 0.001, "y": 0.0}
    p = problem(client.post("/v1/plan", json=body), 422, "validation_error")
    assert "closer than" in (p.errors or [])[0].message
    assert [e.field for e in p.errors or []] == ["waypoints.1"]  # the one too close
    body = {**scenario("square-4m"), "robot": {"gear_ratio": 0}}
    p = problem(client.post("/v1/plan", json=body), 422, "validation_error")
    assert [e.field for e in p.errors or []] == ["robot.gear_ratio"]


def test_too_many_waypoints_and_too_big_bodies_are_413(client: httpx.Client) -> None:
    body = scenario("square-4m")
    body["waypoints"] = [{"x": float(i), "y": 0.0} for i in range(201)]
    p = problem(client.post("/v1/plan", json=body), 413, "too_large")
    assert p.limit == 200 and (p.errors or [])[0].field == "waypoints"
    big = b'{"waypoints": [' + b" " * (5 * 1024 * 1024) + b"]}"
    p = problem(
        client.post("/v1/plan", content=big, headers={"content-type": "application/json"}),
        413,
        "too_large",
    )
    assert p.limit == 4 * 1024 * 1024


def test_infeasible_request_is_diagnosed(client: httpx.Client) -> None:
    body = {**scenario("straight-10m"), "objective": "energy", "duration": 1.0}
    p = problem(client.post("/v1/plan", json=body), 422, "infeasible")
    assert p.solver_status == "infeasible"
    assert p.diagnosis is not None and "duration" in p.diagnosis.culprits
    assert "minimum time" in p.diagnosis.suggestions["duration"]


def test_time_limit_is_an_answer(client: httpx.Client) -> None:
    """A time limit too short to optimise gets a drivable, verified plan (stop-and-turn from
    where the optimisation stopped), status acceptable, with the cut named."""
    body = {**scenario("long-route-30"), "time_limit": 0.05, "currents": False}
    t0 = time.perf_counter()
    r = client.post("/v1/plan", json=body)
    wall = time.perf_counter() - t0
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["status"] == "acceptable"
    assert "time limit of 0.05 s cut the optimisation short" in plan["message"]
    assert "may still improve by at least" in plan["message"]
    ver = plan["verification"]
    assert max(ver["limit_ratios"].values()) <= 1.001
    assert ver["resim_max_waypoint_error"] < 0.01
    assert plan["solver"]["time_limit"] == pytest.approx(0.05)
    assert wall < 10.0  # the answer comes at once, not after an optimisation


def test_time_limit_is_capped_by_the_server(client: httpx.Client) -> None:
    body = {**scenario("docking"), "time_limit": 3000, "currents": False}
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 200, r.text
    assert r.json()["solver"]["time_limit"] == 60.0


def test_request_id_is_honoured_echoed_and_logged(server: LiveServer, client: httpx.Client) -> None:
    r = client.get("/healthz", headers={"X-Request-ID": "fleet-42.a"})
    assert r.headers["x-request-id"] == "fleet-42.a"
    r = client.get("/healthz", headers={"X-Request-ID": "bad id with spaces"})
    assert (
        r.headers["x-request-id"] != "bad id with spaces" and len(r.headers["x-request-id"]) == 32
    )
    body = {**scenario("straight-10m"), "currents": False}
    r = client.post("/v1/plan", json=body, headers={"X-Request-ID": "trace-plan-7"})
    assert r.headers["x-request-id"] == "trace-plan-7"
    time.sleep(0.2)
    lines = [json.loads(x) for x in server.log().splitlines() if x.startswith("{")]
    access = [x for x in lines if x.get("request_id") == "trace-plan-7" and x["msg"] == "request"]
    assert access and access[0]["route"] == "/v1/plan" and access[0]["status"] == 200


def test_simulate_reproduces_the_plan(client: httpx.Client, square: dict[str, Any]) -> None:
    tq = square["torques"]
    body = {
        "torques": {"t": tq["t"], "left": tq["left"], "right": tq["right"]},
        "t_out": square["waypoint_times"],
        "currents": {"output_period": 0.05},
    }
    r = client.post("/v1/simulate", json=body)
    assert r.status_code == 200, r.text
    sim = SimulateResponse.model_validate(r.json())
    assert len(sim.t) == 5
    end = np.hypot(sim.x[-1], sim.y[-1])  # the square closes at the origin
    assert end < 0.05
    assert sim.currents is not None and sim.currents.phases == 4
    bad = {"torques": {"t": [0.0, 1.0], "left": [0.0, 0.0], "right": [0.0]}}
    problem(client.post("/v1/simulate", json=bad), 422, "validation_error")
    bad = {"torques": {"t": [0.0, 1.0], "left": [0.0, 0.0], "right": [0.0, 0.0]}, "t_out": [2.0]}
    problem(client.post("/v1/simulate", json=bad), 422, "validation_error")


def test_inverse_dynamics_recovers_torques_and_finds_exceedances(client: httpx.Client) -> None:
    # a straight run: x, y samples determine the heading everywhere (no turn in place)
    plan = client.post("/v1/plan", json={**scenario("straight-10m"), "currents": False}).json()
    traj, tq = plan["trajectory"], plan["torques"]
    body = {"t": traj["t"], "x": traj["x"], "y": traj["y"], "limits": {"motor_torque": 0.3}}
    r = client.post("/v1/inverse-dynamics", json=body)
    assert r.status_code == 200, r.text
    inv = InverseResponse.model_validate(r.json())
    assert len(inv.torque_left) == len(traj["t"])
    err = np.abs(np.array(inv.torque_left) - np.array(tq["left"]))
    assert np.median(err) < 0.02
    assert not inv.within_limits
    (ex,) = inv.exceeded
    assert ex.limit == "motor_torque" and ex.max_ratio > 1.0 and ex.intervals
    body["limits"] = {"motor_torque": 10.0, "speed": 10.0}
    again = client.post("/v1/inverse-dynamics", json=body).json()
    assert again["within_limits"] and set(again["limit_ratios"]) == {"motor_torque", "speed"}


def test_robot_profile_has_units_and_descriptions(client: httpx.Client) -> None:
    info = RobotInfo.model_validate(client.get("/v1/robot").json())
    params = info.robot.parameters
    assert params["platform_mass"].unit == "kg" and params["platform_mass"].value == 40.0
    assert params["gear_ratio"].unit == "-"
    assert "platform" in params["platform_mass"].description
    assert info.motor is not None
    assert info.motor.parameters["bus_voltage"].unit == "V"
    assert info.motor.parameters["magnetics.kind"].value == "saturating"


def test_unknown_path_and_method_are_problems(client: httpx.Client) -> None:
    problem(client.get("/v2/plan"), 404, "not_found")
    problem(client.get("/v1/plan"), 405, "method_not_allowed")


def test_metrics_expose_routes_solver_and_pool(client: httpx.Client) -> None:
    client.get("/v2/nothing-here")
    text = client.get("/metrics").text
    assert 'srm_http_requests_total{method="POST",route="/v1/plan",status="200"}' in text
    assert 'route="unmatched"' in text and "/v2/nothing-here" not in text
    assert "srm_http_request_duration_seconds_bucket" in text
    assert 'srm_solve_seconds_bucket{kind="plan"' in text
    assert 'srm_solver_status_total{status="optimal"}' in text
    for gauge in ("srm_pool_busy", "srm_pool_queue_depth", "srm_pool_workers 2.0"):
        assert gauge in text


def _sleep(url: str, seconds: float) -> httpx.Response:
    return httpx.post(f"{url}/_test/sleep", params={"seconds": seconds}, timeout=60)


def test_healthz_is_fast_and_overload_is_503_while_every_worker_is_busy(
    server: LiveServer, client: httpx.Client
) -> None:
    with cf.ThreadPoolExecutor(4) as ex:
        held = [ex.submit(_sleep, server.url, 4.0) for _ in range(4)]  # 2 workers + queue of 2
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            ready = client.get("/readyz").json()
            if ready["busy"] == 2 and ready["queued"] == 2:
                break
            time.sleep(0.05)
        assert ready["busy"] == 2 and ready["queued"] == 2
        times = []
        for _ in range(20):
            t0 = time.perf_counter()
            assert client.get("/healthz").status_code == 200
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        r = client.post("/v1/plan", json=scenario("square-4m"))
        refused_in = time.perf_counter() - t0
        p = problem(r, 503, "overloaded")
        assert r.headers["retry-after"] == "1" and p.retry_after == 1
        assert [f.result().status_code for f in held] == [200] * 4
    report(
        f"healthz while all workers busy: median {1e3 * statistics.median(times):.2f} ms, "
        f"max {1e3 * max(times):.2f} ms; 503 in {1e3 * refused_in:.1f} ms"
    )
    assert statistics.median(times) < 0.05 and max(times) < 0.25
    assert refused_in < 0.25


@pytest.mark.parametrize("how", ["segfault", "kill"])
def test_crashed_worker_answers_500_and_is_replaced(
    how: str, server: LiveServer, client: httpx.Client
) -> None:
    before = set(server.worker_pids())
    p = problem(client.post("/_test/crash", params={"how": how}), 500, "internal")
    assert "replaced" in p.detail
    body = {**scenario("straight-10m"), "currents": False}
    deadline = time.monotonic() + 60
    while client.get("/readyz").json()["workers_ready"] < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    for _ in range(2):
        assert client.post("/v1/plan", json=body).status_code == 200
    after = set(server.worker_pids())
    assert len(after) == 2 and len(after - before) == 1
    assert "srm_pool_worker_crashes_total" in client.get("/metrics").text

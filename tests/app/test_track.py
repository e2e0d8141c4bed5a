"""``POST /v1/track`` on the live server: the wrong-model plant (+20 % mass, +20 % inertia,
-3 % wheel radius), a plan sent back, and the validation of the request."""

from __future__ import annotations

from typing import Any

import httpx
import pytest

from app.core.errors import ProblemError
from app.schemas.common import Problem
from app.schemas.track import TrackRequest, TrackResponse
from app.services.track import build_track_task, run_track
from app.workers.protocol import WorkerConfig
from tests.app.conftest import report, scenario

PROBLEM = "application/problem+json"
WRONG_MODEL = {
    "platform_mass_scale": 1.2,
    "platform_inertia_scale": 1.2,
    "wheel_radius_scale": 0.97,
}


def _problem(r: httpx.Response, status: int, code: str) -> Problem:
    assert r.status_code == status, r.text
    assert r.headers["content-type"] == PROBLEM
    p = Problem.model_validate(r.json())
    assert p.code == code and "Traceback" not in r.text
    return p


def test_track_plan_request_on_the_wrong_model(client: httpx.Client) -> None:
    body = {
        "plan_request": {**scenario("square-4m"), "currents": False},
        "plant": WRONG_MODEL,
        "gains": True,
    }
    r = client.post("/v1/track", json=body)
    assert r.status_code == 200, r.text
    out = TrackResponse.model_validate(r.json())
    cl, ol = out.closed_loop, out.open_loop
    report(
        f"POST /v1/track square-4m, wrong model: open loop final {ol.final_error:.3f} m, closed "
        f"loop final {cl.final_error * 1e3:.3f} mm, max cross-track "
        f"{cl.max_cross_track_error * 1e3:.2f} mm"
    )
    assert ol.final_error > 0.1
    assert cl.final_error <= 0.02 and cl.max_cross_track_error <= 0.05
    assert cl.max_torque <= out.torque_limit * (1 + 1e-9)
    assert max(map(abs, cl.torque.left + cl.torque.right)) <= out.torque_limit * (1 + 1e-9)
    n = len(cl.t)
    assert n == len(cl.x) == len(cl.cross_track_error) == len(cl.torque.left) == len(cl.speed_scale)
    assert cl.arrival_time is not None and cl.arrival_time > out.plan_duration
    assert out.plant["platform_mass"] == pytest.approx(48.0)
    g = out.gains
    assert g is not None and g.state_names[:2] == ["e_a", "e_c"]
    assert len(g.left) == len(g.right) == 7 and all(len(c) == len(g.t) for c in g.left)
    assert g.holding_left[1] == 0.0 and g.period == pytest.approx(0.01)
    assert "worker;dur=" in r.headers["server-timing"]


def test_track_a_plan_response_sent_back(client: httpx.Client) -> None:
    r = client.post("/v1/plan", json={**scenario("straight-10m"), "currents": False})
    assert r.status_code == 200, r.text
    plan: dict[str, Any] = r.json()
    body = {"plan": plan, "motor_torque": 0.6, "plant": {"rolling_resistance": 0.03}}
    r = client.post("/v1/track", json=body)
    assert r.status_code == 200, r.text
    out = TrackResponse.model_validate(r.json())
    assert out.gains is None
    assert out.plan_duration == pytest.approx(plan["duration"])
    assert out.open_loop.final_error > 1.0  # rolling resistance stops it metres short
    assert out.closed_loop.final_error <= 0.01


def test_track_validation(client: httpx.Client) -> None:
    sq = {**scenario("square-4m"), "currents": False}
    p = _problem(client.post("/v1/track", json={"plant": WRONG_MODEL}), 422, "validation_error")
    assert "exactly one" in (p.errors or [])[0].message
    r = client.post("/v1/plan", json={**scenario("straight-10m"), "currents": False})
    plan = r.json()
    p = _problem(client.post("/v1/track", json={"plan": plan}), 422, "validation_error")
    assert "motor_torque" in (p.errors or [])[0].message
    body = {"plan_request": sq, "plant": {"platform_mass_scale": 0}}
    p = _problem(client.post("/v1/track", json=body), 422, "validation_error")
    assert [e.field for e in p.errors or []] == ["plant.platform_mass_scale"]
    body = {"plan_request": sq, "controller": {"rate": 5}}
    p = _problem(client.post("/v1/track", json=body), 422, "validation_error")
    assert [e.field for e in p.errors or []] == ["controller.rate"]


def test_track_with_the_srm_drives_in_the_loop(client: httpx.Client) -> None:
    body = {
        "plan_request": {**scenario("straight-10m"), "currents": False},
        "plant": WRONG_MODEL,
        "simulation": {"torque_loop": "srm"},
    }
    r = client.post("/v1/track", json=body)
    assert r.status_code == 200, r.text
    out = TrackResponse.model_validate(r.json())
    cl = out.closed_loop
    report(
        f"POST /v1/track straight-10m, wrong model, SRM drives in the loop: closed loop final "
        f"{cl.final_error * 1e3:.3f} mm, max |T| {cl.max_torque:.4f} N m, closed loop "
        f"{out.timing.closed_loop_seconds:.2f} s"
    )
    assert cl.final_error <= 0.04 and cl.max_cross_track_error <= 0.10
    # the drives' mean torque, not the command: above the limit by no more than their tolerance
    assert out.torque_limit < cl.max_torque <= out.torque_limit * 1.05


def test_track_srm_run_length_is_capped() -> None:
    """The switching-level co-simulation may cover at most currents_max_duration seconds."""
    request = TrackRequest.model_validate(
        {
            "plan_request": {**scenario("straight-10m"), "currents": False},
            "simulation": {"torque_loop": "srm"},
        }
    )
    task = build_track_task(request, 200_000)
    with pytest.raises(ProblemError) as info:
        run_track(task, 10.0, WorkerConfig(warmup=False, currents_max_duration=10.0))
    assert info.value.status == 413
    assert "torque_loop" in str(info.value.detail)


def test_track_replans_from_the_tracked_state(client: httpx.Client) -> None:
    """replan_at: the closed-loop state on the wrong-model plant at 4 s, the POST /v1/plan
    body that plans the rest of the route from it, and its plan, which begins in that state
    and is what POST /v1/plan answers for the body."""
    req = {**scenario("square-4m"), "currents": False}
    body = {"plan_request": req, "plant": WRONG_MODEL, "replan_at": 4.0}
    r = client.post("/v1/track", json=body)
    assert r.status_code == 200, r.text
    out = TrackResponse.model_validate(r.json())
    rp = out.replan
    assert rp is not None and rp.plan is not None and rp.problem is None
    s, cl = rp.state, out.closed_loop
    assert s.t == pytest.approx(4.0)
    k = cl.t.index(min(cl.t, key=lambda t: abs(t - 4.0)))
    assert cl.t[k] == pytest.approx(4.0)
    assert (s.x, s.y, s.v) == pytest.approx((cl.x[k], cl.y[k], cl.v[k]), abs=1e-9)
    assert s.torque_left == pytest.approx(cl.torque.left[k], abs=1e-9)
    # the robot is off the plan (wrong model), so the replan starts where it really is
    sent = rp.request
    assert sent["waypoints"][0] == {"x": s.x, "y": s.y, "heading": s.heading}
    assert sent["start"] == {
        "v": s.v,
        "omega": s.omega,
        "torque_left": s.torque_left,
        "torque_right": s.torque_right,
    }
    # the waypoints not yet reached at the plan time the robot is at
    plan_r = client.post("/v1/plan", json=req)
    wt = plan_r.json()["waypoint_times"]
    left = [(w["x"], w["y"]) for w, t in zip(req["waypoints"], wt, strict=True) if t > s.plan_time]
    assert [(w["x"], w["y"]) for w in sent["waypoints"][1:]] == left
    p = rp.plan
    assert p.trajectory.x[0] == pytest.approx(s.x, abs=1e-6)
    assert p.trajectory.v[0] == pytest.approx(s.v, abs=1e-6)
    assert p.torques.left[0] == pytest.approx(s.torque_left, abs=1e-8)  # columns: 9 digits
    again = client.post("/v1/plan", json=sent)
    assert again.status_code == 200, again.text
    assert again.json()["duration"] == pytest.approx(p.duration, rel=1e-6)
    report(
        f"POST /v1/track replan_at 4 s on square-4m (wrong model): tracked v {s.v:.4f} m/s, "
        f"plan time {s.plan_time:.3f} s, replan {p.duration:.3f} s for the rest"
    )


def test_replan_at_needs_a_plan_request(client: httpx.Client) -> None:
    plan = client.post("/v1/plan", json={**scenario("square-4m"), "currents": False}).json()
    body = {"plan": plan, "motor_torque": 0.6, "replan_at": 1.0}
    p = _problem(client.post("/v1/track", json=body), 422, "validation_error")
    assert "replan_at needs a plan_request" in r_text(p)


def r_text(p: Problem) -> str:
    return p.detail + " ".join(e.message for e in (p.errors or []))

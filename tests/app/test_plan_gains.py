"""``POST /v1/plan`` with ``gains``: the feedback gains along the plan for an on-board
controller.

- They are the gains of :func:`tracking.compute_gains` for the returned plan and options,
  and the ones ``POST /v1/track`` uses for the same plan.
- They are usable: the tracking package's controller, given only what the plan response
  carries (trajectory, torques, gains and their options), tracks the plan on the
  wrong-model plant to the bounds of ``tests/tracking/test_tracking_bounds.py``.
- Bad gains options are 422 problems naming the field; too many gains a 413; an infeasible
  plan has no gains.
"""

from __future__ import annotations

import json
from typing import Any

import httpx
import numpy as np
import pytest
from pydantic import ValidationError

from app.core.errors import ProblemError
from app.schemas.common import Problem
from app.schemas.gains import (
    MAX_GAIN_ROWS,
    MAX_GAIN_VALUES,
    ControllerOptionsOut,
    WeightsOut,
)
from app.schemas.plan import PlanRequest, PlanResponse
from app.schemas.track import TrackResponse
from app.services.gains import check_gains_size, periods
from app.services.planning import build_plan_task
from model.dynamics import FloatArray
from model.params import default_robot
from tests.app.conftest import LiveServer, report, scenario
from tests.tracking.conftest import PERTURBED
from tests.tracking.test_tracking_bounds import CROSS_TRACK_BOUND, FINAL_BOUND, OPEN_LOOP_LARGE
from tracking import (
    STATE_NAMES,
    STATE_UNITS,
    ControllerOptions,
    Gains,
    Reference,
    Weights,
    closed_loop,
    compute_gains,
    open_loop,
)
from tracking.lqr import controller_grid

PROBLEM = "application/problem+json"
#: the worker computes the gains from the plan's unrounded samples, the tests from the
#: response's columns (rounded to 1e-9); the Riccati recursion amplifies that rounding to a
#: few 1e-6 N m per unit on gains of 20-100
GAIN_RTOL = 1e-5
GAIN_ATOL = 1e-5  # N m per unit
#: the same inputs (the response's columns) and the same code: equal to the output rounding
SAME_ATOL = 1e-8  # N m per unit


def _problem(r: httpx.Response, status: int, code: str) -> Problem:
    assert r.status_code == status, r.text
    assert r.headers["content-type"] == PROBLEM
    p = Problem.model_validate(r.json())
    assert p.code == code and "Traceback" not in r.text
    return p


def _reference(plan: dict[str, Any]) -> Reference:
    """The reference of a plan response, from its columns alone."""
    tr, tq = plan["trajectory"], plan["torques"]
    return Reference(
        t=np.asarray(tr["t"], dtype=float),
        states=np.column_stack([tr[k] for k in ("x", "y", "heading", "v", "omega")]),
        accelerations=np.column_stack([tr["acceleration"], tr["angular_acceleration"]]),
        torque_t=np.asarray(tq["t"], dtype=float),
        torques=np.column_stack([tq["left"], tq["right"]]),
    )


def _gains(body: dict[str, Any], duration: float) -> Gains:
    """The tracking package's gains of a response's ``gains`` object (``duration``: the
    plan's t_f, from which the holding gain applies)."""
    return Gains(
        t=np.asarray(body["t"], dtype=float),
        gains=np.asarray(body["K"], dtype=float),
        holding=np.asarray(body["holding"], dtype=float),
        period=float(body["period"]),
        torque_limit=float(body["torque_limit"]),
        state_names=tuple(body["state_names"]),
        duration=duration,
    )


def _plan(client: httpx.Client, name: str, gains: Any) -> dict[str, Any]:
    r = client.post("/v1/plan", json={**scenario(name), "currents": False, "gains": gains})
    assert r.status_code == 200, r.text
    out: dict[str, Any] = r.json()
    PlanResponse.model_validate(out)
    return out


def _close(a: FloatArray, b: FloatArray) -> None:
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, rtol=GAIN_RTOL, atol=GAIN_ATOL)


@pytest.fixture(scope="module")
def square(server: LiveServer) -> dict[str, Any]:
    """square-4m planned with the default controller's gains (no currents)."""
    with httpx.Client(base_url=server.url, timeout=120) as client:
        return _plan(client, "square-4m", {})


def test_default_gains_are_the_tracking_packages_and_track_uses_them(
    client: httpx.Client, square: dict[str, Any]
) -> None:
    g = square["gains"]
    limit = scenario("square-4m")["limits"]["motor_torque"]
    n = len(g["t"])
    assert g["period"] == pytest.approx(0.01) and g["torque_limit"] == limit
    assert np.asarray(g["K"]).shape == (n, 2, len(STATE_NAMES))
    assert np.asarray(g["holding"]).shape == (2, len(STATE_NAMES))
    assert g["state_names"] == list(STATE_NAMES) and g["state_units"] == list(STATE_UNITS)
    np.testing.assert_allclose(g["t"], controller_grid(square["duration"], 0.01)[:-1])
    assert ControllerOptions.model_validate(g["controller"]) == ControllerOptions()
    assert square["timing"]["gains_seconds"] > 0.0
    # the same numbers as the tracking package's for this plan and options ...
    ref = _reference(square)
    mine = compute_gains(ref, default_robot(), limit, ControllerOptions())
    _close(np.asarray(g["K"]), mine.gains)
    _close(np.asarray(g["holding"]), mine.holding)
    np.testing.assert_allclose(g["t"], mine.t, atol=1e-9)
    # ... and as the gains POST /v1/track computes and runs with for the same plan
    r = client.post("/v1/track", json={"plan": square, "motor_torque": limit, "gains": True})
    assert r.status_code == 200, r.text
    tg = TrackResponse.model_validate(r.json()).gains
    assert tg is not None and tg.state_names == g["state_names"]
    theirs = np.stack([np.asarray(tg.left).T, np.asarray(tg.right).T], axis=1)
    _close(np.asarray(g["K"]), theirs)
    _close(np.asarray(g["holding"]), np.array([tg.holding_left, tg.holding_right]))
    np.testing.assert_allclose(g["t"], tg.t, atol=1e-9)
    # POST /v1/track on the returned plan is compute_gains on the returned plan, exactly
    np.testing.assert_allclose(theirs, mine.gains, rtol=0.0, atol=SAME_ATOL)
    worst = float(np.max(np.abs(np.asarray(g["K"]) - theirs)))
    report(
        f"POST /v1/plan gains square-4m: K {n} x 2 x 7 in {square['timing']['gains_seconds']:.3f}"
        f" s, largest difference to POST /v1/track's {worst:.2e} N m per unit"
    )


def test_controller_options_shape_the_gains_and_are_returned(client: httpx.Client) -> None:
    ctrl = {
        "rate": 50.0,
        "integral": False,
        "governor": False,
        "adapt": False,
        "anti_windup": "back_calculation",
        "weights": {"cross_track": 0.01, "torque_share": 0.8},
    }
    out = _plan(client, "straight-10m", {"controller": ctrl})
    g = out["gains"]
    opts = ControllerOptions.model_validate(g["controller"])
    assert opts.rate == 50.0 and not opts.integral and not opts.governor and not opts.adapt
    assert opts.anti_windup == "back_calculation"
    assert opts.weights == Weights(cross_track=0.01, torque_share=0.8)
    assert g["period"] == pytest.approx(0.02)
    assert len(g["t"]) == periods(out["duration"], 50.0) == len(g["K"])
    K = np.asarray(g["K"])
    assert np.all(K[:, :, 5:] == 0.0)  # no integral action: the z columns are zero
    limit = scenario("straight-10m")["limits"]["motor_torque"]
    mine = compute_gains(_reference(out), default_robot(), limit, opts)
    _close(K, mine.gains)
    # a looser cross-track weight and a larger torque budget give other gains than the default
    default = compute_gains(_reference(out), default_robot(), limit, ControllerOptions(rate=50))
    assert not np.allclose(K, default.gains, rtol=1e-3)


def test_returned_gains_track_the_plan_on_the_wrong_model(square: dict[str, Any]) -> None:
    """A controller built from the plan response alone follows the plan on the
    +20 % mass, +20 % inertia, -3 % wheel radius plant."""
    g = square["gains"]
    ref = _reference(square)
    gains = _gains(g, ref.duration)
    options = ControllerOptions.model_validate(g["controller"])
    model = default_robot()
    plant = PERTURBED.apply(model)
    cl = closed_loop(ref, gains, model, plant, options)
    ol = open_loop(ref, plant, gains.torque_limit)
    report(
        f"returned gains on the wrong model, square-4m: open loop final {ol.final_error:.3f} m; "
        f"closed loop final {cl.final_error * 1e3:.3f} mm, max cross-track "
        f"{cl.max_cross_track_error * 1e3:.2f} mm, max |T| {cl.max_torque:.4f} N m"
    )
    assert ol.final_error > OPEN_LOOP_LARGE
    assert not cl.diverged
    assert cl.final_error <= FINAL_BOUND
    assert cl.max_cross_track_error <= CROSS_TRACK_BOUND
    assert cl.max_torque <= gains.torque_limit * (1.0 + 1e-12)
    # the feedback did the work: without it (zero gains) the same controller drifts off
    zero = Gains(
        t=gains.t,
        gains=np.zeros_like(gains.gains),
        holding=np.zeros_like(gains.holding),
        period=gains.period,
        torque_limit=gains.torque_limit,
        duration=gains.duration,
    )
    loose = closed_loop(ref, zero, model, plant, options)
    assert loose.diverged or loose.final_error > 10 * max(cl.final_error, 1e-3)


def test_no_gains_unless_asked(client: httpx.Client) -> None:
    r = client.post("/v1/plan", json={**scenario("straight-10m"), "currents": False})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["gains"] is None and out["timing"]["gains_seconds"] == 0.0
    r = client.post("/plan", json={**scenario("straight-10m"), "currents": False, "gains": None})
    assert r.status_code == 200 and r.json()["gains"] is None


def test_infeasible_plan_has_no_gains(client: httpx.Client) -> None:
    body = {**scenario("straight-10m"), "objective": "energy", "duration": 1.0, "gains": {}}
    p = _problem(client.post("/v1/plan", json=body), 422, "infeasible")
    assert p.diagnosis is not None and "gains" not in json.dumps(p.model_dump())


@pytest.mark.parametrize(
    ("gains", "field", "kind"),
    [
        ({"controller": {"rate": 5.0}}, "gains.controller.rate", "greater_than_equal"),
        ({"controller": {"rate": 1e4}}, "gains.controller.rate", "less_than_equal"),
        ({"controller": {"rate": "100"}}, "gains.controller.rate", "float_type"),
        ({"controler": {}}, "gains.controler", "extra_forbidden"),
        ({"controller": {"gain": 1}}, "gains.controller.gain", "extra_forbidden"),
        (
            {"controller": {"weights": {"heading": 0.0}}},
            "gains.controller.weights.heading",
            "greater_than_equal",
        ),
        ({"controller": {"anti_windup": "clamp"}}, "gains.controller.anti_windup", "literal_error"),
        ({"controller": {"integral": 1}}, "gains.controller.integral", "bool_type"),
        (True, "gains", "model_attributes_type"),
    ],
)
def test_bad_gains_options_are_named(
    client: httpx.Client, gains: Any, field: str, kind: str
) -> None:
    body = {**scenario("straight-10m"), "currents": False, "gains": gains}
    p = _problem(client.post("/v1/plan", json=body), 422, "validation_error")
    assert [(e.field, e.type) for e in p.errors or []] == [(field, kind)]
    assert field in p.detail


@pytest.mark.parametrize("value", ["NaN", "Infinity", "-Infinity"])
def test_gains_nan_and_infinity_are_rejected(client: httpx.Client, value: str) -> None:
    body = {**scenario("straight-10m"), "currents": False, "gains": {"controller": {"rate": 1.5}}}
    text = json.dumps(body).replace("1.5}}", f"{value}}}}}")
    assert value in text
    r = client.post("/v1/plan", content=text, headers={"content-type": "application/json"})
    p = _problem(r, 422, "validation_error")
    assert [e.field for e in p.errors or []] == ["gains.controller.rate"]


def test_too_many_gains_are_413_at_once(client: httpx.Client) -> None:
    # a fixed hour at 1 kHz: 3.6 million periods, refused before planning
    body = {
        **scenario("straight-10m"),
        "objective": "energy",
        "duration": 3600.0,
        "currents": False,
        "gains": {"controller": {"rate": 1000.0}},
    }
    p = _problem(client.post("/v1/plan", json=body), 413, "too_large")
    assert p.limit == MAX_GAIN_ROWS
    assert [e.field for e in p.errors or []] == ["gains.controller.rate"]


def test_gains_size_bound() -> None:
    assert MAX_GAIN_ROWS * 2 * len(STATE_NAMES) <= MAX_GAIN_VALUES
    assert periods(11.585, 100.0) == controller_grid(11.585, 0.01).size - 1
    assert periods(10.0, 100.0) == 1000
    check_gains_size(MAX_GAIN_ROWS / 100.0, 100.0)  # exactly at the bound: fine
    with pytest.raises(ProblemError) as exc:
        check_gains_size(MAX_GAIN_ROWS / 100.0 + 0.01, 100.0)
    assert exc.value.status == 413 and exc.value.extensions["limit"] == MAX_GAIN_ROWS
    with pytest.raises(ProblemError):  # the server's max_samples is a bound too
        check_gains_size(11.0, 100.0, max_rows=1000)
    body = {**scenario("straight-10m"), "objective": "energy", "duration": 800.0, "gains": {}}
    with pytest.raises(ProblemError):
        build_plan_task(PlanRequest.model_validate(body))
    body["duration"] = 700.0
    assert build_plan_task(PlanRequest.model_validate(body)).gains is not None


def test_gains_schemas() -> None:
    body = scenario("square-4m")
    assert build_plan_task(PlanRequest.model_validate(body)).gains is None
    task = build_plan_task(PlanRequest.model_validate({**body, "gains": {}}))
    assert task.gains is not None and task.gains.rate == 100.0
    with pytest.raises(ValidationError):
        PlanRequest.model_validate({**body, "gains": {"controller": {"rate": float("nan")}}})
    # the response documents every option of the controller and of its weights
    assert set(ControllerOptionsOut.model_fields) == set(ControllerOptions.model_fields)
    assert set(WeightsOut.model_fields) == set(Weights.model_fields)
    doc = PlanResponse.model_json_schema()["$defs"]["PlanGains"]["description"]
    for word in ("u_k = -K(tau_k) e_k", "holding", "Anti-windup", "steering_priority", "governor"):
        assert word in doc

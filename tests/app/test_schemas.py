"""Request schemas: scenario files validate as they are; unknown fields, NaN and infinity are
rejected; every number has a range and every array a bound (no server needed)."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pydantic import BaseModel, ValidationError

from app.schemas.inverse import InverseRequest
from app.schemas.plan import LimitsIn, PlanRequest, WaypointIn
from app.schemas.robot import RobotOverride
from app.schemas.simulate import SimulateRequest
from app.services.planning import build_plan_task, plan_problem
from model.params import RobotParams
from planners.problem import Limits, Waypoint
from tests.app.conftest import SCENARIOS, scenario

SCENARIO_NAMES = sorted(p.stem for p in SCENARIOS.glob("*.json"))
REQUEST_MODELS: list[type[BaseModel]] = [PlanRequest, SimulateRequest, InverseRequest]


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_scenarios_validate_as_they_are(name: str) -> None:
    req = PlanRequest.model_validate(scenario(name))
    problem = plan_problem(req)
    assert len(problem.waypoints) == len(req.waypoints)
    assert build_plan_task(req).currents is not None  # currents are on by default


def test_unknown_fields_are_rejected_everywhere() -> None:
    def typo_in(pick: Any) -> dict[str, Any]:
        bad = scenario("square-4m")
        pick(bad)["motor_torqe"] = 1.0
        return bad

    for pick in (lambda b: b, lambda b: b["limits"], lambda b: b["waypoints"][0]):
        with pytest.raises(ValidationError) as exc:
            PlanRequest.model_validate(typo_in(pick))
        assert exc.value.errors()[0]["type"] == "extra_forbidden"
    with pytest.raises(ValidationError):
        PlanRequest.model_validate({**scenario("square-4m"), "robot": {"platform_mas": 3.0}})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_and_infinity_are_rejected(value: float) -> None:
    body = scenario("square-4m")
    body["waypoints"][1]["x"] = value
    with pytest.raises(ValidationError):
        PlanRequest.model_validate(body)
    body = scenario("square-4m")
    body["limits"]["speed"] = value
    with pytest.raises(ValidationError):
        PlanRequest.model_validate(body)


def test_request_models_mirror_the_planner_models() -> None:
    assert set(LimitsIn.model_fields) == set(Limits.model_fields)
    assert set(WaypointIn.model_fields) == set(Waypoint.model_fields)


def test_robot_override_mirrors_robot_params() -> None:
    assert set(RobotOverride.model_fields) == set(RobotParams.model_fields)
    for name, info in RobotOverride.model_fields.items():
        assert info.description == RobotParams.model_fields[name].description


def _walk(
    schema: dict[str, Any], defs: dict[str, Any], path: str, out: list[str], seen: set[str]
) -> None:
    if "$ref" in schema:
        name = schema["$ref"].split("/")[-1]
        if name not in seen:
            seen.add(name)
            _walk(defs[name], defs, path, out, seen)
        return
    for key in ("anyOf", "oneOf", "allOf"):
        for sub in schema.get(key, []):
            _walk(sub, defs, path, out, seen)
    kind = schema.get("type")
    if kind in ("number", "integer"):
        lo = "minimum" in schema or "exclusiveMinimum" in schema
        hi = "maximum" in schema or "exclusiveMaximum" in schema
        if not (lo and hi):
            out.append(f"unbounded number at {path}")
    if kind == "array":
        if "maxItems" not in schema:
            out.append(f"unbounded array at {path}")
        _walk(schema.get("items", {}), defs, f"{path}[]", out, seen)
    for name, sub in schema.get("properties", {}).items():
        _walk(sub, defs, f"{path}.{name}", out, seen)


@pytest.mark.parametrize("model", REQUEST_MODELS, ids=lambda m: m.__name__)
def test_every_request_number_has_a_range_and_every_array_a_bound(model: type[BaseModel]) -> None:
    schema = model.model_json_schema()
    found: list[str] = []
    _walk(schema, schema.get("$defs", {}), model.__name__, found, set())
    assert found == []


def test_energy_objective_needs_a_duration() -> None:
    body = {**scenario("straight-10m"), "objective": "energy"}
    with pytest.raises(ValidationError, match="duration") as exc:
        PlanRequest.model_validate(body)
    assert [e["loc"] for e in exc.value.errors()] == [("duration",)]  # the missing field


def test_currents_option_forms() -> None:
    body = scenario("square-4m")
    assert build_plan_task(PlanRequest.model_validate({**body, "currents": False})).currents is None
    opts = build_plan_task(
        PlanRequest.model_validate({**body, "currents": {"output_period": 0.002}})
    ).currents
    assert opts is not None and opts.output_period == 0.002
    with pytest.raises(ValidationError):
        PlanRequest.model_validate({**body, "currents": {"output_period": 0.0}})

"""The committed OpenAPI document is what the app produces, and declares what it must."""

from __future__ import annotations

import json
from typing import Any

import pytest

from app.api.openapi import DEFAULT_PATH, render
from app.core.config import Settings
from app.main import create_app
from tests.app.conftest import SCENARIOS

OPERATIONS = {
    ("post", "/v1/plan/export/vda5050"): "export_vda5050",
    ("post", "/v1/plan/export/ros2"): "export_ros2",
    ("post", "/v1/plan"): "plan",
    ("post", "/plan"): "plan_unversioned",
    ("post", "/v1/simulate"): "simulate",
    ("post", "/v1/inverse-dynamics"): "inverse_dynamics",
    ("post", "/v1/track"): "track",
    ("get", "/v1/robot"): "get_robot",
    ("get", "/v1/profiles"): "list_profiles",
    ("get", "/v1/scenarios"): "list_scenarios",
    ("get", "/healthz"): "healthz",
    ("get", "/readyz"): "readyz",
    ("get", "/metrics"): "metrics",
}


@pytest.fixture(scope="module")
def produced() -> str:
    return render(create_app(Settings(workers=1)).openapi())


@pytest.fixture(scope="module")
def doc(produced: str) -> dict[str, Any]:
    out: dict[str, Any] = json.loads(produced)
    return out


def test_committed_document_is_up_to_date(produced: str) -> None:
    committed = DEFAULT_PATH.read_text("utf-8")
    assert committed == produced, "openapi/openapi.json is stale: run `make openapi`"


def test_operation_ids_are_stable(doc: dict[str, Any]) -> None:
    found = {
        (method, path): op["operationId"]
        for path, item in doc["paths"].items()
        for method, op in item.items()
    }
    assert found == OPERATIONS


def test_errors_are_problems_and_503_has_retry_after(doc: dict[str, Any]) -> None:
    for path in (
        "/v1/plan",
        "/plan",
        "/v1/plan/export/vda5050",
        "/v1/plan/export/ros2",
        "/v1/simulate",
        "/v1/inverse-dynamics",
        "/v1/track",
    ):
        responses = doc["paths"][path]["post"]["responses"]
        assert {"200", "413", "422", "500", "503"} <= set(responses)
        for status in ("413", "422", "500", "503"):
            content = responses[status]["content"]
            assert list(content) == ["application/problem+json"]
            assert content["application/problem+json"]["schema"]["$ref"].endswith("/Problem")
        assert "Retry-After" in responses["503"]["headers"]
    problem = doc["components"]["schemas"]["Problem"]
    assert {"type", "title", "status", "detail", "code"} <= set(problem["required"])


def test_plan_examples_are_the_scenario_files(doc: dict[str, Any]) -> None:
    names = {json.loads(p.read_text())["name"] for p in SCENARIOS.glob("*.json")}
    for path in ("/v1/plan", "/plan"):
        examples = doc["paths"][path]["post"]["requestBody"]["content"]["application/json"][
            "examples"
        ]
        assert set(examples) == names
        for name, ex in examples.items():
            assert ex["value"] == json.loads((SCENARIOS / f"{name}.json").read_text())["request"]

"""A Python client generated from the committed OpenAPI document with openapi-python-client
(config in ``openapi/client-config.yaml``), used against a live server: one plan succeeds and
parses, one invalid and one infeasible request come back as typed problems."""

from __future__ import annotations

import importlib
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from tests.app.conftest import ROOT, LiveServer, scenario

SPEC = ROOT / "openapi" / "openapi.json"
CONFIG = ROOT / "openapi" / "client-config.yaml"
PACKAGE = "srm_trajectory_client"


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, ModuleType]]:
    out = tmp_path_factory.mktemp("client")
    tool = Path(sys.executable).parent / "openapi-python-client"
    subprocess.run(
        [
            str(tool),
            "generate",
            "--path",
            str(SPEC),
            "--config",
            str(CONFIG),
            "--meta",
            "none",
            "--output-path",
            str(out / PACKAGE),
        ],
        check=True,
        cwd=out,
        capture_output=True,
        timeout=120,
    )
    sys.path.insert(0, str(out))
    try:
        mods = {
            name: importlib.import_module(f"{PACKAGE}.{name}")
            for name in ("client", "models", "api.plan.plan", "api.plan.plan_unversioned")
        }
        yield mods
    finally:
        sys.path.remove(str(out))
        for name in [m for m in sys.modules if m.startswith(PACKAGE)]:
            del sys.modules[name]


def _call(mods: dict[str, ModuleType], server: LiveServer, body: dict[str, Any]) -> Any:
    models = mods["models"]
    client = mods["client"].Client(base_url=server.url, timeout=120.0)
    with client as c:
        return mods["api.plan.plan"].sync_detailed(
            client=c, body=models.PlanRequest.from_dict(body)
        )


def test_generated_client_plans(generated: dict[str, ModuleType], server: LiveServer) -> None:
    models = generated["models"]
    resp = _call(generated, server, scenario("square-4m"))
    assert resp.status_code == 200
    plan = resp.parsed
    assert isinstance(plan, models.PlanResponse)
    assert plan.status.value in ("optimal", "acceptable")
    assert len(plan.trajectory.t) == len(plan.torques.left) > 100
    assert isinstance(plan.currents, models.CurrentsOut) and plan.currents.phases == 4
    assert plan.duration == pytest.approx(plan.trajectory.t[-1])


def test_generated_client_gets_typed_problems(
    generated: dict[str, ModuleType], server: LiveServer
) -> None:
    models = generated["models"]
    invalid = scenario("square-4m")
    invalid["limits"]["motor_torque"] = -0.5  # the generated models do not check ranges
    resp = _call(generated, server, invalid)
    assert resp.status_code == 422
    p = resp.parsed
    assert isinstance(p, models.Problem) and p.code == models.ProblemCode.VALIDATION_ERROR
    assert [e.field for e in p.errors] == ["limits.motor_torque"]

    infeasible = {**scenario("straight-10m"), "objective": "energy", "duration": 1.0}
    resp = _call(generated, server, {**infeasible, "currents": False})
    assert resp.status_code == 422
    p = resp.parsed
    assert isinstance(p, models.Problem) and p.code == models.ProblemCode.INFEASIBLE
    assert p.solver_status == "infeasible" and "duration" in p.diagnosis.culprits

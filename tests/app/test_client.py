"""A Python client generated from the committed OpenAPI document with openapi-python-client
(config in ``openapi/client-config.yaml``), used against a live server: one plan succeeds and
parses, one invalid and one infeasible request come back as typed problems, and a plan names
a robot and motor profile."""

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


def test_generated_client_plans_with_a_profile(
    generated: dict[str, ModuleType], server: LiveServer
) -> None:
    """A request that names a profile of the server (examples/profiles) and overrides one
    limit and one motor field; an unknown profile is a typed problem listing the names."""
    models = generated["models"]
    body = {
        "waypoints": [{"x": 0.0, "y": 0.0}, {"x": 3.0, "y": 1.0, "heading": 0.5}],
        "profile": "heavy-cart",
        "limits": {"speed": 0.8, "motor_envelope": False},
        "motor": {"bus_voltage": 42.0},
        "currents": False,
    }
    resp = _call(generated, server, body)
    assert resp.status_code == 200, resp.content
    plan = resp.parsed
    assert isinstance(plan, models.PlanResponse)
    assert max(plan.trajectory.v) <= 0.8 * (1 + 1e-3)
    resp = _call(generated, server, {**body, "profile": "forklift"})
    assert resp.status_code == 422
    p = resp.parsed
    assert isinstance(p, models.Problem) and [e.field for e in p.errors] == ["profile"]
    assert p.profiles == ["default", "compact-amr", "heavy-cart"]


def test_generated_client_replans_with_start_and_profile(
    generated: dict[str, ModuleType], server: LiveServer
) -> None:
    """A replan through the generated client: a profile, the robot moving at the first
    waypoint (start), and lanes; the plan begins in the start state."""
    models = generated["models"]
    body = {
        "waypoints": [
            {"x": 1.0, "y": 0.5, "heading": 0.2},
            {"x": 3.0, "y": 1.0},
            {"x": 3.0, "y": 3.0},
        ],
        "profile": "compact-amr",
        "start": {"v": 0.4, "omega": 0.1, "torque_left": 0.05, "torque_right": 0.08},
        "corridor": [{"left": 0.5, "right": 0.2}, None],
        "currents": False,
    }
    resp = _call(generated, server, body)
    assert resp.status_code == 200, resp.content
    plan = resp.parsed
    assert isinstance(plan, models.PlanResponse)
    assert plan.trajectory.v[0] == pytest.approx(0.4, abs=1e-6)
    assert plan.trajectory.omega[0] == pytest.approx(0.1, abs=1e-6)
    assert (plan.torques.left[0], plan.torques.right[0]) == pytest.approx((0.05, 0.08))
    resp = _call(generated, server, {**body, "start": {"v": -0.4}})
    assert resp.status_code == 422
    p = resp.parsed
    assert isinstance(p, models.Problem) and [e.field for e in p.errors] == ["start.v"]

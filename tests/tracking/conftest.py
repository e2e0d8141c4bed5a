"""Shared fixtures of the tracking tests: every scenario planned once per session, and the
closed-loop runs the number tests look at, also computed once.

The plant of the robustness tests is the wrong-model one: +20 % platform mass, +20 % platform yaw
inertia, wheel radius -3 % (``PERTURBED``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from planners import PlanProblem, PlanResult, plan
from tracking import (
    Comparison,
    ControllerOptions,
    PlantPerturbation,
    Reference,
    RunResult,
    closed_loop,
    compute_gains,
    track,
)

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "examples" / "scenarios"
SCENARIOS = sorted(p.stem for p in SCENARIO_DIR.glob("*.json"))

#: The wrong-model plant the closed loop must hold on.
PERTURBED = PlantPerturbation(
    platform_mass_scale=1.2, platform_inertia_scale=1.2, wheel_radius_scale=0.97
)


def scenario_request(name: str) -> dict[str, Any]:
    """The ``request`` of ``examples/scenarios/<name>.json``."""
    with (SCENARIO_DIR / f"{name}.json").open(encoding="utf-8") as f:
        body: dict[str, Any] = json.load(f)["request"]
    return body


@dataclass(frozen=True)
class Planned:
    """A scenario's problem, its plan and the plan as a reference."""

    problem: PlanProblem
    result: PlanResult
    reference: Reference

    @property
    def torque_limit(self) -> float:
        return self.problem.limits.motor_torque


@pytest.fixture(scope="session")
def planned() -> dict[str, Planned]:
    """Every scenario of ``examples/scenarios/``, planned once."""
    out: dict[str, Planned] = {}
    for name in SCENARIOS:
        problem = PlanProblem.from_request(scenario_request(name))
        result = plan(problem)
        assert result.status.ok, f"{name}: {result.status} {result.message}"
        out[name] = Planned(problem, result, Reference.from_plan(result))
    return out


@pytest.fixture(scope="session")
def nominal_runs(planned: dict[str, Planned]) -> dict[str, RunResult]:
    """Closed loop on the planning model itself (ideal torque loop, default controller)."""
    opts = ControllerOptions()
    out: dict[str, RunResult] = {}
    for name, p in planned.items():
        g = compute_gains(p.reference, p.problem.robot, p.torque_limit, opts)
        out[name] = closed_loop(p.reference, g, p.problem.robot, p.problem.robot, opts)
    return out


@pytest.fixture(scope="session")
def perturbed_runs(planned: dict[str, Planned]) -> dict[str, Comparison]:
    """Closed and open loop on the perturbed plant (``PERTURBED``)."""
    return {
        name: track(p.result, p.problem.robot, p.torque_limit, PERTURBED)
        for name, p in planned.items()
    }

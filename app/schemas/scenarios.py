"""``GET /v1/scenarios``: the example planning requests of ``examples/scenarios/``."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from app.schemas.common import ResponseModel


class Scenario(ResponseModel):
    """One scenario file: its name, what it shows and its planning request."""

    name: str = Field(description="the scenario's name (its file name without .json)")
    description: str
    request: dict[str, Any] = Field(
        description="a valid POST /v1/plan body (PlanRequest), exactly as in the file"
    )


class ScenarioList(ResponseModel):
    """The scenarios the service ships, sorted by file name."""

    scenarios: list[Scenario]

"""``GET /v1/scenarios``: the example planning requests (the page's scenario list)."""

from __future__ import annotations

from fastapi import APIRouter

from app.schemas.scenarios import ScenarioList
from app.services.scenarios import scenarios

router = APIRouter(tags=["plan"])


@router.get("/v1/scenarios", operation_id="list_scenarios", response_model=ScenarioList)
async def list_scenarios() -> ScenarioList:
    """The scenarios of ``examples/scenarios/``: name, description and a request body that
    ``POST /v1/plan`` accepts as it is."""
    return ScenarioList.model_validate({"scenarios": scenarios()})

"""``POST /v1/plan`` and its alias ``POST /plan`` (same handler, same schema)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from starlette.responses import Response

from app.api.deps import ProfilesDep, RuntimeDep
from app.api.responses import worker_operation
from app.schemas.plan import PlanRequest, PlanResponse
from app.services.dispatch import run_in_pool
from app.services.planning import build_plan_task

router = APIRouter(tags=["plan"])

_DOC: dict[str, Any] = {
    **worker_operation(PlanResponse, "the plan"),
    "summary": "Plan an optimal trajectory through waypoints",
    "description": (
        "Minimum-time (or minimum-energy for a given duration) trajectory through the "
        "waypoints that respects every motor and platform limit at every instant, with the "
        "motor torque references (inverse dynamics) and the simulated SRM phase currents."
    ),
}


async def _plan(body: PlanRequest, rt: RuntimeDep, profiles: ProfilesDep) -> Response:
    settings = rt.settings
    task = build_plan_task(body, settings.max_plan_intervals, settings.max_samples, profiles)
    limit = rt.settings.capped_time_limit(body.time_limit)
    currents = task.currents is not None
    return await run_in_pool(rt.pool, rt.settings, "plan", task, limit, currents=currents)


@router.post("/v1/plan", operation_id="plan", **_DOC)
async def plan_v1(body: PlanRequest, rt: RuntimeDep, profiles: ProfilesDep) -> Response:
    """Plan (versioned path)."""
    return await _plan(body, rt, profiles)


@router.post("/plan", operation_id="plan_unversioned", **_DOC)
async def plan_unversioned(body: PlanRequest, rt: RuntimeDep, profiles: ProfilesDep) -> Response:
    """Plan (the same handler at the unversioned path)."""
    return await _plan(body, rt, profiles)

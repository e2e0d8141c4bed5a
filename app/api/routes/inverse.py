"""``POST /v1/inverse-dynamics``: the inverse problem."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.responses import Response

from app.api.deps import RuntimeDep
from app.api.responses import WORKER_ERRORS
from app.schemas.inverse import InverseRequest, InverseResponse
from app.services.dispatch import run_task
from app.services.inverse import build_inverse_task

router = APIRouter(tags=["model"])


@router.post(
    "/v1/inverse-dynamics",
    operation_id="inverse_dynamics",
    response_model=None,
    responses={200: {"model": InverseResponse, "description": "the torques"}, **WORKER_ERRORS},
    summary="Inverse problem: heading, speeds and torques from timed x, y samples",
)
async def inverse_dynamics(body: InverseRequest, rt: RuntimeDep) -> Response:
    """Eq. (14)-(15) along the samples and, given limits, where they are exceeded."""
    task = build_inverse_task(body, rt.settings.max_samples)
    limit = rt.settings.solver_time_limit
    return await run_task(rt.pool, rt.settings, "inverse", task, limit, currents=False)

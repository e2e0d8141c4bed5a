"""``POST /v1/inverse-dynamics``: the inverse problem."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.responses import Response

from app.api.deps import RuntimeDep
from app.api.responses import worker_operation
from app.schemas.inverse import InverseRequest, InverseResponse
from app.services.dispatch import run_in_pool
from app.services.inverse import build_inverse_task

router = APIRouter(tags=["model"])


@router.post(
    "/v1/inverse-dynamics",
    operation_id="inverse_dynamics",
    **worker_operation(InverseResponse, "the torques"),
    summary="Inverse problem: heading, speeds and torques from timed x, y samples",
)
async def inverse_dynamics(body: InverseRequest, rt: RuntimeDep) -> Response:
    """Eq. (14)-(15) along the samples and, given limits, where they are exceeded."""
    task = build_inverse_task(body, rt.settings.max_samples)
    limit = rt.settings.solver_time_limit
    return await run_in_pool(rt.pool, rt.settings, "inverse", task, limit, currents=False)

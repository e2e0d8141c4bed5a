"""``POST /v1/simulate``: the direct problem."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.responses import Response

from app.api.deps import RuntimeDep
from app.api.responses import worker_operation
from app.schemas.simulate import SimulateRequest, SimulateResponse
from app.services.direct import build_simulate_task
from app.services.dispatch import run_in_pool

router = APIRouter(tags=["model"])


@router.post(
    "/v1/simulate",
    operation_id="simulate",
    **worker_operation(SimulateResponse, "the trajectory"),
    summary="Direct problem: trajectory from motor torque samples",
)
async def simulate(body: SimulateRequest, rt: RuntimeDep) -> Response:
    """Integrate the robot's dynamics from an initial state under linearly interpolated motor
    torque samples; optionally simulate the SRM phase currents along it."""
    task = build_simulate_task(body, rt.settings.max_samples)
    limit = rt.settings.solver_time_limit
    currents = task.currents is not None
    return await run_in_pool(rt.pool, rt.settings, "simulate", task, limit, currents=currents)

"""``POST /v1/track``: closed-loop tracking of a plan on a perturbed plant (docs/tracking.md)."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.responses import Response

from app.api.deps import ProfilesDep, RuntimeDep
from app.api.responses import worker_operation
from app.schemas.track import TrackRequest, TrackResponse
from app.services.dispatch import run_in_pool
from app.services.track import build_track_task

router = APIRouter(tags=["track"])


@router.post(
    "/v1/track",
    operation_id="track",
    **worker_operation(TrackResponse, "both runs"),
    summary="Closed-loop tracking of a plan on a plant that differs from the model",
)
async def track(body: TrackRequest, rt: RuntimeDep, profiles: ProfilesDep) -> Response:
    """Plan (given a plan_request) or take a plan, then run it on the perturbed plant twice:
    open loop (the torque references alone) and closed loop (feed-forward plus time-varying
    LQR feedback with integral action, torque saturation and a time governor)."""
    task = build_track_task(body, rt.settings.max_samples, profiles)
    limit = rt.settings.capped_time_limit(
        body.plan_request.time_limit if body.plan_request is not None else None
    )
    srm = body.simulation.torque_loop == "srm"  # the SRM drives in the loop
    return await run_in_pool(rt.pool, rt.settings, "track", task, limit, currents=srm)

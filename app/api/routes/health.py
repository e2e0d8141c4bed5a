"""``GET /healthz``, ``GET /readyz`` and ``GET /metrics``."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.responses import JSONResponse, Response

from app.api.deps import RuntimeDep
from app.schemas.health import Health, Readiness

router = APIRouter(tags=["operations"])


@router.get("/healthz", operation_id="healthz", response_model=Health)
async def healthz() -> Response:
    """Liveness: answers from the event loop without touching the workers."""
    return Response(content=b'{"status":"ok"}', media_type="application/json")


@router.get(
    "/readyz",
    operation_id="readyz",
    response_model=Readiness,
    responses={503: {"model": Readiness, "description": "not ready yet, or draining"}},
)
async def readyz(rt: RuntimeDep) -> JSONResponse:
    """Readiness: 200 once a tiny plan has solved in the worker pool and a worker serves;
    503 while starting and once draining (after SIGTERM)."""
    pool = rt.pool
    body = Readiness(
        status="ready" if pool.ready else ("draining" if pool.draining else "starting"),
        workers=pool.size,
        workers_ready=pool.workers_ready,
        busy=pool.busy,
        queued=pool.queued,
    )
    return JSONResponse(body.model_dump(), status_code=200 if pool.ready else 503)


@router.get(
    "/metrics",
    operation_id="metrics",
    response_class=Response,
    responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}}}},
)
async def metrics(rt: RuntimeDep) -> Response:
    """Prometheus metrics (text exposition format)."""
    return Response(
        content=rt.metrics.render(), media_type="text/plain; version=0.0.4; charset=utf-8"
    )

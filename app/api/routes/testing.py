"""Fault-injection routes for the tests (mounted only with ``SRM_ENABLE_TEST_TASKS=1``;
left out of the OpenAPI document)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query
from starlette.responses import Response

from app.api.deps import RuntimeDep
from app.services.dispatch import run_in_pool

router = APIRouter(include_in_schema=False)


@router.post("/_test/sleep")
async def sleep(rt: RuntimeDep, seconds: float = Query(ge=0.0, le=600.0)) -> Response:
    """Hold one worker for ``seconds``."""
    return await run_in_pool(rt.pool, rt.settings, "sleep", seconds, rt.settings.solver_time_limit)


@router.post("/_test/crash")
async def crash(
    rt: RuntimeDep, how: Literal["segfault", "kill", "exit"] = Query(default="segfault")
) -> Response:
    """Make the worker that takes this task die."""
    return await run_in_pool(rt.pool, rt.settings, "crash", how, rt.settings.solver_time_limit)


@router.post("/_test/alloc")
async def alloc(rt: RuntimeDep, mb: float = Query(ge=0.0, le=65536.0)) -> Response:
    """Make the worker that takes this task hold ``mb`` MB for a second."""
    limit = rt.settings.solver_time_limit
    return await run_in_pool(rt.pool, rt.settings, "alloc", mb, limit, currents=False)

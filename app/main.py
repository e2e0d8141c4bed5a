"""The ASGI application factory: ``create_app`` (``uvicorn app.main:create_app --factory``).

The lifespan starts the worker pool (its workers warm up in the background, ``/readyz``
turns 200 once one has solved a tiny plan) and stops it on shutdown.
"""

from __future__ import annotations

import asyncio
import gc
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import fields
from typing import Any

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from app.api.openapi_document import build_openapi
from app.api.problems import install_handlers
from app.api.routes import (
    export,
    health,
    inverse,
    page,
    plan,
    profiles,
    robot,
    scenarios,
    simulate,
    testing,
    track,
)
from app.core.config import Settings, get_settings
from app.core.logging import configure_logging
from app.core.metrics import Metrics
from app.core.middleware import RequestContextMiddleware
from app.services.profiles import ProfileRegistry, load_profiles
from app.services.robot import robot_info
from app.workers.pool import WorkerPool
from app.workers.protocol import Outcome, Task, WorkerConfig
from model.srm import default_motor
from planners.heap import keep_heap

log = logging.getLogger("app.main")

#: most C heap the service process touches at start [bytes] (planners.heap): a few long
#: answers in flight (10 MB each for a 200-waypoint route), received and sent on
SERVICE_RESIDENT_HEAP = 32 << 20

TITLE = "srm-trajectory"
VERSION = "1.0.0"
DESCRIPTION = (
    "Optimal trajectory design for differential-drive robots driven by switched reluctance "
    "motors: plans that respect every motor and platform limit at every instant, their motor "
    "torque references and the simulated SRM phase currents. SI units, snake_case, arrays "
    "as columns. Errors are RFC 9457 problems (application/problem+json) with a stable "
    "`code`."
)


def worker_config(settings: Settings, loaded: ProfileRegistry | None = None) -> WorkerConfig:
    """The part of the settings the workers need (and the motors of the profiles ``loaded``
    other than the default one, whose torque-speed envelopes they compute while warming up)."""
    default = default_motor()
    motors = {p.motor for p in loaded.values()} if loaded else set()
    motors.discard(default)
    # every field but the motors is the setting of the same name
    named = (f.name for f in fields(WorkerConfig) if f.name != "profile_motors")
    return WorkerConfig(
        profile_motors=tuple(sorted(motors, key=lambda m: m.model_dump_json())),
        **{name: getattr(settings, name) for name in named},
    )


def _job_observer(metrics: Metrics) -> Any:
    def observe(task: Task, outcome: Outcome | None, wait: float) -> None:
        metrics.queue_wait.observe(wait)
        if outcome is None:
            return
        seconds = outcome.stats.get("worker_seconds")
        if isinstance(seconds, float):
            metrics.solve.labels(task.kind).observe(seconds)
        status = outcome.stats.get("solver_status")
        if isinstance(status, str):
            metrics.solver_status.labels(status).inc()
        solver = outcome.stats.get("solve_seconds")
        if isinstance(solver, float):
            metrics.solver.observe(solver)

    return observe


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    """Start the worker pool with the app; stop it with the app."""
    settings: Settings = app.state.settings
    metrics: Metrics = app.state.metrics
    pool = WorkerPool(
        settings.workers,
        settings.queue_size,
        worker_config(settings, app.state.profiles),
        startup_timeout=settings.startup_timeout,
        on_job_done=_job_observer(metrics),
    )
    metrics.bind_pool(pool)
    app.state.pool = pool
    # the answers' bytes (10 MB for a long route) pass through this process too
    keep_heap(min(settings.resident_heap, SERVICE_RESIDENT_HEAP))
    await pool.start()
    # the profiles import the drive model once; do it off the event loop
    await asyncio.to_thread(robot_info)
    # everything loaded so far lives as long as the process: out of the collector's scans
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        await pool.close()


def create_app(settings: Settings | None = None) -> FastAPI:
    """The service application (its worker pool starts with the lifespan). The robot and
    motor profiles of ``settings.profiles_dir`` are loaded and validated here: a bad file
    raises :class:`app.services.profiles.ProfileError` (naming the file and the field)."""
    settings = settings or get_settings()
    configure_logging(settings.log_level)
    loaded = load_profiles(settings.profiles_dir)
    log.info("profiles loaded", extra={"profiles": list(loaded), "dir": str(settings.profiles_dir)})
    app = FastAPI(
        title=TITLE,
        version=VERSION,
        description=DESCRIPTION,
        lifespan=lifespan,
        docs_url="/docs",
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.metrics = Metrics()
    app.state.profiles = loaded
    install_handlers(app)
    routers = (plan, export, simulate, inverse, track, robot, profiles, scenarios, health, page)
    for module in routers:
        app.include_router(module.router)
    app.mount("/static", StaticFiles(directory=page.STATIC_DIR), name="static")
    if settings.enable_test_tasks:
        app.include_router(testing.router)
    app.add_middleware(
        RequestContextMiddleware,
        metrics=app.state.metrics,
        max_body_bytes=settings.max_body_bytes,
        access_log=settings.access_log,
    )

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = build_openapi(app)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
    return app

"""Dependencies of the routes: the running service's settings, pool, metrics and profiles."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request

from app.core.config import Settings
from app.core.metrics import Metrics
from app.services.profiles import ProfileRegistry
from app.workers.pool import WorkerPool


@dataclass(frozen=True)
class Runtime:
    """What a handler needs from the app."""

    settings: Settings
    metrics: Metrics
    pool: WorkerPool


def get_runtime(request: Request) -> Runtime:
    """The app's runtime (set up by the lifespan)."""
    state = request.app.state
    return Runtime(settings=state.settings, metrics=state.metrics, pool=state.pool)


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]


def get_profiles(request: Request) -> ProfileRegistry:
    """The robot and motor profiles the app loaded at start-up (``SRM_PROFILES_DIR``)."""
    profiles: ProfileRegistry = request.app.state.profiles
    return profiles


ProfilesDep = Annotated[ProfileRegistry, Depends(get_profiles)]

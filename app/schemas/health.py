"""Liveness and readiness bodies."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from app.schemas.common import ResponseModel


class Health(ResponseModel):
    """Liveness: the process and its event loop answer."""

    status: Literal["ok"]


class Readiness(ResponseModel):
    """Readiness: a tiny plan has solved in the worker pool."""

    status: Literal["ready", "starting", "draining"] = Field(
        description="ready: serving; starting: warming up; draining: shutting down, finishing "
        "the requests it has (new ones get 503 overloaded)"
    )
    workers: int = Field(description="configured worker processes")
    workers_ready: int = Field(description="worker processes warmed up and serving")
    busy: int = Field(description="workers running a task")
    queued: int = Field(description="requests waiting for a worker")

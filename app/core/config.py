"""Service settings from environment variables (pydantic-settings).

Every setting is read from ``SRM_<NAME>`` (case-insensitive); ``HOST`` and ``PORT`` are also
read without the prefix. Times in seconds, sizes in bytes or counts.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal, Self

from pydantic import AliasChoices, Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


def _default_workers() -> int:
    return max(1, os.cpu_count() or 1)


class Settings(BaseSettings):
    """Configuration of one service process (one uvicorn process with its worker pool)."""

    model_config = SettingsConfigDict(env_prefix="SRM_", case_sensitive=False, extra="ignore")

    host: str = Field(
        default="127.0.0.1",
        validation_alias=AliasChoices("SRM_HOST", "HOST"),
        description="address to bind",
    )
    port: int = Field(
        default=8000,
        ge=1,
        le=65535,
        validation_alias=AliasChoices("SRM_PORT", "PORT"),
        description="TCP port to bind",
    )
    workers: int = Field(
        default_factory=_default_workers,
        ge=1,
        le=256,
        description="solver worker processes (default: the number of cores)",
    )
    queue_size: int = Field(
        default=4,
        ge=0,
        le=10_000,
        description="requests allowed to wait for a worker; beyond it the answer is 503",
    )
    solver_time_limit: float = Field(
        default=30.0, gt=0.0, le=3600.0, description="default solver wall-time limit [s]"
    )
    solver_time_limit_max: float = Field(
        default=120.0,
        gt=0.0,
        le=3600.0,
        description="server-side cap on a request's solver time limit [s]",
    )
    task_grace: float = Field(
        default=30.0,
        gt=0.0,
        le=3600.0,
        description="extra wall time past the limits before a silent worker is killed [s]",
    )
    max_body_bytes: int = Field(
        default=4 * 1024 * 1024, ge=1024, le=1 << 30, description="request body limit [bytes]"
    )
    max_samples: int = Field(
        default=200_000,
        ge=10,
        le=10_000_000,
        description="largest number of samples in a request array or a returned trajectory",
    )
    max_plan_intervals: int = Field(
        default=10_000,
        ge=10,
        le=10_000_000,
        description="largest planner mesh of a plan request (intervals, about 4 per metre of "
        "route and per turn); beyond it the answer is 413 naming waypoints",
    )
    worker_memory: int = Field(
        default=0,
        ge=0,
        le=1 << 44,
        description="resident memory a worker may use while it runs a request [bytes]; beyond "
        "it the worker is replaced and the request answered 413 too_large (0: no limit)",
    )
    resident_heap: int = Field(
        default=64 << 20,
        ge=0,
        le=128 << 20,
        description="C heap each worker touches once while it warms up and keeps mapped "
        "between requests [bytes] (planners.heap: a request does not fault its pages in "
        "again; the service process touches at most 32 MiB; 0: freed pages stay mapped, none "
        "touched at start)",
    )
    currents_max_duration: float = Field(
        default=300.0,
        ge=0.0,
        le=36_000.0,
        description="longest trajectory whose phase currents are simulated [s]",
    )
    currents_parallel: bool = Field(
        default=True,
        description="simulate the two motors' phase currents in two threads (the SRM kernel "
        "releases the GIL): half the wall time of a plan's currents on an idle second core",
    )
    currents_max_buckets: int = Field(
        default=20_000,
        ge=10,
        le=2_000_000,
        description="cap on the number of current output buckets per phase",
    )
    drain_linger: float = Field(
        default=1.0,
        ge=0.0,
        le=60.0,
        description="after SIGTERM, seconds the socket stays open once the requests in flight "
        "are answered (a last health check and metrics scrape see the end)",
    )
    retry_after: int = Field(
        default=1, ge=0, le=3600, description="Retry-After of a 503 overloaded answer [s]"
    )
    startup_timeout: float = Field(
        default=600.0, gt=0.0, description="time a worker may take to start and warm up [s]"
    )
    warmup: bool = Field(
        default=True, description="each worker solves a tiny plan before it takes requests"
    )
    log_level: Literal["debug", "info", "warning", "error", "critical"] = Field(
        default="info", description="log level of the service and its workers"
    )
    access_log: bool = Field(default=True, description="one JSON log line per request")
    enable_test_tasks: bool = Field(
        default=False,
        description="mount /_test routes (crash and sleep tasks) for the fault tests; never "
        "enable in production",
    )
    profiles_dir: Path | None = Field(
        default=None,
        description="directory of named robot and motor profiles (<name>.json each, see "
        "docs/service.md), validated at start-up: a bad file stops the service; unset or "
        "empty: only the built-in profile 'default'",
    )

    @field_validator("profiles_dir", mode="before")
    @classmethod
    def _empty_is_none(cls, v: Any) -> Any:
        return None if isinstance(v, str) and not v.strip() else v

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.solver_time_limit > self.solver_time_limit_max:
            raise ValueError("solver_time_limit must not exceed solver_time_limit_max")
        return self

    def capped_time_limit(self, requested: float | None) -> float:
        """The solver time limit [s] for a request: its own, else the default, at most the cap."""
        limit = self.solver_time_limit if requested is None else requested
        return min(limit, self.solver_time_limit_max)


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The process-wide settings, read once from the environment."""
    return Settings()

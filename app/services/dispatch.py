"""Running a task in the worker pool from a request handler (service process).

Turns the pool's outcome into the HTTP answer: the worker's JSON bytes with a
``Server-Timing`` header, or a :class:`~app.core.errors.ProblemError` (503 ``overloaded``
with ``Retry-After``, 500 ``internal`` when the worker died, ``solver_time_limit`` when it
had to be killed past its hard timeout, or the worker's own problem).
"""

from __future__ import annotations

import time
from typing import Any

from starlette.responses import Response

from app.core.config import Settings
from app.core.errors import ProblemError
from app.core.logging import request_id_var
from app.schemas.common import ProblemCode
from app.workers.pool import (
    OverloadedError,
    PoolClosedError,
    WorkerCrashedError,
    WorkerMemoryError,
    WorkerPool,
    WorkerTimeoutError,
)
from app.workers.protocol import Outcome, Task

_TIMING_KEYS = (
    ("queue", "queue_seconds"),
    ("worker", "worker_seconds"),
    ("plan", "plan_seconds"),
    ("solver", "solve_seconds"),
    ("currents", "currents_seconds"),
    ("gains", "gains_seconds"),
    ("encode", "encode_seconds"),
    ("ipc", "ipc_seconds"),
)


def server_timing(stats: dict[str, Any]) -> str:
    """A ``Server-Timing`` header value [ms] from a task's statistics [s]."""
    parts = []
    for name, key in _TIMING_KEYS:
        value = stats.get(key)
        if isinstance(value, int | float):
            parts.append(f"{name};dur={1e3 * float(value):.3f}")
    return ", ".join(parts)


def hard_timeout(settings: Settings, time_limit: float, currents: bool = True) -> float:
    """Wall time after which a silent worker is killed [s]: the solver's limit, the drive
    simulation's allowance (0.5 s per simulated second at most) when the request asks for
    phase currents, and a grace."""
    allowance = 0.5 * settings.currents_max_duration if currents else 0.0
    return time_limit + allowance + settings.task_grace


def _problem_of(outcome: Outcome) -> ProblemError:
    p = dict(outcome.problem or {})
    code = ProblemCode(p.pop("code", ProblemCode.internal.value))
    status = int(p.pop("status", 500))
    detail = str(p.pop("detail", ""))
    p.pop("type", None)
    p.pop("title", None)
    return ProblemError(code, status, detail, outcome.headers, **p)


async def run_in_pool(
    pool: WorkerPool,
    settings: Settings,
    kind: str,
    payload: Any,
    time_limit: float,
    currents: bool = True,
) -> Response:
    """Run ``kind(payload)`` in the pool: the JSON response or a raised problem.
    ``currents``: the task simulates the SRM drives (its hard timeout allows for it)."""
    task = Task(kind, payload, time_limit=time_limit, request_id=request_id_var.get())
    t0 = time.perf_counter()
    try:
        outcome = await pool.submit(task, hard_timeout(settings, time_limit, currents))
    except OverloadedError:
        retry = str(settings.retry_after)
        raise ProblemError(
            ProblemCode.overloaded,
            503,
            f"all {pool.size} workers are busy and the queue of {pool.queue_size} is full; "
            f"retry after {retry} s",
            headers={"Retry-After": retry},
            retry_after=settings.retry_after,
        ) from None
    except PoolClosedError:
        retry = str(settings.retry_after)
        # the connection closes with the answer: a keep-alive client then reconnects through
        # its balancer, to a replica that is not going away
        raise ProblemError(
            ProblemCode.overloaded,
            503,
            "the service is shutting down; retry on another replica",
            headers={"Retry-After": retry, "Connection": "close"},
            retry_after=settings.retry_after,
        ) from None
    except WorkerCrashedError:
        raise ProblemError(
            ProblemCode.internal,
            500,
            "the worker process running this request stopped unexpectedly; it has been replaced",
        ) from None
    except WorkerMemoryError as exc:
        raise ProblemError(
            ProblemCode.too_large,
            413,
            f"the request needed more than the worker memory limit of {exc.limit} bytes "
            f"({exc.rss} resident when it was stopped); ask for less: fewer waypoints, a "
            "longer sample_period, or no currents",
            limit=exc.limit,
        ) from None
    except WorkerTimeoutError:
        raise ProblemError(
            ProblemCode.solver_time_limit,
            422,
            f"the request ran far past its time limit of {time_limit:.4g} s and was stopped",
            time_limit=time_limit,
        ) from None
    roundtrip = time.perf_counter() - t0
    worker = float(outcome.stats.get("worker_seconds", 0.0))
    outcome.stats["ipc_seconds"] = max(
        0.0, roundtrip - worker - float(outcome.stats.get("queue_seconds", 0.0))
    )
    if not outcome.ok:
        raise _problem_of(outcome)
    assert outcome.body is not None
    return Response(
        content=outcome.body,
        media_type="application/json",
        headers={"Server-Timing": server_timing(outcome.stats)},
    )

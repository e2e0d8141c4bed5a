"""The task functions a worker runs, the warm-up, and the wrapper that turns a task's result
or error into an :class:`~app.workers.protocol.Outcome` (JSON bytes written by orjson)."""

from __future__ import annotations

import ctypes
import logging
import os
import signal
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import orjson

from app.core.errors import ProblemError, internal_error
from app.core.logging import request_id_var
from app.schemas.plan import PlanRequest
from app.services.direct import run_simulate
from app.services.exports import run_export
from app.services.inverse import run_inverse
from app.services.planning import build_plan_task, run_plan
from app.services.track import run_track
from app.workers.protocol import Outcome, Task, WorkerConfig
from planners import warm_up as build_structures
from planners.envelope import envelope_limits

log = logging.getLogger("app.worker")

TaskFn = Callable[[Any, float, WorkerConfig], tuple[dict[str, Any], dict[str, Any]]]

#: orjson options: NumPy arrays written natively (float32 columns keep their short form)
JSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def _sleep(payload: Any, time_limit: float, config: WorkerConfig) -> tuple[dict[str, Any], Any]:
    """Test task: hold the worker for ``payload`` seconds."""
    seconds = float(payload)
    time.sleep(seconds)
    return {"slept": seconds}, {}


def _alloc(payload: Any, time_limit: float, config: WorkerConfig) -> tuple[dict[str, Any], Any]:
    """Test task: hold ``payload`` MB of touched memory for a second (the memory watch)."""
    block = np.ones(int(float(payload) * 1e6 / 8))
    time.sleep(1.0)
    return {"allocated_mb": float(block.nbytes) / 1e6}, {}


def _crash(payload: Any, time_limit: float, config: WorkerConfig) -> tuple[dict[str, Any], Any]:
    """Test task: die like a native crash (``segfault``), an OOM kill (``kill``) or exit."""
    how = str(payload)
    if how == "segfault":
        ctypes.string_at(0)  # reads address 0: SIGSEGV
    if how == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    os._exit(3)


TASKS: dict[str, TaskFn] = {
    "plan": run_plan,
    "export": run_export,
    "simulate": run_simulate,
    "inverse": run_inverse,
    "track": run_track,
}
TEST_TASKS: dict[str, TaskFn] = {"sleep": _sleep, "crash": _crash, "alloc": _alloc}


def outcome_of(task: Task, config: WorkerConfig) -> Outcome:
    """Run one task and wrap its result or error in an outcome; never raises (errors become
    problem outcomes, logged with the request id)."""
    token = request_id_var.set(task.request_id)
    t0 = time.perf_counter()
    try:
        fn = TASKS.get(task.kind) or (
            TEST_TASKS.get(task.kind) if config.enable_test_tasks else None
        )
        if fn is None:
            raise internal_error(f"unknown task kind {task.kind!r}")
        body, stats = fn(task.payload, task.time_limit, config)
        t1 = time.perf_counter()
        data = orjson.dumps(body, option=JSON_OPTIONS)
        t2 = time.perf_counter()
        stats = dict(stats)
        stats.update(worker_seconds=t2 - t0, encode_seconds=t2 - t1, bytes=len(data))
        return Outcome(body=data, stats=stats)
    except ProblemError as exc:
        stats = dict(exc.stats)
        stats["worker_seconds"] = time.perf_counter() - t0
        if exc.status >= 500:
            log.error("task failed", extra={"kind": task.kind, "detail": exc.detail})
        return Outcome(problem=exc.body(), headers=exc.headers, stats=stats)
    except Exception:
        log.exception("task raised", extra={"kind": task.kind})
        stats = {"worker_seconds": time.perf_counter() - t0}
        return Outcome(problem=internal_error().body(), stats=stats)
    finally:
        request_id_var.reset(token)


#: the tiny plan every worker solves before it takes requests (readiness)
WARMUP_REQUEST: dict[str, Any] = {
    "waypoints": [{"x": 0.0, "y": 0.0}, {"x": 1.0, "y": 0.0}],
    "limits": {"motor_torque": 0.6, "speed": 1.0},
    "objective": "time",
    "currents": {"output_period": 0.05},
}


def warm_up(config: WorkerConfig) -> dict[str, Any]:
    """Solve the tiny plan (builds its solver, compiles the SRM kernels), build the planner's
    NLPs and compute the torque-speed envelopes of the profiles' motors: readiness info."""
    t0 = time.perf_counter()
    ok = False
    try:
        task = build_plan_task(PlanRequest.model_validate(WARMUP_REQUEST))
        outcome = outcome_of(Task("plan", task, time_limit=120.0, request_id="warmup"), config)
        ok = outcome.ok
        if not ok:
            log.error("warm-up plan failed", extra={"problem": outcome.problem})
    except Exception:
        log.exception("warm-up raised")
    t1 = time.perf_counter()
    built = 0
    if ok:
        try:
            # the NLPs of every span size for the common families: requests only solve
            built = build_structures(resident_bytes=config.resident_heap)
        except Exception:
            log.exception("building the planner's NLPs raised")
    t2 = time.perf_counter()
    if ok and config.profile_motors:
        for motor in config.profile_motors:
            try:
                envelope_limits(motor)  # memoised per motor (model.srm.envelope)
            except Exception:
                log.exception("a profile motor's torque-speed envelope raised")
    return {
        "warmup_ok": ok,
        "warmup_seconds": time.perf_counter() - t0,
        "prebuilt_nlps": built,
        "prebuild_seconds": t2 - t1,
        "profile_envelopes": len(config.profile_motors),
        "envelope_seconds": time.perf_counter() - t2,
    }

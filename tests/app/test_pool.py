"""The worker pool on its own: crashes are replaced, hung workers killed, admission bounded."""

from __future__ import annotations

import asyncio
import os
import signal
import time
from collections.abc import Awaitable, Callable
from typing import Any

import orjson
import pytest

from app.workers.pool import (
    OverloadedError,
    PoolClosedError,
    WorkerCrashedError,
    WorkerPool,
    WorkerTimeoutError,
)
from app.workers.protocol import Task, WorkerConfig

CONFIG = WorkerConfig(warmup=False, enable_test_tasks=True, log_level="warning")


def with_pool(
    size: int, queue: int, body: Callable[[WorkerPool], Awaitable[Any]], warmup: bool = False
) -> Any:
    async def main() -> Any:
        config = WorkerConfig(warmup=warmup, enable_test_tasks=True, log_level="warning")
        pool = WorkerPool(size, queue, config, startup_timeout=120)
        await pool.start()
        try:
            assert await pool.wait_ready(120)
            # every worker up, not just the first (a busy machine starts them seconds apart)
            assert await _until(lambda: pool.workers_ready == size, 120)
            return await body(pool)
        finally:
            await pool.close()

    return asyncio.run(main())


async def _until(condition: Callable[[], bool], timeout: float) -> bool:
    """Poll ``condition`` every 10 ms until it holds; False after ``timeout`` [s]."""
    deadline = time.perf_counter() + timeout
    while not condition():
        if time.perf_counter() > deadline:
            return False
        await asyncio.sleep(0.01)
    return True


def sleep(seconds: float) -> Task:
    return Task("sleep", seconds, time_limit=10)


def test_crashing_worker_is_replaced_and_only_its_task_fails() -> None:
    async def body(pool: WorkerPool) -> None:
        before = pool.pids()
        for how in ("segfault", "kill", "exit"):
            with pytest.raises(WorkerCrashedError):
                await pool.submit(Task("crash", how), hard_timeout=60)
            out = await pool.submit(sleep(0.0), hard_timeout=60)
            assert out.ok and orjson.loads(out.body or b"") == {"slept": 0.0}
        assert pool.stats.crashes == 3
        assert pool.stats.restarts == 3
        assert set(pool.pids()).isdisjoint(before)

    with_pool(1, 0, body)


def test_hung_worker_is_killed_at_the_hard_timeout() -> None:
    async def body(pool: WorkerPool) -> None:
        t0 = time.perf_counter()
        with pytest.raises(WorkerTimeoutError):
            await pool.submit(sleep(60.0), hard_timeout=0.5)
        assert time.perf_counter() - t0 < 5.0
        out = await pool.submit(sleep(0.0), hard_timeout=60)
        assert out.ok
        assert pool.stats.timeouts == 1

    with_pool(1, 0, body)


def test_admission_is_bounded_and_refusal_is_immediate() -> None:
    async def body(pool: WorkerPool) -> None:
        held = [asyncio.create_task(pool.submit(sleep(3.0), hard_timeout=60)) for _ in range(3)]
        assert await _until(lambda: pool.busy == 2 and pool.queued == 1, 2.0)
        t0 = time.perf_counter()
        with pytest.raises(OverloadedError):
            await pool.submit(sleep(0.0), hard_timeout=60)
        # refused at once, not after the held tasks (3 s)
        assert time.perf_counter() - t0 < 0.5
        outs = await asyncio.gather(*held)
        assert all(o.ok for o in outs)
        assert pool.stats.rejected == 1
        assert (await pool.submit(sleep(0.0), hard_timeout=60)).ok

    with_pool(2, 1, body)


def test_worker_that_dies_idle_does_not_fail_the_next_task() -> None:
    async def body(pool: WorkerPool) -> None:
        (pid,) = pool.pids()
        os.kill(pid, signal.SIGKILL)
        await asyncio.sleep(0.2)
        out = await pool.submit(sleep(0.0), hard_timeout=60)
        assert out.ok
        assert pool.pids() != [pid]

    with_pool(1, 0, body)


def test_close_fails_queued_jobs() -> None:
    async def main() -> None:
        pool = WorkerPool(1, 2, CONFIG, startup_timeout=120)
        await pool.start()
        assert await pool.wait_ready(120)
        jobs = [asyncio.create_task(pool.submit(sleep(0.5), hard_timeout=60)) for _ in range(3)]
        await asyncio.sleep(0.1)
        await pool.close()
        results = await asyncio.gather(*jobs, return_exceptions=True)
        assert any(isinstance(r, PoolClosedError) for r in results)
        with pytest.raises(PoolClosedError):
            await pool.submit(sleep(0.0), hard_timeout=60)

    asyncio.run(main())


def test_warm_up_solves_a_tiny_plan_before_ready() -> None:
    async def body(pool: WorkerPool) -> None:
        assert pool.ready and pool.workers_ready == 1

    with_pool(1, 0, body, warmup=True)

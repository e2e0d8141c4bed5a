"""A fixed pool of worker processes with bounded admission, driven from the event loop.

Why not ``concurrent.futures.ProcessPoolExecutor``: one worker that dies (a segfault in
native code, the OOM killer) breaks that executor for good (``BrokenProcessPool``); here a
dead worker is replaced and only the request it held fails.

How it works:

- At start-up ``size`` processes are started with the ``spawn`` method (no inherited locks
  or threads; CasADi solvers are built inside each worker and never pickled). Each one warms
  up with a tiny plan and reports ready; the pool is *ready* once one of them has.
- Each worker has a *slot* in the service process: a coroutine that takes jobs from one
  shared FIFO queue and talks to its worker over two pipes attached to the event loop as
  asyncio transports (:mod:`app.workers.channel`), so nothing in the service ever blocks on
  a worker and no thread sits in between.
- Admission: at most ``size + queue_size`` jobs are admitted (running or queued); one more is
  refused at once with :class:`OverloadedError` (the API answers 503 with ``Retry-After``).
- Each job has a hard timeout (the solver's own time limit plus a grace). A worker that dies
  while it holds a job fails that job with :class:`WorkerCrashedError`; one that exceeds the hard
  timeout is killed and fails it with :class:`WorkerTimeoutError`. Either way a fresh worker is
  started in its slot (with a back-off if workers keep dying during start-up).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import multiprocessing as mp
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.process import BaseProcess
from typing import Any

from app.workers.channel import ServiceEnd, channel_pair
from app.workers.protocol import Outcome, Task, WorkerConfig
from app.workers.worker import worker_main

log = logging.getLogger("app.pool")

START_METHOD = "spawn"
#: native thread pools limited to one thread per worker (the pool is the parallelism). Set
#: in the environment the workers are started with: a spawned worker loads NumPy's
#: OpenBLAS and Numba while it unpickles its arguments, before its own code runs, and they
#: read these variables as they load.
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
MEMORY_POLL = 0.1  # s: how often a busy worker's resident memory is read (with a limit)
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def resident_memory(pid: int | None) -> int:
    """Resident memory of process ``pid`` [bytes] (from /proc; 0 if it is gone)."""
    if pid is None:
        return 0
    try:
        with open(f"/proc/{pid}/statm", "rb") as f:
            return int(f.read().split()[1]) * _PAGE
    except (OSError, ValueError, IndexError):
        return 0


MAX_BACKOFF = 30.0  # s: longest pause between restarts of a slot whose workers keep dying


class PoolError(Exception):
    """Base of the pool's errors."""


class OverloadedError(PoolError):
    """Every worker is busy and the queue is full."""


class WorkerCrashedError(PoolError):
    """The worker running the job died (its exit code is in the message)."""


class WorkerTimeoutError(PoolError):
    """The worker did not answer within the job's hard timeout and was killed."""


class PoolClosedError(PoolError):
    """The pool is shutting down."""


class WorkerMemoryError(PoolError):
    """The worker running the job went over the memory limit and was replaced."""

    def __init__(self, limit: int, rss: int) -> None:
        super().__init__(f"worker resident memory {rss} bytes over the limit of {limit}")
        self.limit = limit
        self.rss = rss


@dataclass
class _Job:
    task: Task
    hard_timeout: float
    future: asyncio.Future[Outcome]
    enqueued: float = field(default_factory=time.perf_counter)
    started: float = 0.0
    #: the worker's resident memory when the memory watch killed it [bytes]
    memory_killed: int = 0


@dataclass
class _Slot:
    index: int
    process: BaseProcess | None = None
    conn: ServiceEnd | None = None
    ready: bool = False
    busy: bool = False
    warm: bool = False
    starts: int = 0
    info: dict[str, Any] = field(default_factory=dict)
    job: _Job | None = None


def _job_context(slot: _Slot, job: _Job) -> dict[str, Any]:
    """The log fields that name a job and the worker that held it."""
    return {
        "slot": slot.index,
        "pid": None if slot.process is None else slot.process.pid,
        "kind": job.task.kind,
        "request_id": job.task.request_id,
    }


@dataclass
class PoolStats:
    """Counters since start (read by the metrics)."""

    restarts: int = 0
    crashes: int = 0
    timeouts: int = 0
    rejected: int = 0
    completed: int = 0
    memory_kills: int = 0
    #: the largest resident memory a worker reached while running a job [bytes] (sampled
    #: with the memory limit only)
    peak_rss: int = 0


class WorkerPool:
    """``size`` worker processes behind a queue of at most ``queue_size`` waiting jobs.

    Args:
        size: number of worker processes.
        queue_size: jobs allowed to wait for a worker.
        config: passed to each worker.
        startup_timeout: time a worker may take to start and warm up [s].
        on_job_done: called in the event loop with each job's (task, outcome or None,
            queue wait [s]).
    """

    def __init__(
        self,
        size: int,
        queue_size: int,
        config: WorkerConfig,
        *,
        startup_timeout: float = 600.0,
        on_job_done: Callable[[Task, Outcome | None, float], None] | None = None,
    ) -> None:
        if size < 1:
            raise ValueError("a pool needs at least one worker")
        self.size = size
        self.queue_size = queue_size
        self.config = config
        self.startup_timeout = startup_timeout
        self.stats = PoolStats()
        self._on_job_done = on_job_done
        self._ctx = mp.get_context("spawn")
        self._queue: asyncio.Queue[_Job] = asyncio.Queue()
        self._slots = [_Slot(i) for i in range(size)]
        self._runners: list[asyncio.Task[None]] = []
        self._inflight = 0
        self._closed = False
        self._draining = False
        self._idle = asyncio.Event()
        self._idle.set()
        self._ready = asyncio.Event()

    # ---- state ------------------------------------------------------------------------
    @property
    def capacity(self) -> int:
        """Jobs admitted at most (running + queued)."""
        return self.size + self.queue_size

    @property
    def inflight(self) -> int:
        """Jobs admitted and not finished."""
        return self._inflight

    @property
    def busy(self) -> int:
        """Workers running a job."""
        return sum(1 for s in self._slots if s.busy)

    @property
    def queued(self) -> int:
        """Jobs waiting for a worker."""
        return self._queue.qsize()

    @property
    def workers_ready(self) -> int:
        """Workers started, warmed up and serving."""
        return sum(1 for s in self._slots if s.ready)

    @property
    def ready(self) -> bool:
        """A tiny plan has solved in the pool, a worker serves and the pool is open (and not
        draining)."""
        return (
            self._ready.is_set()
            and not self._closed
            and not self._draining
            and self.workers_ready > 0
        )

    @property
    def draining(self) -> bool:
        """The pool finishes what it admitted and admits nothing new (see :meth:`drain`)."""
        return self._draining

    def drain(self) -> None:
        """Admit no new job (``submit`` raises :class:`PoolClosedError`, the pool stops being
        ready); the admitted ones run to their end. :meth:`wait_idle` waits for them."""
        self._draining = True

    async def wait_idle(self, timeout: float | None = None) -> bool:
        """Wait until no admitted job is left; False on timeout."""
        return await _wait_set(self._idle, timeout)

    def pids(self) -> list[int]:
        """Process ids of the live workers."""
        return [
            int(s.process.pid)
            for s in self._slots
            if s.process is not None and s.process.pid is not None and s.process.is_alive()
        ]

    async def wait_ready(self, timeout: float | None = None) -> bool:
        """Wait until the pool is ready; False on timeout."""
        return await _wait_set(self._ready, timeout)

    # ---- life cycle -------------------------------------------------------------------
    async def start(self) -> None:
        """Start the slots; workers start and warm up in the background."""
        for name in THREAD_ENV:
            os.environ.setdefault(name, "1")  # inherited by the workers (THREAD_ENV)
        self._runners = [
            asyncio.create_task(self._run_slot(slot), name=f"pool-slot-{slot.index}")
            for slot in self._slots
        ]

    async def close(self, timeout: float = 5.0) -> None:
        """Stop accepting jobs, fail the queued ones, stop the workers."""
        self._closed = True
        for runner in self._runners:
            runner.cancel()
        for runner in self._runners:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await runner
        for slot in self._slots:
            if slot.job is not None:
                self._fail(slot.job, PoolClosedError("the service is shutting down"))
        while not self._queue.empty():
            job = self._queue.get_nowait()
            if not job.future.done():
                job.future.set_exception(PoolClosedError("the service is shutting down"))
        await asyncio.gather(*(self._stop_worker(slot, timeout) for slot in self._slots))

    # ---- jobs -------------------------------------------------------------------------
    async def submit(self, task: Task, hard_timeout: float) -> Outcome:
        """Run ``task`` in a worker; raises :class:`OverloadedError` at once when full."""
        if self._closed or self._draining:
            raise PoolClosedError("the service is shutting down")
        if self._inflight >= self.capacity:
            self.stats.rejected += 1
            raise OverloadedError(f"all {self.size} workers busy and {self.queue_size} queued")
        loop = asyncio.get_running_loop()
        job = _Job(task, hard_timeout, loop.create_future())
        self._inflight += 1
        self._idle.clear()
        try:
            self._queue.put_nowait(job)
            return await job.future
        finally:
            self._inflight -= 1
            if self._inflight == 0:
                self._idle.set()
            if not job.future.done():
                job.future.cancel()

    # ---- slots ------------------------------------------------------------------------
    async def _run_slot(self, slot: _Slot) -> None:
        backoff = 0.5
        while not self._closed:
            if slot.process is None or not slot.process.is_alive() or not slot.ready:
                ok = await self._start_worker(slot)
                if not ok:
                    await asyncio.sleep(backoff)
                    backoff = min(2 * backoff, MAX_BACKOFF)
                    continue
                backoff = 0.5
            job = await self._queue.get()
            if job.future.done():  # the caller went away while it waited
                continue
            while not self._closed and (slot.process is None or not slot.process.is_alive()):
                # the worker died while idle: the job never ran, so give it a fresh one
                if not await self._start_worker(slot):
                    await asyncio.sleep(backoff)
                    backoff = min(2 * backoff, MAX_BACKOFF)
            await self._run_job(slot, job)

    async def _start_worker(self, slot: _Slot) -> bool:
        await self._stop_worker(slot, 1.0)
        parent, child = channel_pair(self._ctx)
        proc = self._ctx.Process(
            target=worker_main,
            args=(child, slot.index, self.config),
            name=f"srm-worker-{slot.index}",
            daemon=True,
        )
        await asyncio.to_thread(proc.start)
        child.close()
        await parent.open()
        slot.process, slot.conn = proc, parent
        slot.starts += 1
        if slot.starts > 1:
            self.stats.restarts += 1
        try:
            msg = await asyncio.wait_for(parent.recv(), self.startup_timeout)
        except (TimeoutError, EOFError, OSError) as exc:
            log.error(
                "worker failed to start",
                extra={"slot": slot.index, "error": type(exc).__name__, "exitcode": proc.exitcode},
            )
            await self._stop_worker(slot, 1.0)
            return False
        if not (isinstance(msg, tuple) and msg and msg[0] == "ready"):
            await self._stop_worker(slot, 1.0)
            return False
        slot.info = dict(msg[1]) if len(msg) > 1 and isinstance(msg[1], dict) else {}
        slot.ready = True
        slot.warm = bool(slot.info.get("warmup_ok", False))
        if slot.warm:
            self._ready.set()
        log.info("worker started", extra={"slot": slot.index, "pid": proc.pid, **slot.info})
        return True

    @staticmethod
    async def _roundtrip(conn: ServiceEnd, task: Task) -> Outcome:
        conn.send(task)
        outcome = await conn.recv()
        if not isinstance(outcome, Outcome):
            raise EOFError("unexpected message from the worker")
        return outcome

    async def _run_job(self, slot: _Slot, job: _Job) -> None:
        assert slot.conn is not None and slot.process is not None
        slot.busy = True
        slot.job = job
        job.started = time.perf_counter()
        wait = job.started - job.enqueued
        outcome: Outcome | None = None
        watch = (
            asyncio.create_task(self._watch_memory(slot.process, job))
            if self.config.worker_memory > 0
            else None
        )
        try:
            outcome = await asyncio.wait_for(self._roundtrip(slot.conn, job.task), job.hard_timeout)
        except asyncio.CancelledError:
            self._fail(job, PoolClosedError("the service is shutting down"))
            raise
        except TimeoutError:
            self.stats.timeouts += 1
            log.error(
                "worker exceeded the hard timeout; killed",
                extra={**_job_context(slot, job), "timeout": job.hard_timeout},
            )
            await self._stop_worker(slot, 0.0)
            self._fail(job, WorkerTimeoutError(f"no answer within {job.hard_timeout:.4g} s"))
        except (EOFError, OSError, BrokenPipeError):
            await asyncio.to_thread(slot.process.join, 1.0)
            slot.ready = False
            if job.memory_killed:
                self.stats.memory_kills += 1
                log.error(
                    "worker over its memory limit; killed",
                    extra={
                        **_job_context(slot, job),
                        "rss": job.memory_killed,
                        "limit": self.config.worker_memory,
                    },
                )
                self._fail(job, WorkerMemoryError(self.config.worker_memory, job.memory_killed))
            else:
                code = slot.process.exitcode
                self.stats.crashes += 1
                log.error(
                    "worker died while running a task",
                    extra={**_job_context(slot, job), "exitcode": code},
                )
                self._fail(job, WorkerCrashedError(f"worker exited with code {code}"))
        else:
            self.stats.completed += 1
            outcome.stats["queue_seconds"] = wait
            if not job.future.done():
                job.future.set_result(outcome)
        finally:
            if watch is not None:
                watch.cancel()
            slot.busy = False
            slot.job = None
            if self._on_job_done is not None:
                try:
                    self._on_job_done(job.task, outcome, wait)
                except Exception:
                    log.exception("job callback failed")

    async def _watch_memory(self, proc: BaseProcess, job: _Job) -> None:
        """Sample the worker's resident memory every MEMORY_POLL s while it runs ``job``;
        over the limit, kill it (the job then fails with :class:`WorkerMemoryError`)."""
        limit = self.config.worker_memory
        while True:
            await asyncio.sleep(MEMORY_POLL)
            rss = resident_memory(proc.pid)
            self.stats.peak_rss = max(self.stats.peak_rss, rss)
            if rss > limit and proc.is_alive():
                job.memory_killed = rss
                with contextlib.suppress(OSError):
                    proc.kill()
                return

    @staticmethod
    def _fail(job: _Job, exc: PoolError) -> None:
        if not job.future.done():
            job.future.set_exception(exc)

    async def _stop_worker(self, slot: _Slot, timeout: float) -> None:
        """Stop the slot's worker: ask (if idle), then SIGTERM, then SIGKILL."""
        proc, conn = slot.process, slot.conn
        slot.ready = False
        slot.process, slot.conn = None, None
        if proc is not None:
            if proc.is_alive() and timeout > 0 and conn is not None and not slot.busy:
                with contextlib.suppress(OSError):
                    conn.send(None)
            await asyncio.to_thread(self._end_process, proc, timeout)
        if conn is not None:
            conn.close()

    @staticmethod
    def _end_process(proc: BaseProcess, timeout: float) -> None:
        """Wait, then terminate, then kill (blocking; run in a thread)."""
        if timeout > 0:
            proc.join(timeout)
        if proc.is_alive():
            proc.terminate()
            proc.join(max(timeout, 1.0))
        if proc.is_alive():
            proc.kill()
            proc.join(5.0)
        with contextlib.suppress(ValueError):
            proc.close()


async def _wait_set(event: asyncio.Event, timeout: float | None) -> bool:
    """Wait until ``event`` is set; False when ``timeout`` [s] passes first."""
    try:
        await asyncio.wait_for(event.wait(), timeout)
    except TimeoutError:
        return False
    return True

"""The main loop of one worker process (started with the ``spawn`` method).

A worker owns its CasADi solvers (built on first use and cached by structure in the
planner's process-wide cache; CasADi objects never cross a process boundary) and the SRM
kernels it compiles. It warms up with a tiny plan, reports ``("ready", info)`` and then
answers one :class:`~app.workers.protocol.Task` at a time until it receives ``None`` or its
pipe closes.
"""

from __future__ import annotations

import gc
import logging
import os
import signal

from app.core.logging import configure_logging
from app.workers.channel import WorkerEnd
from app.workers.protocol import WorkerConfig


def worker_main(conn: WorkerEnd, worker_id: int, config: WorkerConfig) -> None:
    """Entry point of a worker process (its native thread pools are limited to one thread
    by the environment the pool starts it with, :data:`app.workers.pool.THREAD_ENV`)."""
    # Ctrl-C in a terminal reaches the whole process group: the service process stops the
    # workers itself, so they ignore SIGINT and keep SIGTERM's default.
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    configure_logging(config.log_level)
    # imported here, after the thread variables are set: the task modules load SciPy, whose
    # own OpenBLAS reads OPENBLAS_NUM_THREADS as it loads (the service process, which imports
    # this module for worker_main, never needs the task functions)
    from app.workers.tasks import outcome_of, warm_up

    log = logging.getLogger("app.worker")
    info = warm_up(config) if config.warmup else {"warmup_ok": True, "warmup_seconds": 0.0}
    # the modules, solvers and kernels loaded so far live as long as the process: keep them
    # out of the cyclic collector's scans so that a collection during a request stays short
    gc.collect()
    gc.freeze()
    info["pid"] = os.getpid()
    info["worker_id"] = worker_id
    log.info("worker ready", extra=info)
    conn.send(("ready", info))
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            break
        if task is None:
            break
        outcome = outcome_of(task, config)
        try:
            conn.send(outcome)
        except (BrokenPipeError, OSError):
            break
    conn.close()

"""The HTTP server: uvicorn, with a shutdown that loses no request (see docs/deploy.md).

uvicorn's own answer to SIGTERM closes the listening socket at once, gives the requests in
flight ``timeout_graceful_shutdown`` seconds, then cancels them (a plain-text 500) and
re-raises the signal (the process dies by it, not with 0). A plan may run for the solver's
time limit and more, so here the first SIGTERM (or SIGINT) starts a *drain* instead:

1. the worker pool admits nothing new: new work is answered 503 ``overloaded`` with
   ``Retry-After`` and ``Connection: close`` (a balancer retries it on another replica),
   ``GET /readyz`` answers 503 ``draining`` (the balancer stops sending), the listening
   socket stays open so that both can be said;
2. every request already admitted (running or queued) runs to its end and is answered as
   usual, for at most ``drain_timeout`` seconds (the longest hard timeout of a task: the
   solver time-limit cap, the currents allowance and the grace);
3. ``linger`` seconds more (1 s) for a last health check and metrics scrape, then uvicorn's
   ordinary shutdown: the socket closes, idle keep-alive connections close, the pool stops
   its workers, and the process exits 0.

A second SIGINT (Ctrl+C) forces the exit.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import signal
import threading
from collections.abc import Generator
from types import FrameType
from typing import Any

import uvicorn

log = logging.getLogger("app.server")

HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class DrainingServer(uvicorn.Server):
    """``uvicorn.Server`` whose shutdown drains the app's worker pool first (module doc).

    Args:
        config: the uvicorn configuration (its app is ``app``).
        app: the application; its ``state.pool`` is drained.
        drain_timeout: longest wait for the admitted requests [s].
        linger: seconds the socket stays open after the drain.
    """

    def __init__(
        self, config: uvicorn.Config, app: Any, drain_timeout: float, linger: float = 1.0
    ) -> None:
        super().__init__(config)
        self._app = app
        self._drain_timeout = drain_timeout
        self._linger = linger
        self._drain_task: asyncio.Task[None] | None = None
        self.drained: bool | None = None  #: whether the drain finished in time (None: no drain)

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        if self._drain_task is not None:
            if sig == signal.SIGINT:
                self.force_exit = True
                self.should_exit = True
            return
        loop = asyncio.get_event_loop()
        self._drain_task = loop.create_task(self._drain(signal.Signals(sig).name))

    async def _drain(self, name: str) -> None:
        pool = getattr(self._app.state, "pool", None)
        if pool is None:
            self.should_exit = True
            return
        log.info(
            "draining",
            extra={"signal": name, "inflight": pool.inflight, "timeout": self._drain_timeout},
        )
        pool.drain()
        self.drained = await pool.wait_idle(self._drain_timeout)
        log.info("drained" if self.drained else "drain timed out", extra={"signal": name})
        # a last moment for the balancer's health check and a metrics scrape to see the end
        await asyncio.sleep(self._linger)
        self.should_exit = True

    @contextlib.contextmanager
    def capture_signals(self) -> Generator[None, None, None]:
        """Install :meth:`handle_exit` for SIGINT and SIGTERM; unlike uvicorn, do not raise
        the signal again after the shutdown: a drained shutdown exits 0."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        original = {sig: signal.signal(sig, self.handle_exit) for sig in HANDLED_SIGNALS}
        try:
            yield
        finally:
            for sig, handler in original.items():
                signal.signal(sig, handler)

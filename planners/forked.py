"""A forked copy of this process that runs some of a plan's independent solves beside it.

A long route's windows, and the junctions that stitch them (:mod:`planners.solve`), are
independent NLP solves. CasADi holds Python's GIL for the whole of an IPOPT call, so threads
cannot run two of them at once; a helper process can. The helper is a ``fork`` of the
process at the moment the plan needs it, so it already holds everything the solves use (the
problem, the guess, the built solvers of the transcription cache, the compiled interval
functions): no start-up, no warm-up, nothing but the tasks and their outcomes crosses the
pipes (pickled, length-prefixed).

Failure is never the plan's: :meth:`Helper.results` returns None when the helper dies,
answers garbage or misses the deadline, and the caller then solves everything itself. The
helper dies with its parent (``PR_SET_PDEATHSIG``), exits when its task pipe closes, and is
killed by :meth:`Helper.close` if it is still running. A process with more than one thread
does not fork (:func:`can_fork`): a lock another thread held at the fork would stay locked
in the copy.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import os
import pickle
import select
import signal
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

_HEADER = struct.Struct("<Q")
#: PR_SET_PDEATHSIG of prctl(2)
_PR_SET_PDEATHSIG = 1
#: a result larger than this [bytes] is garbage (a window's outcome is about 0.3 MB)
MAX_RESULT_BYTES = 1 << 30
#: F_SETPIPE_SZ of fcntl(2), and the task pipe's capacity asked for [bytes]
_F_SETPIPE_SZ = 1031
TASK_PIPE_BYTES = 1 << 20


#: times :func:`idle_cores` reads the running count, and the pause between reads [s]
IDLE_READS = 3
IDLE_READ_PAUSE = 5e-4


def idle_cores(reads: int = IDLE_READS, pause: float = IDLE_READ_PAUSE) -> int:
    """Cores this process may use that nothing else runs on right now: the cores of its
    affinity mask minus the other runnable tasks of the machine (the running count of
    ``/proc/loadavg``, which counts this thread too); 0 where that cannot be read.

    The count is an instant's: a task that runs for a millisecond (a shell, a kernel
    thread) makes one read see a busy core (12 of 2000 reads 1 ms apart on an idle
    2-core machine). So it is read up to ``reads`` times, ``pause`` seconds apart, and the
    most idle cores seen count; a core that another task keeps busy is busy at every read.
    """
    try:
        cores = len(os.sched_getaffinity(0))
    except (OSError, AttributeError):
        return 0
    best = 0
    for attempt in range(max(1, reads)):
        if attempt:
            time.sleep(pause)
        try:
            with open("/proc/loadavg", encoding="ascii") as f:
                running = int(f.read().split()[3].split("/")[0])
        except (OSError, ValueError, IndexError):
            return 0
        best = max(best, cores - running)
        if best >= cores - 1:
            break  # nothing else runs: no read can see more
    return best


def can_fork() -> bool:
    """Whether this process may fork a helper: POSIX fork exists and only this thread runs."""
    return hasattr(os, "fork") and threading.active_count() == 1


def _die_with_parent(parent: int) -> None:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


#: what a reader keeps writing while it waits: a non-blocking fd and the bytes still to go
Outgoing = tuple[int, bytearray]


def _read_exactly(
    fd: int, n: int, deadline: float | None, outgoing: Outgoing | None = None
) -> bytes | None:
    """``n`` bytes from ``fd``, or None at end of file or when ``deadline`` (a
    ``time.perf_counter()`` value) passes. While it waits it goes on writing ``outgoing``:
    each side of the pair of pipes reads a message whole while the other may be waiting to
    write the rest of one, so a reader that stopped writing meanwhile could wait for a
    writer that waits for it (a parent reading a result while its helper reads the task
    the parent has not finished sending)."""
    chunks: list[bytes] = []
    while n > 0:
        left = None if deadline is None else deadline - time.perf_counter()
        if left is not None and left <= 0:
            return None
        writing = [outgoing[0]] if outgoing is not None and outgoing[1] else []
        readable, writable, _ = select.select([fd], writing, [], left)
        if writable and outgoing is not None:
            try:
                _flush(*outgoing)
            except OSError:  # the other side is gone: the read below sees its end
                outgoing = None
        if not readable:
            continue  # written, or the deadline passed (checked above)
        chunk = os.read(fd, min(n, 1 << 20))
        if not chunk:
            return None
        chunks.append(chunk)
        n -= len(chunk)
    return b"".join(chunks)


def _message(obj: Any) -> bytes:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    return _HEADER.pack(len(data)) + data


def _receive(fd: int, deadline: float | None, outgoing: Outgoing | None = None) -> tuple[bool, Any]:
    """(True, object) or (False, None) at end of file, a deadline or garbage; ``outgoing``
    is written meanwhile (:func:`_read_exactly`)."""
    head = _read_exactly(fd, _HEADER.size, deadline, outgoing)
    if head is None:
        return False, None
    (size,) = _HEADER.unpack(head)
    if size > MAX_RESULT_BYTES:
        return False, None
    data = _read_exactly(fd, size, deadline, outgoing)
    if data is None:
        return False, None
    try:
        return True, pickle.loads(data)
    except Exception:  # a garbled message is a failed helper, not a crash
        return False, None


def _flush(fd: int, unsent: bytearray) -> None:
    """Write what ``fd`` (non-blocking) takes of ``unsent`` now."""
    while unsent:
        try:
            n = os.write(fd, unsent)
        except BlockingIOError:
            return
        del unsent[:n]


def _serve(run: Callable[[Any], Any], tasks: int, results: int) -> None:
    """The helper's loop: each task in, ``("ok", run(task))`` or ``("error", text)`` out,
    until the task pipe closes. The results go out without blocking: the parent reads them
    only when its own solves are done, and a helper blocked on a full result pipe would sit
    idle all that time."""
    os.set_blocking(results, False)
    unsent = bytearray()
    queue: deque[Any] = deque()
    while True:
        # every task already sent, without waiting; a wait only when there is nothing to do
        while True:
            waiting = not queue
            writing = [results] if unsent else []
            readable, writable, _ = select.select([tasks], writing, [], None if waiting else 0)
            if writable:
                _flush(results, unsent)
            if not readable:
                if waiting:
                    continue
                break
            ok, task = _receive(tasks, None, (results, unsent))
            if not ok:
                return
            queue.append(task)
        task = queue.popleft()
        try:
            answer: tuple[str, Any] = ("ok", run(task))
        except Exception as exc:  # reported to the parent, which solves itself
            answer = ("error", f"{type(exc).__name__}: {exc}")
        unsent += _message(answer)
        _flush(results, unsent)


class Helper:
    """A forked helper that runs ``run(task)`` for each task submitted, in order.

    ``run`` is a callable of the parent at the time of the fork (a closure over the plan's
    state is fine: the helper has a copy of it); tasks and what ``run`` returns must pickle.
    """

    def __init__(self, run: Callable[[Any], Any]) -> None:
        task_r, task_w = os.pipe()
        result_r, result_w = os.pipe()
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:  # the helper
            code = 0
            try:
                os.close(task_w)
                os.close(result_r)
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                _die_with_parent(parent)
                _serve(run, task_r, result_w)
            except BaseException:  # nothing of the parent may run in the copy
                code = 1
            finally:
                os._exit(code)
        os.close(task_r)
        os.close(result_w)
        # the parent never blocks on the task pipe: what does not fit waits in _unsent and
        # goes out while the parent waits for results (a parent blocked writing a task while
        # its helper is blocked writing a result would be a deadlock)
        os.set_blocking(task_w, False)
        with contextlib.suppress(OSError):
            fcntl.fcntl(task_w, _F_SETPIPE_SZ, TASK_PIPE_BYTES)
        self.pid = pid
        self._tasks: int | None = task_w
        self._results: int | None = result_r
        self._unsent = bytearray()
        self.pending = 0
        self.failed = False

    def _flush(self) -> None:
        if self._tasks is None:
            return
        try:
            _flush(self._tasks, self._unsent)
        except OSError:
            self.failed = True

    def submit(self, task: Any) -> None:
        """Queue ``task`` for the helper (sent at once as far as its pipe takes it)."""
        if self.failed or self._tasks is None:
            return
        self._unsent += _message(task)
        self.pending += 1
        self._flush()

    def results(self, deadline: float) -> list[Any] | None:
        """What ``run`` returned for every submitted task, in order, or None if the helper
        failed, raised or had not answered them all by ``deadline`` (``perf_counter``)."""
        out: list[Any] = []
        while self.pending and not self.failed and self._results is not None:
            left = deadline - time.perf_counter()
            if left <= 0:
                self.failed = True
                break
            writing = [self._tasks] if self._unsent and self._tasks is not None else []
            readable, writable, _ = select.select([self._results], writing, [], left)
            if writable:
                self._flush()
            if not readable:
                continue
            ok, answer = _receive(
                self._results,
                deadline,
                None if self._tasks is None else (self._tasks, self._unsent),
            )
            if not ok or not isinstance(answer, tuple) or len(answer) != 2:
                self.failed = True
                break
            self.pending -= 1
            kind, value = answer
            if kind != "ok":
                self.failed = True
                break
            out.append(value)
        return None if self.failed else out

    def close(self) -> None:
        """End the helper: close its task pipe (it exits), kill it if it is still running,
        and reap it."""
        for fd in (self._tasks, self._results):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._tasks = self._results = None
        for _ in range(50):
            try:
                pid, _status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:
                return
            if pid:
                return
            time.sleep(0.002)
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(self.pid, 0)

    def __enter__(self) -> Helper:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

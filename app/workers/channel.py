"""The message channel between the service and one worker: two OS pipes, framed pickles.

Each message is an 8-byte big-endian length and a pickle (protocol 5). One pipe carries
tasks to the worker, the other outcomes back; their buffers are raised to ``PIPE_BYTES``
(``F_SETPIPE_SZ``; at most ``/proc/sys/fs/pipe-max-size``, 1 MiB by default, for any user),
so that most answers (a plan's JSON is a few hundred KiB) are written in one system call.

- The worker uses :class:`WorkerEnd`: blocking reads and writes on its two descriptors.
- The service uses :class:`ServiceEnd` inside the event loop: asyncio pipe transports
  (``connect_read_pipe`` / ``connect_write_pipe``) assemble frames as data arrives and never
  block; no thread sits between the loop and a worker. When the worker's process ends, the
  read side sees end-of-file and a pending :meth:`ServiceEnd.recv` raises :class:`EOFError`.

The descriptors travel to a spawned worker inside :class:`multiprocessing.connection.Connection`
objects (``ctx.Pipe(duplex=False)``), which is how ``spawn`` passes descriptors; the framing
on them is this module's own.
"""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import os
import pickle
import struct
from multiprocessing.connection import Connection
from multiprocessing.context import SpawnContext
from typing import Any

PIPE_BYTES = 1 << 20
_F_SETPIPE_SZ = getattr(fcntl, "F_SETPIPE_SZ", 1031)
HEADER = struct.Struct("!Q")


def _enlarge(fd: int) -> None:
    with contextlib.suppress(OSError):
        fcntl.fcntl(fd, _F_SETPIPE_SZ, PIPE_BYTES)


def _payload(obj: Any) -> bytes:
    return pickle.dumps(obj, protocol=5)


class WorkerEnd:
    """The worker's side (blocking). ``rx`` receives tasks, ``tx`` sends outcomes."""

    def __init__(self, rx: Connection, tx: Connection) -> None:
        self._rx_conn, self._tx_conn = rx, tx

    def _read_exact(self, n: int) -> bytes:
        fd = self._rx_conn.fileno()
        buf = bytearray(n)
        view = memoryview(buf)
        got = 0
        while got < n:
            k = os.readv(fd, [view[got:]])
            if k == 0:
                raise EOFError("the service closed the channel")
            got += k
        return bytes(buf)

    def recv(self) -> Any:
        """The next message (raises EOFError when the service is gone)."""
        (n,) = HEADER.unpack(self._read_exact(HEADER.size))
        return pickle.loads(self._read_exact(n))

    def send(self, obj: Any) -> None:
        """Send one message (blocks while the pipe is full)."""
        data = _payload(obj)
        parts = [memoryview(HEADER.pack(len(data))), memoryview(data)]
        fd = self._tx_conn.fileno()
        while parts:
            k = os.writev(fd, parts)
            while parts and k >= len(parts[0]):
                k -= len(parts[0])
                parts.pop(0)
            if parts and k:
                parts[0] = parts[0][k:]

    def close(self) -> None:
        for conn in (self._rx_conn, self._tx_conn):
            with contextlib.suppress(OSError):
                conn.close()


class _EOF:
    """The end-of-file marker in a :class:`ServiceEnd`'s inbox."""


class _FrameReader(asyncio.Protocol):
    """Assembles frames from the pipe's chunks. A frame's buffer is allocated once its length
    is read and each chunk is copied into it once (a 10 MB answer arrives in about 40 chunks
    of 256 KiB: appending them to one growing buffer and slicing the frame out of it cost
    16-32 ms, against a few ms this way); pickle reads the buffer itself."""

    def __init__(self, inbox: asyncio.Queue[Any]) -> None:
        self._inbox = inbox
        self._head = bytearray()
        self._frame: bytearray | None = None
        self._got = 0

    def data_received(self, data: bytes) -> None:
        view = memoryview(data)
        while True:
            if self._frame is None:
                if not view:
                    return
                take = HEADER.size - len(self._head)
                self._head += view[:take]
                view = view[take:]
                if len(self._head) < HEADER.size:
                    return
                (need,) = HEADER.unpack(self._head)
                self._head.clear()
                self._frame = bytearray(need)
                self._got = 0
            take = min(len(self._frame) - self._got, len(view))
            self._frame[self._got : self._got + take] = view[:take]
            self._got += take
            view = view[take:]
            if self._got < len(self._frame):
                return
            frame, self._frame = self._frame, None
            try:
                self._inbox.put_nowait(pickle.loads(frame))
            except Exception:
                self._inbox.put_nowait(_EOF())
                return

    def eof_received(self) -> bool | None:
        self._inbox.put_nowait(_EOF())
        return None

    def connection_lost(self, exc: Exception | None) -> None:
        self._inbox.put_nowait(_EOF())


class ServiceEnd:
    """The service's side, used from the event loop after :meth:`open`."""

    def __init__(self, rx: Connection, tx: Connection) -> None:
        self._rx_conn, self._tx_conn = rx, tx
        self._inbox: asyncio.Queue[Any] = asyncio.Queue()
        self._rtransport: asyncio.ReadTransport | None = None
        self._wtransport: asyncio.WriteTransport | None = None
        self._eof = False

    async def open(self) -> None:
        """Attach both pipes to the running loop (after the worker has started)."""
        loop = asyncio.get_running_loop()
        rfile = os.fdopen(os.dup(self._rx_conn.fileno()), "rb", buffering=0)
        wfile = os.fdopen(os.dup(self._tx_conn.fileno()), "wb", buffering=0)
        self._rx_conn.close()
        self._tx_conn.close()
        inbox = self._inbox
        self._rtransport, _ = await loop.connect_read_pipe(lambda: _FrameReader(inbox), rfile)
        self._wtransport, _ = await loop.connect_write_pipe(asyncio.BaseProtocol, wfile)

    def send(self, obj: Any) -> None:
        """Queue one message for the worker (never blocks; raises BrokenPipeError if gone)."""
        if self._wtransport is None or self._wtransport.is_closing():
            raise BrokenPipeError("the worker's channel is closed")
        data = _payload(obj)
        self._wtransport.write(HEADER.pack(len(data)))
        self._wtransport.write(data)

    async def recv(self) -> Any:
        """The next message from the worker; EOFError once its process has ended."""
        if self._eof:
            raise EOFError("the worker's channel is closed")
        item = await self._inbox.get()
        if isinstance(item, _EOF):
            self._eof = True
            raise EOFError("the worker's channel is closed")
        return item

    def close(self) -> None:
        for transport in (self._rtransport, self._wtransport):
            if transport is not None:
                transport.close()
        for conn in (self._rx_conn, self._tx_conn):
            with contextlib.suppress(OSError):
                conn.close()


def channel_pair(ctx: SpawnContext) -> tuple[ServiceEnd, WorkerEnd]:
    """(service end, worker end); close the worker end in the service once it has started."""
    task_rx, task_tx = ctx.Pipe(duplex=False)
    result_rx, result_tx = ctx.Pipe(duplex=False)
    _enlarge(task_tx.fileno())
    _enlarge(result_tx.fileno())
    return ServiceEnd(result_rx, task_tx), WorkerEnd(task_rx, result_tx)

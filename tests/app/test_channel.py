"""The worker channel's framing: every message arrives whole and in order, however the pipe
cuts the bytes (the header split, many frames in one chunk, a frame in many chunks), and a
frame that does not unpickle ends the channel instead of raising in the event loop."""

from __future__ import annotations

import asyncio
import multiprocessing
import pickle
import threading
from typing import Any

import pytest

from app.workers.channel import _EOF, HEADER, _FrameReader, channel_pair


class _Inbox:
    def __init__(self) -> None:
        self.items: list[Any] = []

    def put_nowait(self, item: Any) -> None:
        self.items.append(item)


def _frames(messages: list[Any]) -> bytes:
    out = bytearray()
    for msg in messages:
        data = pickle.dumps(msg, protocol=5)
        out += HEADER.pack(len(data)) + data
    return bytes(out)


MESSAGES: list[Any] = [
    ("ready", {"pid": 1}),
    b"x" * 1_000_003,
    {"status": "optimal", "t": list(range(1000))},
    (),
    "last",
]


@pytest.mark.parametrize("chunk", [1, 3, 7, 8, 9, 4096, 262_144, 10**7])
def test_frames_survive_any_cut(chunk: int) -> None:
    data = _frames(MESSAGES)
    inbox = _Inbox()
    reader = _FrameReader(inbox)  # type: ignore[arg-type]
    for k in range(0, len(data), chunk):
        reader.data_received(data[k : k + chunk])
    assert inbox.items == MESSAGES


def test_a_broken_frame_ends_the_channel() -> None:
    junk = b"not a pickle"
    inbox = _Inbox()
    reader = _FrameReader(inbox)  # type: ignore[arg-type]
    reader.data_received(HEADER.pack(len(junk)) + junk + _frames(["after"]))
    assert len(inbox.items) == 1 and isinstance(inbox.items[0], _EOF)


def test_large_messages_through_the_pipes() -> None:
    """A worker end writing 12 MB answers (more than the pipe holds) in a thread; the service
    end reads them in the event loop."""
    service, worker = channel_pair(multiprocessing.get_context("spawn"))
    answers = [bytes([k]) * (12_000_000 + k) for k in range(3)]

    def work() -> None:
        for a in answers:
            worker.send(("ok", a))

    async def main() -> list[Any]:
        await service.open()
        thread = threading.Thread(target=work)
        thread.start()
        got = [await asyncio.wait_for(service.recv(), 30.0) for _ in answers]
        thread.join()
        service.close()
        return got

    try:
        got = asyncio.run(main())
    finally:
        worker.close()
    assert [g[1] for g in got] == answers

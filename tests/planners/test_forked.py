"""The forked helper of :mod:`planners.forked`: tasks in, results out in order, whatever their
size, and every way it can fail seen as a failure (never a hang, never a wrong answer)."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planners.forked import Helper, can_fork, idle_cores

pytestmark = pytest.mark.skipif(not can_fork(), reason="needs fork and a single thread")


def _square(task: Any) -> Any:
    kind, value = task
    if kind == "array":
        return value * value
    if kind == "sleep":
        time.sleep(value)
        return value
    if kind == "raise":
        raise ValueError("a task that fails")
    if kind == "die":
        os._exit(3)
    return value


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_results_come_back_in_order_and_large_payloads_do_not_deadlock() -> None:
    """20 tasks of 2 MB each way, all sent before any result is read: more than both pipes
    hold, which a blocking writer on either side would deadlock on."""
    rng = np.random.default_rng(1)
    tasks = [("array", rng.standard_normal(250_000)) for _ in range(20)]
    with Helper(_square) as helper:
        for t in tasks:
            helper.submit(t)
        time.sleep(0.2)  # the helper works and its results pile up meanwhile
        got = helper.results(time.perf_counter() + 60.0)
    assert got is not None and len(got) == len(tasks)
    for (_, x), y in zip(tasks, got, strict=True):
        np.testing.assert_array_equal(y, x * x)


def test_a_task_that_raises_fails_the_helper() -> None:
    with Helper(_square) as helper:
        helper.submit(("value", 1))
        helper.submit(("raise", None))
        assert helper.results(time.perf_counter() + 30.0) is None


def test_a_helper_that_dies_is_a_failure_not_a_hang() -> None:
    with Helper(_square) as helper:
        helper.submit(("die", None))
        t0 = time.perf_counter()
        assert helper.results(time.perf_counter() + 30.0) is None
        assert time.perf_counter() - t0 < 10.0


def test_a_late_helper_misses_its_deadline_and_is_killed() -> None:
    helper = Helper(_square)
    helper.submit(("sleep", 30.0))
    t0 = time.perf_counter()
    assert helper.results(time.perf_counter() + 0.2) is None
    assert time.perf_counter() - t0 < 5.0
    helper.close()
    assert _gone(helper.pid)


def test_a_helper_exits_when_closed() -> None:
    helper = Helper(_square)
    helper.submit(("value", 7))
    assert helper.results(time.perf_counter() + 30.0) == [7]
    helper.close()
    assert _gone(helper.pid)


def test_no_fork_while_another_thread_runs() -> None:
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not can_fork()
    finally:
        stop.set()
        t.join()
    assert can_fork()


def test_idle_cores_is_within_the_affinity_mask() -> None:
    assert 0 <= idle_cores() <= len(os.sched_getaffinity(0))


def test_idle_cores_counts_the_most_idle_of_its_reads(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A running count that is high at one read only (a task of a millisecond) does not
    hide the idle core; one that is high at every read does; an unreadable count is 0."""
    cores = len(os.sched_getaffinity(0))
    counts = iter([cores + 1, 1, 5])
    real_open = open

    def fake_open(path: Any, *args: Any, **kwargs: Any) -> Any:
        if path == "/proc/loadavg":
            f = tmp_path / "loadavg"
            f.write_text(f"0.5 0.4 0.3 {next(counts)}/300 12345\n", encoding="ascii")
            return real_open(f, *args, **kwargs)
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr("builtins.open", fake_open)
    assert idle_cores(reads=3, pause=0.0) == cores - 1  # the second read: only this thread
    counts = iter([cores + 1] * 3)
    assert idle_cores(reads=3, pause=0.0) == 0
    counts = iter(["x"])
    assert idle_cores(reads=3, pause=0.0) == 0

"""Bounded load and memory checks on a live server (marker ``load``; ``make test`` runs them).

- Load: ``LOAD_SECONDS`` (default 60 s) at a concurrency of 4x the pool size, mixed
  scenarios with the default currents; clients honour ``Retry-After``. No answer other than
  200 or 503 ``overloaded``; p50/p99 latency printed; ``/healthz`` probed throughout.
- Memory: RSS of the service (process + workers) after 1000 sequential tiny plans within
  10% of its RSS after the first 100.
"""

from __future__ import annotations

import os
import statistics
import threading
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

from tests.app.conftest import LiveServer, report, scenario, start_server, stop_server

pytestmark = pytest.mark.load

WORKERS = 2
LOAD_SECONDS = float(os.environ.get("LOAD_SECONDS", "60"))
#: the scenario mix (long-route-30 is left out: one solve there takes 10-20 s on this machine)
MIX = ("square-4m", "straight-10m", "docking", "stop-and-go", "slalom-10", "staircase-tight")
TINY = {
    "waypoints": [{"x": 0.0, "y": 0.0}, {"x": 1.0, "y": 0.0}],
    "limits": {"motor_torque": 0.6},
    "currents": False,
}


@pytest.fixture(scope="module")
def load_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    srv = start_server(
        tmp_path_factory.mktemp("load"),
        workers=WORKERS,
        queue_size=4,
        solver_time_limit=60,
        solver_time_limit_max=60,
        access_log=False,
    )
    yield srv
    stop_server(srv)


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else float("nan")


def test_load_mixed_scenarios_only_overload_refusals(load_server: LiveServer) -> None:
    concurrency = 4 * WORKERS
    deadline = time.monotonic() + LOAD_SECONDS
    lock = threading.Lock()
    ok_latency: list[float] = []
    statuses: Counter[str] = Counter()
    failures: list[str] = []
    health: list[float] = []

    def client(index: int) -> None:
        k = index
        with httpx.Client(base_url=load_server.url, timeout=180) as c:
            while time.monotonic() < deadline:
                name = MIX[k % len(MIX)]
                k += 1
                t0 = time.perf_counter()
                r = c.post("/v1/plan", json=scenario(name))
                dt = time.perf_counter() - t0
                with lock:
                    if r.status_code == 200:
                        statuses["200"] += 1
                        ok_latency.append(dt)
                    elif r.status_code == 503 and r.json().get("code") == "overloaded":
                        statuses["503 overloaded"] += 1
                    else:
                        statuses[str(r.status_code)] += 1
                        failures.append(f"{name}: {r.status_code} {r.text[:300]}")
                if r.status_code == 503:
                    time.sleep(min(float(r.headers.get("retry-after", "1")), 2.0))

    def probe() -> None:
        with httpx.Client(base_url=load_server.url, timeout=10) as c:
            while time.monotonic() < deadline:
                t0 = time.perf_counter()
                c.get("/healthz")
                health.append(time.perf_counter() - t0)
                time.sleep(0.25)

    threads = [threading.Thread(target=client, args=(i,)) for i in range(concurrency)]
    threads.append(threading.Thread(target=probe))
    t_start = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join(LOAD_SECONDS + 240)
    wall = time.perf_counter() - t_start
    report(
        f"load: {LOAD_SECONDS:.0f} s, concurrency {concurrency}, {WORKERS} workers: "
        f"{dict(statuses)}; {statuses['200'] / wall:.2f} plans/s; latency of 200s "
        f"p50 {_pct(ok_latency, 50):.2f} s, p99 {_pct(ok_latency, 99):.2f} s; "
        f"/healthz p50 {1e3 * _pct(health, 50):.1f} ms, p95 {1e3 * _pct(health, 95):.1f} ms, "
        f"max {1e3 * max(health):.1f} ms"
    )
    assert not failures, failures[:5]
    assert statuses["200"] >= 10
    assert statistics.median(health) < 0.05


def test_memory_is_flat_over_1000_sequential_plans(tmp_path: Path) -> None:
    srv = start_server(tmp_path, workers=WORKERS, access_log=False)
    try:
        rss: dict[int, int] = {}
        with httpx.Client(base_url=srv.url, timeout=60) as c:
            for i in range(1, 1001):
                r = c.post("/v1/plan", json=TINY)
                assert r.status_code == 200, r.text
                if i in (100, 500, 1000):
                    rss[i] = srv.rss_kib()
        report(
            f"memory: RSS (service + workers) after 100 plans {rss[100] / 1024:.1f} MiB, "
            f"after 500 "
            f"{rss[500] / 1024:.1f} MiB, after 1000 {rss[1000] / 1024:.1f} MiB "
            f"({100 * (rss[1000] / rss[100] - 1):+.2f}%)"
        )
        assert rss[1000] <= 1.10 * rss[100]
    finally:
        stop_server(srv)

"""Bounded work, checked before the queue: the planner's own checks and the size caps are
answered at once even when every worker is busy, and a worker over its memory limit is
replaced with the request answered as a problem."""

from __future__ import annotations

import threading
import time

import httpx
import pytest

from tests.app.conftest import LiveServer, report, scenario, start_server, stop_server


def _hold_workers(url: str, n: int, seconds: float) -> list[threading.Thread]:
    threads = [
        threading.Thread(
            target=lambda: httpx.post(f"{url}/_test/sleep?seconds={seconds}", timeout=60),
            daemon=True,
        )
        for _ in range(n)
    ]
    for th in threads:
        th.start()
    return threads


def test_planner_checks_answer_at_once_while_every_worker_is_busy(
    server: LiveServer, client: httpx.Client
) -> None:
    """Waypoints 5 mm apart: 422 naming the waypoints within 20 ms (plus a margin for a busy
    2-core machine), while both workers sleep and the queue is full."""
    threads = _hold_workers(server.url, 4, 3.0)  # 2 workers + a queue of 2
    time.sleep(0.5)
    body = {
        "waypoints": [{"x": 0, "y": 0}, {"x": 0.005, "y": 0}, {"x": 3, "y": 0}],
        "limits": {"motor_torque": 0.6},
        "currents": False,
    }
    walls = []
    for _ in range(5):
        t0 = time.perf_counter()
        r = client.post("/v1/plan", json=body)
        walls.append(time.perf_counter() - t0)
        assert r.status_code == 422, r.text
        assert r.json()["code"] == "validation_error"
        assert "closer than 0.01 m" in r.text
    # a valid plan is turned away with 503: the pool is full, so the 422s did not queue
    assert (
        client.post("/v1/plan", json={**scenario("docking"), "currents": False}).status_code == 503
    )
    for th in threads:
        th.join(30)
    best = min(walls)
    report(f"422 for waypoints 5 mm apart with every worker busy: best {best * 1e3:.1f} ms of 5")
    assert best < 0.1  # 20 ms on an idle machine; a margin for a busy one


def test_plans_too_large_for_the_caps_are_413_naming_the_field(client: httpx.Client) -> None:
    far = {
        "waypoints": [{"x": 0.0, "y": 0.0}, {"x": 9000.0, "y": 0.0}],
        "limits": {"motor_torque": 0.6, "speed": 1.0},
        "sample_period": 0.001,
        "currents": False,
    }
    r = client.post("/v1/plan", json=far)
    assert r.status_code == 413 and r.json()["code"] == "too_large"
    assert r.json()["errors"][0]["field"] == "sample_period"
    # 200 waypoints 50 m apart: 16 000 mesh intervals, over the default 10 000
    zigzag = [{"x": float(i % 2) * 50.0, "y": float(i) * 0.5} for i in range(200)]
    r = client.post(
        "/v1/plan",
        json={"waypoints": zigzag, "limits": {"motor_torque": 0.6}, "currents": False},
    )
    assert r.status_code == 413 and r.json()["errors"][0]["field"] == "waypoints"


@pytest.fixture(scope="module")
def small_memory_server(tmp_path_factory: pytest.TempPathFactory) -> LiveServer:
    srv = start_server(
        tmp_path_factory.mktemp("memory"),
        workers=1,
        enable_test_tasks=True,
        worker_memory=900_000_000,
    )
    yield srv  # type: ignore[misc]
    stop_server(srv)


def test_a_worker_over_its_memory_limit_is_replaced(small_memory_server: LiveServer) -> None:
    url = small_memory_server.url
    with httpx.Client(base_url=url, timeout=120) as c:
        r = c.post("/_test/alloc?mb=2000")
        assert r.status_code == 413, r.text
        body = r.json()
        assert body["code"] == "too_large" and body["limit"] == 900_000_000
        # a fresh worker takes the slot and serves
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and c.get("/readyz").status_code != 200:
            time.sleep(0.5)
        ok = c.post("/v1/plan", json={**scenario("straight-10m"), "currents": False})
        assert ok.status_code == 200
        metrics = c.get("/metrics").text
        assert "srm_pool_worker_memory_kills_total 1.0" in metrics
        peak = float(
            next(
                line.split()[1]
                for line in metrics.splitlines()
                if line.startswith("srm_pool_worker_peak_rss_bytes")
            )
        )
    report(
        f"worker memory limit 900 MB: a 2 GB request answered 413, peak seen {peak / 1e6:.0f} MB"
    )

"""SIGTERM drains the service: requests in flight are answered, new work is turned away with
a retryable 503, ``/readyz`` says ``draining``, and the process exits 0 (docs/deploy.md).

Tried as a new user would: one worker, ``long-route-30`` posted on a fresh
service, SIGTERM shortly after. Before the drain, the listening socket closed at once, the
plan was answered ``500`` in plain text after uvicorn's 10 s, and the process died by the
signal.
"""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.app.conftest import report, scenario, start_server, stop_server


def _post_in_thread(url: str, path: str, body: Any, out: dict[str, Any]) -> threading.Thread:
    def run() -> None:
        t0 = time.perf_counter()
        try:
            r = httpx.post(url + path, json=body, timeout=300)
            out.update(status=r.status_code, body=r.json(), ctype=r.headers["content-type"])
        except httpx.HTTPError as exc:
            out.update(error=repr(exc))
        out["seconds"] = time.perf_counter() - t0

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


def test_sigterm_answers_the_plan_in_flight_and_exits_zero(tmp_path: Path) -> None:
    srv = start_server(tmp_path, workers=1, queue_size=2, enable_test_tasks=True)
    try:
        got: dict[str, Any] = {}
        th = _post_in_thread(
            srv.url, "/v1/plan", {**scenario("long-route-30"), "currents": False}, got
        )
        time.sleep(0.3)
        held: dict[str, Any] = {}
        th2 = _post_in_thread(srv.url, "/_test/sleep?seconds=2", None, held)  # queued
        time.sleep(0.3)
        srv.process.send_signal(signal.SIGTERM)
        time.sleep(0.3)
        # draining: the socket still answers, readiness says so, new work goes elsewhere
        ready = httpx.get(srv.url + "/readyz", timeout=5)
        assert ready.status_code == 503 and ready.json()["status"] == "draining"
        assert httpx.get(srv.url + "/healthz", timeout=5).status_code == 200
        new = httpx.post(srv.url + "/_test/sleep?seconds=0.1", timeout=5)
        assert new.status_code == 503
        assert new.headers["content-type"].startswith("application/problem+json")
        assert new.json()["code"] == "overloaded"
        assert new.headers["retry-after"] == "1" and new.headers["connection"] == "close"
        th.join(120)
        th2.join(120)
        # the plan in flight and the request queued behind it were answered normally
        assert got.get("status") == 200, got
        assert got["body"]["status"] == "optimal"
        assert held.get("status") == 200, held
        code = srv.process.wait(60)
        assert code == 0, srv.log()[-2000:]
        log = srv.log()
        assert '"msg":"drained"' in log
        assert "Traceback" not in log and "CancelledError" not in log
        report(
            f"SIGTERM with a plan in flight: plan answered 200 after {got['seconds']:.2f} s, "
            f"queued request 200, new work 503 overloaded (Retry-After 1), exit code {code}"
        )
    finally:
        stop_server(srv)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_idle_service_exits_zero_at_once(tmp_path: Path, sig: signal.Signals) -> None:
    srv = start_server(tmp_path, workers=1)
    try:
        t0 = time.perf_counter()
        srv.process.send_signal(sig)
        code = srv.process.wait(30)
        assert code == 0
        assert time.perf_counter() - t0 < 15.0
    finally:
        stop_server(srv)

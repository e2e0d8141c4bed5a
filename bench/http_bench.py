"""HTTP benchmark of the service on loopback: overhead, response size, throughput scaling.

Run from the repository root: ``.venv/bin/python bench/http_bench.py`` (or ``make bench-http``;
about 3 minutes). It starts ``python -m app`` itself (one uvicorn process with its worker
pool) on a free loopback port, and stops it.

A. Overhead, ``square-4m`` with the default currents: N sequential requests on one
   keep-alive connection after warm-up. Per request the worker reports (``Server-Timing``)
   its own wall time (``worker``: plan + SRM simulation + JSON encoding), the planner's
   (``plan``), IPOPT's (``solver``), the SRM simulation's (``currents``) and the JSON
   encoding's (``encode``), and the service its own time up to the response start (``app``)
   and the pipe round trip beyond the worker's time (``ipc``). HTTP overhead = client latency
   - worker time: request parsing and validation, admission, the pipes to the worker and
   back, the response on the socket and the client's read of it. Target: p50 <= 5 ms (judged
   on this client-side figure; the service-side part, app - worker, is printed too).
   Response size in bytes.
B. Throughput with 2 workers against 1: ``square-4m`` requests from 2x the pool size of
   concurrent clients for a fixed number of requests; plans per second. Target >= 1.8x.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "scenarios" / "square-4m.json"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    """``python -m app`` on a free loopback port (stopped by its own process handle)."""

    def __init__(self, workers: int) -> None:
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = dict(os.environ)
        env.update(
            HOST="127.0.0.1",
            PORT=str(self.port),
            SRM_WORKERS=str(workers),
            SRM_QUEUE_SIZE="16",
            SRM_ACCESS_LOG="false",
            SRM_LOG_LEVEL="warning",
        )
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "app"],
            cwd=ROOT,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.url}/readyz", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        self.stop()
        raise RuntimeError("server did not become ready")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)


def server_timing(header: str) -> dict[str, float]:
    """``name;dur=ms, ...`` -> {name: seconds}."""
    out: dict[str, float] = {}
    for part in header.split(","):
        name, _, dur = part.strip().partition(";dur=")
        if dur:
            out[name] = float(dur) / 1e3
    return out


def _p(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def overhead(body: dict[str, Any], n: int) -> bool:
    srv = Server(workers=1)
    try:
        rows: list[dict[str, float]] = []
        size = 0
        with httpx.Client(base_url=srv.url, timeout=300) as c:
            for _ in range(3):  # warm: solver built, mesh hint learnt, kernels compiled
                c.post("/v1/plan", json=body)
            for _ in range(n):
                t0 = time.perf_counter()
                r = c.post("/v1/plan", json=body)
                latency = time.perf_counter() - t0
                if r.status_code != 200:
                    raise RuntimeError(f"{r.status_code}: {r.text[:300]}")
                size = len(r.content)
                st = server_timing(r.headers["server-timing"])
                rows.append({"latency": latency, **st})
    finally:
        srv.stop()
    over = [r["latency"] - r["worker"] for r in rows]
    over_solver = [r["latency"] - r["solver"] for r in rows]
    print(f"A. overhead, square-4m with default currents, {n} sequential requests, 1 worker")
    for row in rows:
        row["outside app"] = row["latency"] - row["app"]
        row["in app, not worker"] = row["app"] - row["worker"] - row["queue"] - row["ipc"]
    keys = ("latency", "app", "worker", "plan", "solver", "currents", "encode", "queue", "ipc")
    for key in (*keys, "in app, not worker", "outside app"):
        vals = [r[key] for r in rows]
        print(f"   {key:>18}: p50 {1e3 * _p(vals, 50):9.2f} ms   p90 {1e3 * _p(vals, 90):9.2f} ms")
    p50 = 1e3 * _p(over, 50)
    print(
        f"   HTTP overhead seen by the client (latency - worker time): p50 {p50:.2f} ms, "
        f"p90 {1e3 * _p(over, 90):.2f} ms, max {1e3 * max(over):.2f} ms"
    )
    server = [r["app"] - r["worker"] for r in rows]
    print(
        f"   HTTP overhead inside the service (app time to the response start - worker time): "
        f"p50 {1e3 * _p(server, 50):.2f} ms, p90 {1e3 * _p(server, 90):.2f} ms"
    )
    print(
        f"   latency - solver time (includes the SRM simulation and the planner's own "
        f"checks): p50 {1e3 * _p(over_solver, 50):.1f} ms"
    )
    print(f"   response size: {size} bytes ({size / 1024:.0f} KiB, uncompressed JSON)")
    ok = p50 <= 5.0
    print(f"   target p50 <= 5 ms: {'PASS' if ok else 'FAIL'}")
    return ok


def throughput(body: dict[str, Any], workers: int, requests: int) -> float:
    srv = Server(workers=workers)
    try:
        with httpx.Client(base_url=srv.url, timeout=300) as c:
            for _ in range(2 * workers):  # warm every worker
                c.post("/v1/plan", json=body)
        remaining = [requests]
        lock = threading.Lock()
        errors: list[str] = []

        def run() -> None:
            with httpx.Client(base_url=srv.url, timeout=300) as c:
                while True:
                    with lock:
                        if remaining[0] <= 0:
                            return
                        remaining[0] -= 1
                    r = c.post("/v1/plan", json=body)
                    if r.status_code != 200:
                        errors.append(f"{r.status_code}")

        threads = [threading.Thread(target=run) for _ in range(2 * workers)]
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall = time.perf_counter() - t0
    finally:
        srv.stop()
    if errors:
        raise RuntimeError(f"non-200 answers: {errors[:5]}")
    rate = requests / wall
    print(
        f"   {workers} worker(s), {2 * workers} clients: {requests} plans in {wall:.1f} s "
        f"= {rate:.2f} plans/s"
    )
    return rate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=30, help="requests of part A")
    ap.add_argument("--throughput-requests", type=int, default=24, help="requests of part B")
    ap.add_argument("--skip-throughput", action="store_true")
    args = ap.parse_args()
    body = json.loads(SCENARIO.read_text())["request"]
    print(f"cores: {os.cpu_count()}, load average: {os.getloadavg()}")
    ok = overhead(body, args.requests)
    if not args.skip_throughput:
        print("B. throughput, square-4m with default currents")
        one = throughput(body, 1, args.throughput_requests)
        two = throughput(body, 2, args.throughput_requests)
        ratio = two / one
        passed = ratio >= 1.8
        print(
            f"   2 workers / 1 worker: {ratio:.2f}x; target >= 1.8x: {'PASS' if passed else 'FAIL'}"
        )
        ok = ok and passed
    print(f"load average at the end: {os.getloadavg()}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

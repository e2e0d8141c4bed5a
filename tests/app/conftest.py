"""Fixtures of the service tests: scenario bodies and live uvicorn servers on loopback.

A live server is ``python -m app`` in a subprocess (one uvicorn process with its worker
pool), on a free loopback port, with settings from environment variables. It is stopped
with SIGTERM (then SIGKILL) by its own process handle.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "examples" / "scenarios"
#: the example robot and motor profiles (the Docker image's SRM_PROFILES_DIR)
PROFILES = ROOT / "examples" / "profiles"


def scenario(name: str) -> dict[str, Any]:
    """The ``request`` body of a scenario file."""
    data: dict[str, Any] = json.loads((SCENARIOS / f"{name}.json").read_text())
    return dict(data["request"])


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class LiveServer:
    """A running service: its base URL, process and log file."""

    url: str
    process: subprocess.Popen[bytes]
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def rss_kib(self) -> int:
        """Resident memory of the service process and its workers [KiB] (from /proc)."""
        pids = [self.process.pid, *_children(self.process.pid)]
        return sum(_rss(p) for p in pids)

    def worker_pids(self) -> list[int]:
        """The worker processes (children started by multiprocessing's spawn)."""
        out = []
        for pid in _children(self.process.pid):
            with contextlib.suppress(OSError):
                if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes():
                    out.append(pid)
        return out


def _children(pid: int) -> list[int]:
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _rss(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def start_server(tmp: Path, port: int | None = None, **settings: Any) -> LiveServer:
    """Start ``python -m app`` with ``SRM_<NAME>`` settings (on ``port``, default a free one)
    and wait until it is ready."""
    port = port or free_port()
    env = dict(os.environ)
    env.update({"HOST": "127.0.0.1", "PORT": str(port)})
    for key, value in settings.items():
        env[f"SRM_{key.upper()}"] = str(value).lower() if isinstance(value, bool) else str(value)
    life = len(list(tmp.glob(f"server-{port}-*.log")))  # a restart keeps its predecessor's log
    log_path = tmp / f"server-{port}-{life}.log"
    with log_path.open("wb") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "app"],
            cwd=ROOT,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    server = LiveServer(f"http://127.0.0.1:{port}", proc, log_path)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited with {proc.returncode}:\n{server.log()[-4000:]}")
        try:
            r = httpx.get(f"{server.url}/readyz", timeout=2)
            if r.status_code == 200:
                return server
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    stop_server(server)
    raise RuntimeError(f"server not ready in time:\n{server.log()[-4000:]}")


def stop_server(server: LiveServer) -> None:
    proc = server.process
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """The shared live server: 2 workers, queue 2, test tasks on, the example profiles."""
    srv = start_server(
        tmp_path_factory.mktemp("server"),
        workers=2,
        queue_size=2,
        enable_test_tasks=True,
        solver_time_limit=30,
        solver_time_limit_max=60,
        profiles_dir=PROFILES,
    )
    yield srv
    stop_server(srv)


@pytest.fixture()
def client(server: LiveServer) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server.url, timeout=120) as c:
        yield c


#: figures the service tests measured, printed in the terminal summary of every run
FIGURES: list[str] = []


def report(line: str) -> None:
    """Keep a measured figure for the terminal summary (and print it for ``-s`` runs)."""
    FIGURES.append(line)
    print(line)


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if FIGURES:
        terminalreporter.section("service figures (tests/app)")
        for line in FIGURES:
            terminalreporter.write_line(line)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "load: bounded load and memory checks on a live server (run by make test)"
    )

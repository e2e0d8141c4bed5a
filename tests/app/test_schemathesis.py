"""Schemathesis against the committed OpenAPI document on a live server: a bounded number of
generated requests per operation (examples, coverage and fuzzing phases, positive and
negative data); no 5xx, and every status, content type, header and body conforms. The
workers' resident memory is sampled during the run (from /proc, every 0.2 s, and by the
service's own watch): no worker ever exceeds the service's memory limit, and no answer comes
later than its hard timeout plus 10 s (a fuzz run once drove a worker to 22.5 GB and one
plan past its cap)."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from app.core.config import Settings
from app.services.dispatch import hard_timeout
from tests.app.conftest import ROOT, LiveServer, _rss, report, start_server, stop_server

CHECKS = (
    "not_a_server_error",
    "status_code_conformance",
    "content_type_conformance",
    "response_headers_conformance",
    "response_schema_conformance",
    "negative_data_rejection",
)
MAX_EXAMPLES = 8
WORKER_MEMORY = 1_500_000_000  # bytes
LIMITS = {
    "solver_time_limit": 1,
    "solver_time_limit_max": 2,
    "currents_max_duration": 20,
    "task_grace": 20,
}


@pytest.fixture(scope="module")
def fuzz_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """A server with tight caps so that random plans and simulations stay short."""
    srv = start_server(
        tmp_path_factory.mktemp("fuzz"),
        workers=2,
        queue_size=8,
        max_samples=20_000,
        worker_memory=WORKER_MEMORY,
        access_log=True,
        **LIMITS,
    )
    yield srv
    stop_server(srv)


def test_schemathesis_finds_no_server_error_and_no_nonconformance(
    fuzz_server: LiveServer, tmp_path: Path
) -> None:
    tool = Path(sys.executable).parent / "schemathesis"
    cmd = [
        str(tool),
        "--config-file",
        str(ROOT / "openapi" / "schemathesis.toml"),
        "run",
        str(ROOT / "openapi" / "openapi.json"),
        "--url",
        fuzz_server.url,
        "--checks",
        ",".join(CHECKS),
        "--max-examples",
        str(MAX_EXAMPLES),
        "--phases",
        "examples,coverage,fuzzing",
        "--seed",
        "20261212",
        "--workers",
        "2",
        "--request-timeout",
        "90",
        "--no-shrink",
        "--max-failures",
        "10",
        "--suppress-health-check",
        "all",
    ]
    peak = [0]
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            for pid in fuzz_server.worker_pids():
                peak[0] = max(peak[0], _rss(pid) * 1024)
            time.sleep(0.2)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=420)
    finally:
        done.set()
        sampler.join(5)
    tail = proc.stdout[-6000:]
    print(tail)
    cases = [ln.strip() for ln in proc.stdout.splitlines() if "generated," in ln]
    report(f"schemathesis: {cases[-1] if cases else '?'} ({MAX_EXAMPLES} examples per phase)")
    assert proc.returncode == 0, tail
    log = fuzz_server.log()
    assert '"level":"error"' not in log, log[-4000:]
    # bounded: memory and time
    metrics = httpx.get(fuzz_server.url + "/metrics", timeout=5).text
    watched = float(
        next(ln.split()[1] for ln in metrics.splitlines() if ln.startswith("srm_pool_worker_peak"))
    )
    assert "srm_pool_worker_memory_kills_total 0.0" in metrics
    assert peak[0] <= WORKER_MEMORY and watched <= WORKER_MEMORY, (peak[0], watched)
    cap = hard_timeout(Settings(**LIMITS), LIMITS["solver_time_limit_max"]) + 10.0
    durations = [
        float(rec["duration_ms"]) / 1e3
        for rec in (json.loads(ln) for ln in log.splitlines() if ln.startswith("{"))
        if "duration_ms" in rec
    ]
    assert durations and max(durations) <= cap, max(durations)
    report(
        f"fuzz run: worker peak resident {peak[0] / 1e6:.0f} MB sampled from /proc "
        f"({watched / 1e6:.0f} MB by the service's watch; limit {WORKER_MEMORY / 1e6:.0f} MB), "
        f"slowest answer {max(durations):.1f} s (cap + 10 s = {cap:.0f} s), "
        f"{len(durations)} requests"
    )

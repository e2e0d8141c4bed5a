"""Schemathesis against the committed OpenAPI document on a live server: a bounded number of
generated requests per operation (examples, coverage and fuzzing phases, positive and
negative data); no 5xx, and every status, content type, header and body conforms."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.app.conftest import ROOT, LiveServer, report, start_server, stop_server

CHECKS = (
    "not_a_server_error",
    "status_code_conformance",
    "content_type_conformance",
    "response_headers_conformance",
    "response_schema_conformance",
    "negative_data_rejection",
)
MAX_EXAMPLES = 8


@pytest.fixture(scope="module")
def fuzz_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """A server with tight caps so that random plans and simulations stay short."""
    srv = start_server(
        tmp_path_factory.mktemp("fuzz"),
        workers=2,
        queue_size=8,
        solver_time_limit=1,
        solver_time_limit_max=2,
        currents_max_duration=20,
        task_grace=20,
        max_samples=20_000,
        access_log=False,
        log_level="warning",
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
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=420)
    tail = proc.stdout[-6000:]
    print(tail)
    cases = [ln.strip() for ln in proc.stdout.splitlines() if "generated," in ln]
    report(f"schemathesis: {cases[-1] if cases else '?'} ({MAX_EXAMPLES} examples per phase)")
    assert proc.returncode == 0, tail
    log = fuzz_server.log()
    assert '"level":"error"' not in log, log[-4000:]

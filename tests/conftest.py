"""Session-wide test settings: computed SRM envelopes go to a directory of this run only.

:func:`model.srm.envelope.envelope` keeps every envelope it computes on disk for later
processes. A test run must neither read a developer's or an earlier run's envelopes (a test
that computes one would then only read it) nor leave its own behind, so the whole run,
the service workers its tests start included, uses a fresh temporary directory.
"""

from __future__ import annotations

import os
import shutil
import tempfile

import pytest

_ENVELOPES = tempfile.mkdtemp(prefix="srm-envelopes-")
os.environ["PLANNER_ENVELOPE_DIR"] = _ENVELOPES


def pytest_unconfigure(config: pytest.Config) -> None:
    shutil.rmtree(_ENVELOPES, ignore_errors=True)

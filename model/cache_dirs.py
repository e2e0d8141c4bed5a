"""Where the model keeps what it computes for later processes (compiled functions, envelopes).

Each kind has its own environment variable; without it, a directory under the user's cache
root: ``$XDG_CACHE_HOME/srm-planner/<kind>``, else ``~/.cache/srm-planner/<kind>``, else
(no home directory, as for a service user without one) under the system's temporary
directory.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/srm-planner``, ``~/.cache/srm-planner`` or ``<tmp>/srm-planner``."""
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        try:
            base = str(Path.home() / ".cache")
        except RuntimeError:  # no home directory to be found
            base = tempfile.gettempdir()
    return Path(base) / "srm-planner"


def cache_dir(variable: str, kind: str) -> Path:
    """The directory named by the environment variable ``variable`` when set, else
    :func:`cache_root` / ``kind``."""
    explicit = os.environ.get(variable)
    return Path(explicit) if explicit else cache_root() / kind

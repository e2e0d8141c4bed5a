"""Computed torque-speed envelopes kept on disk for later processes.

:func:`model.srm.envelope.envelope` computes a motor's envelope (2-7 s of simulation) once
and writes it here as ``envelope-<motor_key>.json`` in :func:`cache_dir`, to a temporary
name first and then renamed into place, so that no process reads a partial file. Later
processes (the service's other workers, a worker started after a crash, a restarted service
while the directory lasts) read it in milliseconds. The floats are written as their
shortest exact representation, so a read envelope equals the computed one bit for bit. A
file that does not parse, does not hold an envelope (arrays of equal length, at least two
points, finite, torques >= 0, speeds rising from 0) or was made for another key is ignored
(and replaced); a directory that cannot be written costs only the cache.

The key (:func:`model.srm.envelope.motor_key`) hashes the motor, the envelope's settings
and the simulation code, not this module: how envelopes are stored does not change them.
"""

from __future__ import annotations

import json
import logging
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from model import cache_dirs

FloatArray = NDArray[np.float64]
#: speeds [rad/s] (S,), motoring and braking torque limits [N m] (S,), base speed [rad/s]
Curves = tuple[FloatArray, FloatArray, FloatArray, float]
log = logging.getLogger(__name__)


def cache_dir() -> Path:
    """``PLANNER_ENVELOPE_DIR``, by default ``$XDG_CACHE_HOME/srm-planner/envelopes`` or
    ``~/.cache/srm-planner/envelopes`` (:func:`model.cache_dirs.cache_dir`)."""
    return cache_dirs.cache_dir("PLANNER_ENVELOPE_DIR", "envelopes")


def path_of(key: str) -> Path:
    """The file of the envelope with motor key ``key``."""
    return cache_dir() / f"envelope-{key}.json"


def curves_of(entry: Any, key: str) -> Curves | None:
    """The envelope a parsed ``entry`` holds for ``key``, or None when it holds none (module
    docstring): a cache file's, or the ``"envelope"`` entry stored for the default motor in
    ``model/data/default_motor.json``, which has the same fields."""
    if not isinstance(entry, dict) or entry.get("motor_key") != key:
        return None
    try:
        speeds, mot, brk = (
            np.asarray(entry[name], dtype=np.float64) for name in ("speeds", "motoring", "braking")
        )
        base = float(entry["base_speed"])
    except (KeyError, TypeError, ValueError):
        return None
    arrays = (speeds, mot, brk)
    if any(a.ndim != 1 or a.shape != speeds.shape for a in arrays) or speeds.size < 2:
        return None
    if not (all(np.all(np.isfinite(a)) for a in arrays) and math.isfinite(base)):
        return None
    if speeds[0] != 0.0 or np.any(np.diff(speeds) <= 0.0) or np.any(mot < 0) or np.any(brk < 0):
        return None
    return speeds, mot, brk, base


def read(key: str) -> Curves | None:
    """The envelope of ``key`` in :func:`cache_dir`, if a valid one is there."""
    try:
        entry = json.loads(path_of(key).read_text("utf-8"))
    except (OSError, ValueError):
        return None
    return curves_of(entry, key)


def write(
    key: str, speeds: FloatArray, motoring: FloatArray, braking: FloatArray, base_speed: float
) -> None:
    """Keep an envelope under ``key`` in :func:`cache_dir` (atomically; errors only logged)."""
    entry = {
        "motor_key": key,
        "speeds": [float(x) for x in speeds],
        "motoring": [float(x) for x in motoring],
        "braking": [float(x) for x in braking],
        "base_speed": float(base_speed),
    }
    path = path_of(key)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".envelope-", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(entry, fh)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
    except OSError as exc:
        log.debug("envelope cache %s not written: %s", path, exc)

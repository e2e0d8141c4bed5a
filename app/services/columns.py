"""Helpers that turn NumPy results into JSON-ready columns (finite, C-contiguous)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.core.errors import internal_error

#: float64 columns are rounded to this many decimals of their SI unit (1 nm, 1 ns, 1 nrad,
#: 1 nN m, ...), far below any physical resolution, which makes the JSON about 35 % smaller
DECIMALS = 9


def col(values: ArrayLike, dtype: type[np.floating[Any]] = np.float64) -> NDArray[Any]:
    """A finite 1-D C-contiguous array (orjson writes it as a JSON array of numbers)."""
    arr = np.ascontiguousarray(np.asarray(values, dtype=dtype).reshape(-1))
    if not np.all(np.isfinite(arr)):
        raise internal_error("a computed column is not finite")
    if arr.dtype == np.float64:
        arr = np.round(arr, DECIMALS)
    return arr


def cols(values: ArrayLike, dtype: type[np.floating[Any]] = np.float64) -> list[NDArray[Any]]:
    """Rows of a 2-D array as a list of columns (e.g. one per phase)."""
    arr = np.asarray(values, dtype=dtype)
    return [col(row, dtype) for row in arr]


def scalar(value: Any) -> float:
    """A finite Python float."""
    out = float(value)
    if not np.isfinite(out):
        raise internal_error("a computed value is not finite")
    return out


def intervals_of(t: NDArray[Any], flags: NDArray[np.bool_]) -> list[list[float]]:
    """[start, end] time intervals [s] of the runs of True in ``flags`` at samples ``t``."""
    out: list[list[float]] = []
    if flags.size == 0:
        return out
    padded = np.concatenate(([False], flags.astype(bool), [False]))
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    for a, b in zip(edges[0::2], edges[1::2], strict=True):
        out.append([float(t[a]), float(t[b - 1])])
    return out

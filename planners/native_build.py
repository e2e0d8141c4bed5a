"""Compile every interval library the transcription can use, and the RK4 chains of the
re-simulation, into one directory.

    python -m planners.native_build DIR

What an image build runs (with a C compiler in its build stage only), so that its service
loads compiled functions (:mod:`model.native`) and never compiles: each set of path
families a problem can have (:func:`family_sets`), with and without the fixed-duration
clock.
"""

from __future__ import annotations

import itertools
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from model.direct import COMPILED_SUBSTEPS, compiled_chains
from model.native import compiler
from planners.constraints import BOX_CORRIDOR, CORRIDOR
from planners.transcription import FAMILIES, interval_library


def build_all(directory: Path) -> list[Path]:
    """Compile the RK4 chains and the interval functions of every family set into
    ``directory`` (the module docstring); the interval libraries' paths."""
    os.environ["PLANNER_NATIVE_DIR"] = str(directory)
    os.environ["PLANNER_NATIVE"] = "auto"
    if compiler() is None:
        raise SystemExit("no C compiler found (set CC)")
    if compiled_chains() != COMPILED_SUBSTEPS:
        raise SystemExit("the RK4 chains were not built")
    out = []
    for subset in family_sets():
        for timed in ((), ("duration",)):
            path = interval_library((*subset, *timed))
            if path is None:
                raise SystemExit(f"the interval library of {subset + timed} was not built")
            out.append(path)
    return out


def family_sets() -> list[tuple[str, ...]]:
    """Every set of path families a problem can have: each subset of
    :data:`~planners.transcription.FAMILIES` with at most one of the two corridor forms
    (:class:`~planners.constraints.Corridor` and its axis-aligned
    :class:`~planners.constraints.BoxCorridor` exclude each other)."""
    both = {CORRIDOR.name, BOX_CORRIDOR.name}
    return [
        subset
        for k in range(len(FAMILIES) + 1)
        for subset in itertools.combinations(FAMILIES, k)
        if not both <= set(subset)
    ]


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python -m planners.native_build DIR", file=sys.stderr)
        return 2
    paths = build_all(Path(args[0]))
    print(f"{len(set(paths))} interval libraries and {COMPILED_SUBSTEPS} RK4 chains in {args[0]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Compile every interval library the transcription can use, and the RK4 chains of the
re-simulation, into one directory.

    python -m planners.native_build [DIR] [--jobs N]

What an image build runs (with a C compiler in its build stage only), so that its service
loads compiled functions (:mod:`model.native`) and never compiles: each set of path
families a problem can have, with and without the fixed-duration clock
(:func:`planners.transcription.layout_family_sets`). Without DIR it fills the directory a
planner of this machine loads from (:func:`model.native.library_dir`): what ``make serve``
and ``make test`` run first, so that no request, test or bench compiles on first use (each
library takes about 0.6 s to compile; all 96 about 60 s on one core the first time, a few
seconds once they are there).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from model.direct import COMPILED_SUBSTEPS, compiled_chains
from model.native import compiler, library_dir
from planners.transcription import interval_library, layout_family_sets


def build_all(directory: Path, jobs: int = 1) -> list[Path]:
    """Compile the RK4 chains and the interval functions of every family set into
    ``directory`` (the module docstring), those that are not there yet, in ``jobs``
    processes; the interval libraries' paths."""
    os.environ["PLANNER_NATIVE_DIR"] = str(directory)
    os.environ["PLANNER_NATIVE"] = "auto"
    if compiler() is None:
        raise SystemExit("no C compiler found (set CC)")
    if compiled_chains() != COMPILED_SUBSTEPS:
        raise SystemExit("the RK4 chains were not built")
    sets = layout_family_sets()
    if jobs > 1:
        # forked workers inherit the environment set above (a library is written to a
        # temporary file and renamed, so two compiling the same one cannot clash)
        with ProcessPoolExecutor(jobs) as pool:
            found = list(pool.map(interval_library, sets))
    else:
        found = [interval_library(families) for families in sets]
    out = []
    for families, path in zip(sets, found, strict=True):
        if path is None:
            raise SystemExit(f"the interval library of {families} was not built")
        out.append(path)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m planners.native_build", description=__doc__)
    ap.add_argument(
        "directory",
        nargs="?",
        type=Path,
        default=None,
        help="where to put the libraries (default: where this machine's planner loads them)",
    )
    ap.add_argument("--jobs", type=int, default=1, help="compiler processes (default 1)")
    ap.add_argument(
        "--optional",
        action="store_true",
        help="without a C compiler, or when one fails, say so and exit 0 (the planner then "
        "interprets the functions: the same results, slower)",
    )
    args = ap.parse_args(argv)
    directory = args.directory or library_dir()
    try:
        paths = build_all(directory, jobs=max(1, args.jobs))
    except SystemExit as exc:
        if not args.optional:
            raise
        # no compiler, or one that fails: the planner interprets what is missing, as it
        # would anyway
        print(f"{exc}: the planner interprets the functions without a library")
        return 0
    print(f"{len(set(paths))} interval libraries and {COMPILED_SUBSTEPS} RK4 chains in {directory}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

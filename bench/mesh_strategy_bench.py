"""Why the planner's solve takes the iterations it takes: moving mesh against fixed mesh.

Run from the repository root:

    PYTHONPATH=. .venv/bin/python bench/mesh_strategy_bench.py [--scenarios square-4m ...]

For each scenario, ``plan()`` is called once to find its final mesh (interval counts per
segment). Then the NLP of that mesh is built with different bounds on the moving mesh,
h_j in [H_MIN, H_MAX] x phi_j tau_k (:mod:`planners.transcription`), and solved from the
planner's own initial guess (:func:`planners.guess.initial_guess`) with the planner's IPOPT
options. Printed: IPOPT iterations, solve time (best of 3), time per iteration, and the
duration against the planner's default (0.5, 2). [1, 1] is a fixed mesh (the graded nominal
fractions phi_j, only the segment durations tau_k free).

It shows what the freedom of the mesh costs and buys: the iterations of each bound pair, the
time per iteration (MUMPS on the KKT system dominates), and how much longer the plan is on a
fixed mesh. Figures are recorded in ``bench/README.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from planners import PlanProblem, plan, transcription
from planners.bounds import initial_decision, nlp_bounds, nlp_parameters
from planners.guess import initial_guess
from planners.mesh import active_families
from planners.transcription import Layout, TranscriptionCache, build

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "examples" / "scenarios"
#: (H_MIN, H_MAX) pairs; the first is the planner's default
STRATEGIES = ((0.5, 2.0), (1.0 - 1e-3, 1.0 + 1e-3), (0.9, 1.1), (0.25, 4.0))
REPEATS = 3


@contextlib.contextmanager
def _mesh_bounds(lo: float, hi: float) -> Iterator[None]:
    """Build transcriptions with h_j in [lo, hi] x phi_j tau_k instead of the defaults."""
    saved = transcription.H_MIN_FRACTION, transcription.H_MAX_FRACTION
    transcription.H_MIN_FRACTION, transcription.H_MAX_FRACTION = lo, hi
    transcription.interval_functions.cache_clear()  # the bounds are constants of its rows
    try:
        yield
    finally:
        transcription.H_MIN_FRACTION, transcription.H_MAX_FRACTION = saved
        transcription.interval_functions.cache_clear()


def run(name: str) -> None:
    with (SCENARIOS / f"{name}.json").open(encoding="utf-8") as f:
        problem = PlanProblem.from_request(json.load(f)["request"])
    res = plan(problem, cache=TranscriptionCache())
    layout = Layout(tuple(res.mesh), active_families(problem))
    guess = initial_guess(problem)
    psi_wp = np.interp(guess.waypoint_times, guess.t, guess.psi)
    b = nlp_bounds(problem, layout, psi_wp, use_duration=False)
    w0 = np.clip(initial_decision(layout, guess), b.lbw, b.ubw)
    q = nlp_parameters(problem, layout, 1.0, 0.0, np.diff(guess.waypoint_times))
    print(f"\n{name}: final mesh {sum(res.mesh)} intervals, {layout.n_w} variables")
    head = ("h bounds", "status", "it", "solve ms", "ms/it", "dur s", "vs default")
    widths = (14, 26, 4, 9, 6, 9, 10)
    print("  " + " ".join(f"{h:>{w}s}" for h, w in zip(head, widths, strict=True)))
    base = None
    for lo, hi in STRATEGIES:
        with _mesh_bounds(lo, hi):
            tr = build(layout)
        best = np.inf
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            out = tr.solver(x0=w0, p=q, lbx=b.lbw, ubx=b.ubw, lbg=b.lbg, ubg=b.ubg)
            best = min(best, time.perf_counter() - t0)
        st = tr.solver.stats()
        it = int(st["iter_count"])
        dur = float(np.sum(layout.tau(np.asarray(out["x"]).ravel())))
        base = dur if base is None else base
        print(
            f"  [{lo:5.3f}, {hi:5.3f}] {st['return_status']:>26s} {it:4d} {best * 1e3:9.1f} "
            f"{best * 1e3 / max(it, 1):6.2f} {dur:9.4f} {(dur / base - 1) * 100:+9.3f}%"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="*", default=["square-4m", "long-route-30"])
    args = ap.parse_args(argv)
    for name in args.scenarios:
        run(name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

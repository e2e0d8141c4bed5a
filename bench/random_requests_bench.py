"""Planner robustness on random requests: statuses, durations, iterations and solve times.

Run from the repository root:

    PYTHONPATH=. .venv/bin/python bench/random_requests_bench.py [--seed 7] [--cases 40]
        [--out results.jsonl] [--compare other.jsonl]

The scenario suite (``bench/planner_bench.py``) is what the planner was tuned on; this bench
draws requests it has never seen, from a fixed seed: 2-8 waypoints with random turns
(+-2 rad) and legs (0.5-5 m), sometimes headings at the ends, a stop, a corridor, reversing,
motor power, lateral acceleration, motor speed, angular speed or torque-rate limits, and 15 %
of them with the energy objective over 1.3 x their own minimum time. Each request gets a fresh
cache, one cold ``plan()`` and one repeat.

Printed per request: status, duration (or, for energy, the objective value: the
torque-squared integral over T_max^2), mesh size, iterations of the cold call and of the
repeat, the repeat's IPOPT time, the worst dense limit ratio and the open-loop re-simulation
error. ``--out`` writes the rows as JSON lines; ``--compare`` reads rows written by another
checkout of the planner (run this script with that checkout's root first on PYTHONPATH) and
prints the status pairs, duration ratios and repeat speed-ups against it.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from planners import PlanProblem, plan
from planners.transcription import TranscriptionCache


def random_requests(seed: int, cases: int) -> list[tuple[dict[str, Any], bool]]:
    """``cases`` (request, energy) pairs drawn from ``seed`` (see the module docstring)."""
    rng = np.random.default_rng(seed)
    out: list[tuple[dict[str, Any], bool]] = []
    for _ in range(cases):
        n = int(rng.integers(2, 9))
        pts = [np.zeros(2)]
        ang = rng.uniform(-math.pi, math.pi)
        for _ in range(n - 1):
            ang += rng.uniform(-2.0, 2.0)
            pts.append(pts[-1] + rng.uniform(0.5, 5.0) * np.array([math.cos(ang), math.sin(ang)]))
        wps: list[dict[str, Any]] = [{"x": float(p[0]), "y": float(p[1])} for p in pts]
        if rng.random() < 0.3:
            wps[-1]["heading"] = float(rng.uniform(-3, 3))
        if rng.random() < 0.2:
            wps[0]["heading"] = float(rng.uniform(-3, 3))
        if n > 2 and rng.random() < 0.3:
            wps[int(rng.integers(1, n - 1))]["stop"] = True
        lim: dict[str, float] = {"motor_torque": float(rng.uniform(0.3, 1.5))}
        if rng.random() < 0.8:
            lim["speed"] = float(rng.uniform(0.5, 2.5))
        if rng.random() < 0.3:
            lim["motor_power"] = float(rng.uniform(20, 80))
        if rng.random() < 0.3:
            lim["lateral_acceleration"] = float(rng.uniform(0.5, 2.0))
        if rng.random() < 0.2:
            lim["motor_speed"] = float(rng.uniform(150, 400))
        if rng.random() < 0.2:
            lim["motor_torque_rate"] = float(10 ** rng.uniform(0.5, 6))
        if rng.random() < 0.2:
            lim["angular_speed"] = float(rng.uniform(0.8, 3.0))
        req: dict[str, Any] = {"waypoints": wps, "limits": lim}
        if rng.random() < 0.15:
            req["corridor"] = float(rng.uniform(0.2, 1.0))
        if rng.random() < 0.15:
            req["allow_reverse"] = True
        out.append((req, bool(rng.random() < 0.15)))
    return out


def run_case(case: int, req: dict[str, Any], energy: bool) -> dict[str, Any]:
    cache = TranscriptionCache()
    if energy:
        fastest = plan(PlanProblem.from_request(req), cache=cache)
        if fastest.duration is None:
            return {"case": case, "energy": True, "status": fastest.status.value}
        req = dict(req, objective="energy", duration=round(1.3 * fastest.duration, 3))
        cache = TranscriptionCache()
    problem = PlanProblem.from_request(req)
    t0 = time.perf_counter()
    first = plan(problem, cache=cache)
    wall = time.perf_counter() - t0
    again = plan(problem, cache=cache)
    ver = first.verification
    return {
        "case": case,
        "waypoints": len(req["waypoints"]),
        "energy": energy,
        "status": first.status.value,
        "duration": first.duration,
        "objective": first.objective_value,
        "mesh": sum(first.mesh),
        "iterations": first.solver.iterations,
        "repeat_iterations": again.solver.iterations,
        "repeat_solve": again.solver.solve_seconds,
        "wall": wall,
        "dense": None if ver is None else max(ver.dense_limit_ratios.values(), default=0.0),
        "resim": None if ver is None else ver.resim_max_waypoint_error,
    }


def _value(row: dict[str, Any]) -> float | None:
    v = row.get("objective") if row.get("energy") else row.get("duration")
    return None if v is None else float(v)


def compare(rows: list[dict[str, Any]], other: list[dict[str, Any]]) -> None:
    """Status pairs, value ratios and repeat speed-ups of ``rows`` against ``other``."""
    pairs: dict[tuple[str, str], int] = {}
    ratios, speedups = [], []
    for a, b in zip(other, rows, strict=True):
        pairs[(a["status"], b["status"])] = pairs.get((a["status"], b["status"]), 0) + 1
        va, vb = _value(a), _value(b)
        if va and vb and not a.get("energy"):
            ratios.append(vb / va - 1.0)
        if a.get("repeat_solve") and b.get("repeat_solve"):
            speedups.append(a["repeat_solve"] / b["repeat_solve"])
    print("\nagainst --compare (other -> this):")
    for (sa, sb), k in sorted(pairs.items()):
        print(f"  status {sa:>11s} -> {sb:<11s} {k:3d}")
    if ratios:
        r = np.array(ratios) * 100
        print(
            f"  duration this / other - 1: median {np.median(r):+.3f} %, "
            f"min {r.min():+.3f} %, max {r.max():+.3f} %"
        )
    if speedups:
        print(
            f"  repeat solve speed-up other / this: median {statistics.median(speedups):.2f}, "
            f"min {min(speedups):.2f}, max {max(speedups):.2f}"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--out", type=Path, help="write the rows as JSON lines")
    ap.add_argument("--compare", type=Path, help="JSON lines of another checkout")
    args = ap.parse_args(argv)
    head = (
        f"{'case':>4s} {'wp':>2s} {'obj':>6s} {'status':>10s} {'value':>9s} {'mesh':>4s} "
        f"{'it1':>4s} {'itR':>4s} {'rep ms':>7s} {'dense':>7s} {'resim mm':>8s}"
    )
    print(head)
    rows = []
    for case, (req, energy) in enumerate(random_requests(args.seed, args.cases)):
        row = run_case(case, req, energy)
        rows.append(row)
        v = _value(row)
        print(
            f"{case:4d} {row.get('waypoints', 0):2d} {'energy' if energy else 'time':>6s} "
            f"{row['status']:>10s} {v if v is not None else float('nan'):9.4f} "
            f"{row.get('mesh', 0):4d} {row.get('iterations', 0):4d} "
            f"{row.get('repeat_iterations', 0):4d} {1e3 * (row.get('repeat_solve') or 0):7.1f} "
            f"{row.get('dense') or 0:7.4f} {1e3 * (row.get('resim') or 0):8.2f}",
            flush=True,
        )
    ok = sum(r["status"] in ("optimal", "acceptable") for r in rows)
    optimal = sum(r["status"] == "optimal" for r in rows)
    print(f"\n{optimal} optimal, {ok - optimal} acceptable, {len(rows) - ok} other of {len(rows)}")
    if args.out:
        args.out.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
    if args.compare:
        other = [json.loads(line) for line in args.compare.read_text().splitlines() if line]
        compare(rows, other)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

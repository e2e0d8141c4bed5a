"""Deadline bench: what a ``time_limit`` buys on routes the planner has never seen.

Run from the repository root (about 5 minutes with the defaults on a 2-core machine):

    PYTHONPATH=. .venv/bin/python bench/deadline_bench.py [--sizes 50,100,200] [--routes 3]
        [--seed 1100] [--limits 0.2,0.5,1,2] [--vary RESERVE_SECONDS_PER_SAMPLE=4e-6,8e-6]

Routes: ``examples/warehouse_routes.py`` (as ``bench/fleet_bench.py``), ``--routes`` of each
size N from ``--seed``. For every route, ``plan()`` runs once with each ``--limits`` value
[s] and, last, once without a limit of its own (the default 60 s) for the full
optimisation's duration. Before each call the cache forgets what a repeat would reuse
(:meth:`planners.transcription.TranscriptionCache.forget_requests`: the refined mesh and the
converged point) and keeps the built solvers, so that every call is a new request to a
process that has planned others, as in a service. The process first builds the common
NLPs, as a service worker does in its warm-up (``planners.warm_up``).

``--vary NAME=a,b`` runs each call once per value of the constant ``planners.solve.NAME``
(``RESERVE_SECONDS_PER_SAMPLE``: the time the optimisation leaves for the result per output
sample; ``PARALLEL_MIN_SECONDS_PER_INTERVAL``: the time per interval below which a long route
is not planned in two processes), interleaved and taking turns to go first (the first call
on a route builds the NLPs the later ones find built), so that the values meet the same
minute of the machine: an A/B of how the budget is spent.

Printed per N, limit and value: the wall time (p50, max) and its largest ratio to the
limit, the statuses, how many answers pass the checks (every limit within 1.001 on the samples
and between them, the open-loop re-simulation within 5 cm at the waypoints), the share of the
route's waypoints the optimisation reached before it was cut short (1 for a plan that was not
cut), and the duration over the full optimisation's (median, max).
"""

from __future__ import annotations

import os

# one thread per process, as the service's workers run
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import re
import statistics
import time
from dataclasses import dataclass

import numpy as np

import planners.solve as solve_module
from examples.warehouse_routes import warehouse_route
from planners import PlanProblem, PlanResult, plan, warm_up
from planners.transcription import DEFAULT_CACHE

#: the checks an answer must pass (as ``bench/fleet_bench.py``'s part B)
LIMIT_RATIO = 1.001
RESIM = 0.05  # m
_AT = re.compile(r"at waypoint (\d+) of (\d+)")


@dataclass
class Row:
    n: int
    seed: int
    limit: float
    value: float
    wall: float
    status: str
    checked: bool
    reached: float
    duration: float


def reached_share(res: PlanResult) -> float:
    """Share of the route the optimisation reached: 1 for a plan not cut short in its first
    plan, the cut's waypoint over the route's segments, 0 before a first plan."""
    msg = res.message
    if "before it had a first plan" in msg:
        return 0.0
    m = _AT.search(msg)
    if m and "cut the optimisation short" in msg:
        return int(m.group(1)) / int(m.group(2))
    return 1.0 if res.status.ok else 0.0


def checked(res: PlanResult) -> bool:
    ver = res.verification
    return (
        res.status.ok
        and ver is not None
        and max(ver.limit_ratios.values()) <= LIMIT_RATIO
        and max(ver.dense_limit_ratios.values()) <= LIMIT_RATIO
        and ver.resim_max_waypoint_error <= RESIM
    )


def run(problem: PlanProblem, time_limit: float | None) -> tuple[PlanResult, float]:
    DEFAULT_CACHE.forget_requests()
    t0 = time.perf_counter()
    res = plan(problem) if time_limit is None else plan(problem, time_limit=time_limit)
    return res, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--sizes", default="50,100,200")
    ap.add_argument("--routes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1100)
    ap.add_argument("--limits", default="0.2,0.5,1,2")
    ap.add_argument("--vary", default="", help="NAME=a,b: a constant of planners.solve")
    args = ap.parse_args(argv)
    sizes = [int(x) for x in args.sizes.split(",")]
    limits = [float(x) for x in args.limits.split(",")]
    name = args.vary.partition("=")[0] or "RESERVE_SECONDS_PER_SAMPLE"
    default_value = float(getattr(solve_module, name))
    values = args.vary.partition("=")[2]
    chosen = [float(x) for x in values.split(",")] if values else [default_value]
    print(f"varied: planners.solve.{name} (default {default_value:.3g})")
    t0 = time.perf_counter()
    warm_up()
    print(f"warm-up {time.perf_counter() - t0:.1f} s")
    rows: list[Row] = []
    for k in range(args.routes):
        for n in sizes:
            seed = args.seed + k
            problem = PlanProblem.from_request(warehouse_route(n, seed))
            got: list[tuple[float, float, PlanResult, float]] = []
            for j, limit in enumerate(limits):
                # the values take turns to go first (the first call on a route builds the
                # NLPs of its sizes that the later ones find built)
                for value in chosen if (j + k) % 2 == 0 else chosen[::-1]:
                    setattr(solve_module, name, value)
                    res, wall = run(problem, limit)
                    got.append((limit, value, res, wall))
            setattr(solve_module, name, default_value)
            full, full_wall = run(problem, None)
            full_s = full.duration if full.duration is not None else float("nan")
            print(
                f"N={n} seed {seed}: full {full.status.value} {full_s:.1f} s in {full_wall:.2f} s"
            )
            for limit, value, res, wall in got:
                row = Row(
                    n,
                    seed,
                    limit,
                    value,
                    wall,
                    res.status.value,
                    checked(res),
                    reached_share(res),
                    (res.duration or float("nan")) / full_s,
                )
                rows.append(row)
                print(
                    f"  limit {limit:5.2f} s value {value:.1e}: {wall:6.3f} s "
                    f"{row.status:10s} checks {'ok' if row.checked else 'FAILED'} reached "
                    f"{row.reached:4.0%} duration x{row.duration:.3f}",
                    flush=True,
                )
    print(
        f"\n{'N':>4s} {'limit':>5s} {'value':>8s} {'p50 s':>6s} {'max s':>6s} "
        f"{'max/lim':>7s} {'statuses':>24s} {'checked':>7s} {'reached':>7s} "
        f"{'dur p50':>7s} {'dur max':>7s}"
    )
    for n in sizes:
        for limit in limits:
            for value in chosen:
                sel = [r for r in rows if (r.n, r.limit, r.value) == (n, limit, value)]
                walls = [r.wall for r in sel]
                statuses: dict[str, int] = {}
                for r in sel:
                    statuses[r.status] = statuses.get(r.status, 0) + 1
                durs = [r.duration for r in sel if np.isfinite(r.duration)]
                st = " ".join(f"{v} {k}" for k, v in sorted(statuses.items()))
                print(
                    f"{n:4d} {limit:5.2f} {value:8.1e} {statistics.median(walls):6.3f} "
                    f"{max(walls):6.3f} {max(walls) / limit:7.2f} {st:>24s} "
                    f"{sum(r.checked for r in sel):3d}/{len(sel):<3d} "
                    f"{statistics.median(r.reached for r in sel):7.0%} "
                    f"{statistics.median(durs) if durs else float('nan'):7.3f} "
                    f"{max(durs) if durs else float('nan'):7.3f}"
                )
    bad = [r for r in rows if not r.checked]
    print(f"\nanswers failing the checks or without a plan: {len(bad)} of {len(rows)}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())

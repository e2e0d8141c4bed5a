"""Replan bench: what a fleet waits for when a moving robot's order changes.

Run from the repository root (about 2 minutes):

    PYTHONPATH=. .venv/bin/python bench/replan_bench.py [--routes 10] [--sizes 10,50]
        [--points 4] [--seed 3000]

Routes: ``examples/warehouse_routes.py`` (the fleet bench's generator), ``--routes`` of each
size N, seeds from ``--seed``. Each route is planned once (``plan()``, in a process that has
built the common NLPs as a service worker does), then replanned from ``--points`` states read
off its returned samples (evenly spread over the plan, each a new request: the current
position and heading as the first waypoint, the waypoints not reached yet, ``start`` = the
state there; ``planners.replan.replan_body``). Printed per N:

- p50 / p95 of the replan's ``plan()`` wall time [s] and over the original plan's;
- the replan's duration over the original's remaining time (p50, worst |1 - ratio|), the
  principle of optimality as a figure;
- statuses, and the largest dense limit ratio and re-simulation error of the replans.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import math
import time
from collections import Counter

import numpy as np

from examples.warehouse_routes import warehouse_route
from planners import PlanProblem, plan, warm_up
from planners.replan import RobotState, replan_body


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if values else math.nan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--routes", type=int, default=10)
    ap.add_argument("--sizes", default="10,50")
    ap.add_argument("--points", type=int, default=4)
    ap.add_argument("--seed", type=int, default=3000)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    built = warm_up()
    print(f"warm-up: {built} NLPs in {time.perf_counter() - t0:.1f} s")
    print(
        "N    replans  p50 [s]  p95 [s]  p50/orig  p95/orig  dur/rem p50  worst |1-r|  "
        "dense max  resim max [m]  statuses"
    )
    for n in (int(s) for s in args.sizes.split(",")):
        walls: list[float] = []
        shares: list[float] = []
        ratios: list[float] = []
        dense: list[float] = []
        resim: list[float] = []
        statuses: Counter[str] = Counter()
        for r in range(args.routes):
            req = warehouse_route(n, args.seed + 100 * n + r)
            problem = PlanProblem.from_request(req)
            a = time.perf_counter()
            res = plan(problem)
            orig = time.perf_counter() - a
            tr, tq = res.trajectory, res.torques
            if tr is None or tq is None or res.duration is None or res.waypoint_times is None:
                statuses[f"original {res.status.value}"] += 1
                continue
            states = np.column_stack([tr.x, tr.y, tr.heading, tr.v, tr.omega])
            torques = np.column_stack([tq.left, tq.right])
            body = problem.model_dump(mode="json", exclude={"robot", "motor", "start"})
            for k in range(1, args.points + 1):
                t = round(k / (args.points + 1) * res.duration / problem.sample_period)
                t *= problem.sample_period
                state = RobotState.at(t, tr.t, states, tq.t, torques)
                sub = PlanProblem.from_request(replan_body(body, res.waypoint_times, t, state))
                a = time.perf_counter()
                new = plan(sub)
                wall = time.perf_counter() - a
                statuses[new.status.value] += 1
                walls.append(wall)
                shares.append(wall / orig)
                if new.duration is not None and new.verification is not None:
                    ratios.append(new.duration / (res.duration - t))
                    dense.append(max(new.verification.dense_limit_ratios.values()))
                    resim.append(new.verification.resim_final_error)
        worst = max((abs(1 - x) for x in ratios), default=math.nan)
        print(
            f"{n:<4d} {len(walls):7d}  {pct(walls, 50):7.3f}  {pct(walls, 95):7.3f}  "
            f"{pct(shares, 50):8.2f}  {pct(shares, 95):8.2f}  {pct(ratios, 50):11.5f}  "
            f"{worst:11.5f}  {max(dense, default=math.nan):9.5f}  "
            f"{max(resim, default=math.nan):13.4f}  {dict(statuses)}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Dense routes: a smooth path sent as many closely spaced points (what a grid planner sends).

For each N in ``--sizes`` (default 25, 50, 100, 200), ``--routes`` routes of
:func:`examples.dense_routes.dense_route` (points 0.05-0.3 m apart along a curve of radius
>= 1 m, seeds from ``--seed``), each planned once by ``plan()`` in one process that has never
seen it, and TOPP-RA (``bench/toppra_baseline.py``) on the same waypoints in the same run.
Prints per route and per N: ``plan()`` wall time and its ratio to TOPP-RA's compute time,
solves, iterations, the status and the duration over TOPP-RA's; then the targets, those of
the fleet bench for routes of as many waypoints:

- every route ``optimal``;
- durations never above TOPP-RA's x 1.005, like for like: TOPP-RA knows no torque-rate
  limit, so each route is planned a second time with ``motor_torque_rate`` lifted
  (``LIFTED_RATE``) for this comparison. With the default rate limit (motor_torque / 0.05 s)
  a dense route, whose path the points pin down, takes 0.2-10 % longer than TOPP-RA's
  (column ``dur/TOPP``): the price of the limit, largest on short routes;
- p95 of ``plan()`` wall time at N=200 <= 120x TOPP-RA's compute time.

It also prints the growth of the p50 wall time from N=50 and N=100 to N=200, without a
target: a dense route of 50 points is one or two NLPs of about 200 intervals (four per
point), one of 200 points is windows whose overlaps are planned twice.

Run: ``PYTHONPATH=. .venv/bin/python bench/dense_bench.py`` (about 2 min).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # as the service's workers

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.toppra_baseline import toppra_plan
from examples.dense_routes import dense_route
from planners import PlanProblem, PlanStatus, plan, warm_up

DURATION_SLACK = 1.005
#: the torque-rate limit of the like-for-like plan [N m/s] (TOPP-RA has none)
LIFTED_RATE = 1e4
P95_RATIO_N200 = 120.0


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if values else math.nan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", default="25,50,100,200", help="waypoint counts, comma-separated")
    ap.add_argument("--routes", type=int, default=5, help="routes per size")
    ap.add_argument("--seed", type=int, default=0, help="first seed")
    args = ap.parse_args(argv)
    sizes = [int(v) for v in args.sizes.split(",")]
    t0 = time.perf_counter()
    built = warm_up()
    print(f"warm-up: {built} NLPs built in {time.perf_counter() - t0:.1f} s")
    print(
        f"{'N':>4s} {'seed':>5s} {'spacing m':>9s} {'length m':>8s} {'wall s':>7s} "
        f"{'x TOPP':>7s} {'solves':>6s} {'iters':>5s} {'status':>10s} {'dur/TOPP':>8s} "
        f"{'like/TOPP':>9s}"
    )
    # per route: wall [s], wall / TOPP-RA's, like-for-like duration / TOPP-RA's, the worse
    # status of the two plans, default duration / TOPP-RA's
    rows: dict[int, list[tuple[float, float, float, str, float]]] = {}
    for n in sizes:
        for seed in range(args.seed, args.seed + args.routes):
            req = dense_route(n, seed)
            problem = PlanProblem.from_request(req)
            tr = toppra_plan(problem)
            t1 = time.perf_counter()
            res = plan(problem)
            wall = time.perf_counter() - t1
            pts = np.array([[w["x"], w["y"]] for w in req["waypoints"]])
            length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
            ratio = wall / tr.seconds
            dur = (res.duration or math.nan) / tr.duration
            lifted = {**req, "limits": {**req["limits"], "motor_torque_rate": LIFTED_RATE}}
            like = plan(PlanProblem.from_request(lifted))
            like_dur = (like.duration or math.nan) / tr.duration
            worst = res.status if res.status is not PlanStatus.optimal else like.status
            rows.setdefault(n, []).append((wall, ratio, like_dur, worst.value, dur))
            print(
                f"{n:4d} {seed:5d} {length / (n - 1):9.3f} {length:8.1f} {wall:7.3f} "
                f"{ratio:7.1f} {res.solver.solves:6d} {res.solver.iterations:5d} "
                f"{worst.value:>10s} {dur:8.4f} {like_dur:9.4f}",
                flush=True,
            )
            for r in (res, like):
                if r.status is not PlanStatus.optimal:
                    print(f"           {r.message}")
    print(
        f"\n{'N':>4s} {'p50 s':>7s} {'p95 s':>7s} {'p95 x TOPP':>10s} {'dur/TOPP p50':>12s} "
        f"{'like/TOPP p50':>13s} {'max':>7s} statuses"
    )
    for n, rs in rows.items():
        st: dict[str, int] = {}
        for r in rs:
            st[r[3]] = st.get(r[3], 0) + 1
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(st.items()))
        print(
            f"{n:4d} {_pct([r[0] for r in rs], 50):7.3f} {_pct([r[0] for r in rs], 95):7.3f} "
            f"{_pct([r[1] for r in rs], 95):10.1f} {_pct([r[4] for r in rs], 50):12.4f} "
            f"{_pct([r[2] for r in rs], 50):13.4f} {max(r[2] for r in rs):7.4f} {statuses}"
        )
    every = [r for rs in rows.values() for r in rs]
    ok = True
    optimal = all(r[3] == PlanStatus.optimal.value for r in every)
    ok &= optimal
    print(f"every route optimal: {'PASS' if optimal else 'FAIL'}")
    worst = max(r[2] for r in every)
    ok &= worst <= DURATION_SLACK
    print(
        f"durations / TOPP-RA, like for like, max {worst:.4f} (<= {DURATION_SLACK}): "
        f"{'PASS' if worst <= DURATION_SLACK else 'FAIL'}"
    )
    if 200 in rows:
        p95 = _pct([r[1] for r in rows[200]], 95)
        ok &= p95 <= P95_RATIO_N200
        print(
            f"N=200 p95 {p95:.1f}x TOPP-RA (<= {P95_RATIO_N200:.0f}x): "
            f"{'PASS' if p95 <= P95_RATIO_N200 else 'FAIL'}"
        )
    for lo in (50, 100):
        if lo in rows and 200 in rows:
            growth = _pct([r[0] for r in rows[200]], 50) / _pct([r[0] for r in rows[lo]], 50)
            print(f"growth p50 N=200 / N={lo}: {growth:.2f} (for {200 / lo:.0f}x the waypoints)")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

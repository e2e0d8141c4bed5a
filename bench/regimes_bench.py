"""Regimes bench: the fleet's routes with other limits and other robots.

Run from the repository root (about 4 minutes with the defaults):

    PYTHONPATH=. .venv/bin/python bench/regimes_bench.py [--n 10] [--routes 4] [--seed 7300]
        [--json out.json]

The fleet bench plans its routes with one fleet's limits (``motor_torque`` 0.6 N m,
``speed`` 1.5 m/s) on the default robot. A service sees others. This bench plans the same
kind of routes (``examples/warehouse_routes.py``, ``--routes`` per regime, the same seeds
in every regime) under:

- **limits**: each pair of ``motor_torque`` in {0.2, 0.6, 2.0} N m and ``speed`` in
  {0.5, 1.5, 3.0} m/s;
- **robots** (at the fleet's limits): the default robot four times heavier (mass and yaw
  inertia) or four times lighter, its half track doubled or halved, its wheel radius or its
  gear ratio doubled, its yaw inertia five times larger, and its centre of mass 0.1 m ahead
  of the axle.

Each route is planned once by ``plan()`` in this process (after ``planners.warm_up()``, as a
service worker), never seen before, and TOPP-RA (``bench/toppra_baseline.py``) on the same
waypoints in the same run gives the time scale, as in the fleet bench. Per regime: p50 and
p95 of ``plan()``'s wall time over TOPP-RA's compute time, iterations and solves (p50, max),
statuses, our duration over TOPP-RA's (median, max). The last lines name the regime with the
largest p95 and its ratio to the fleet regime's p95 (the first row), and check that every
route got a plan (``optimal``, or ``acceptable`` with a named reason) no longer than
TOPP-RA's x 1.005.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import sys
import time
from dataclasses import asdict
from itertools import product
from typing import Any

from bench.fleet_bench import Row, named_reason, pct, plan_row, verdict
from examples.warehouse_routes import LIMITS, warehouse_route
from model.params import default_robot
from planners import warm_up

DURATION_OK = 1.005


def regimes() -> list[tuple[str, dict[str, float], dict[str, float]]]:
    """(name, limits, robot fields) of every regime; the fleet's first."""
    robot = default_robot().model_dump()
    m, j = robot["platform_mass"], robot["platform_inertia"]
    out: list[tuple[str, dict[str, float], dict[str, float]]] = [("fleet", dict(LIMITS), {})]
    for torque, speed in product((0.2, 0.6, 2.0), (0.5, 1.5, 3.0)):
        limits = {"motor_torque": torque, "speed": speed}
        if limits != LIMITS:
            out.append((f"T {torque} N m, v {speed} m/s", limits, {}))
    variants = {
        "mass x4": {"platform_mass": 4 * m, "platform_inertia": 4 * j},
        "mass / 4": {"platform_mass": m / 4, "platform_inertia": j / 4},
        "half track x2": {"half_track": 2 * robot["half_track"]},
        "half track / 2": {"half_track": robot["half_track"] / 2},
        "wheel radius x2": {"wheel_radius": 2 * robot["wheel_radius"]},
        "gear ratio x2": {"gear_ratio": 2 * robot["gear_ratio"]},
        "yaw inertia x5": {"platform_inertia": 5 * j},
        "centre of mass +0.1 m": {"com_offset": 0.1},
    }
    out += [(name, dict(LIMITS), fields) for name, fields in variants.items()]
    return out


def request(n: int, seed: int, limits: dict[str, float], robot: dict[str, float]) -> dict[str, Any]:
    req = warehouse_route(n, seed)
    req["limits"] = {**req["limits"], **limits}
    if robot:
        req["robot"] = {**default_robot().model_dump(), **robot}
    return req


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, default=10, help="waypoints per route")
    ap.add_argument("--routes", type=int, default=4, help="routes per regime")
    ap.add_argument("--seed", type=int, default=7300)
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    built = warm_up()
    print(f"warm-up: {built} NLPs built in {time.perf_counter() - start:.1f} s")
    print(
        f"{'regime':>24s} {'p50 x TOPP':>10s} {'p95 x TOPP':>10s} {'p95 s':>6s} "
        f"{'iters p50/max':>13s} {'solves p50/max':>14s} {'dur/TOPP med':>12s} {'max':>6s} "
        "statuses"
    )
    table: list[tuple[str, float]] = []
    all_rows: list[tuple[str, Row]] = []
    for name, limits, robot in regimes():
        rows: list[Row] = []
        for seed in range(args.seed, args.seed + args.routes):
            # a new request in every regime: the limits or the robot differ from the
            # other regimes' requests of the same seed
            rows.append(plan_row(args.n, seed, request(args.n, seed, limits, robot)))
        all_rows += [(name, r) for r in rows]
        statuses: dict[str, int] = {}
        for r in rows:
            statuses[r.status] = statuses.get(r.status, 0) + 1
        p95 = pct([r.ratio for r in rows], 95)
        table.append((name, p95))
        its = [float(r.iterations) for r in rows]
        solves = [float(r.solves) for r in rows]
        dur = [r.duration_ratio for r in rows]
        print(
            f"{name:>24s} {pct([r.ratio for r in rows], 50):10.1f} {p95:10.1f} "
            f"{pct([r.wall for r in rows], 95):6.2f} {pct(its, 50):6.0f}/{max(its):<6.0f} "
            f"{pct(solves, 50):7.0f}/{max(solves):<6.0f} {pct(dur, 50):12.3f} {max(dur):6.3f} "
            + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())),
            flush=True,
        )
        for r in rows:
            if r.status != "optimal":
                print(f"{'':>26s}seed {r.seed}: {r.message}")
    worst, worst_p95 = max(table[1:], key=lambda kv: kv[1])
    print(
        f"\nslowest regime: {worst}, p95 {worst_p95:.1f}x TOPP-RA = "
        f"{worst_p95 / table[0][1]:.1f} x the fleet regime's {table[0][1]:.1f}x"
    )
    planned = [(n, r) for n, r in all_rows if named_reason(r.status, r.message)]
    print(
        f"a plan for every route, acceptable only with a named reason: "
        f"{len(planned)}/{len(all_rows)}: {verdict(len(planned) == len(all_rows))}"
    )
    longest = max(r.duration_ratio for _, r in all_rows)
    print(
        f"durations / TOPP-RA at most {longest:.4f} (<= {DURATION_OK}): "
        f"{verdict(longest <= DURATION_OK)}"
    )
    print(f"took {time.perf_counter() - start:.0f} s")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump([{"regime": n, **asdict(r)} for n, r in all_rows], fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""General bench: plans for routes unlike the warehouse grid, with limits drawn per route.

Run from the repository root (about 2 minutes for the default 30 routes of 10 waypoints):

    PYTHONPATH=. .venv/bin/python bench/general_bench.py [--n 10] [--routes 30] [--seed 0]
        [--json out.json]

Routes: ``examples/general_routes.py`` (legs of 0.6-8 m in any direction, turns of up to
2.2 rad, stops, corridors, goal headings; ``motor_torque`` 0.25-1.2 N m, and on some routes
``speed``, ``angular_speed``, ``motor_power``, ``motor_speed``). Each route is planned once by
``plan()`` in this process (after ``planners.warm_up()``, as a service worker), never seen
before. TOPP-RA (``bench/toppra_baseline.py``) on the same waypoints gives the time scale; it
knows the torque and speed limits only, so our duration over its duration is printed only for
routes with no other limit.

Per route: status, wall time, its ratio to TOPP-RA's compute time, the share spent building,
IPOPT iterations, solves, refinement rounds, the largest dense limit ratio and its family.
Per class of routes (torque/speed only, with angular_speed, with motor_power, with
motor_speed): p50 / p95 of the wall-time ratio, statuses, the largest dense ratio. The
verdict lines check what holds for every request: a plan for each (optimal, or acceptable
with a named reason), the dense limit ratios within 1.001 wherever the status is optimal, and
the limits within 1.001 on every returned sample (states and torque references).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np

from bench.fleet_bench import named_reason
from bench.toppra_baseline import toppra_plan
from examples.general_routes import general_route
from planners import PlanProblem, PlanStatus, plan, warm_up

#: the limits TOPP-RA's baseline knows (its duration is comparable only with these)
TOPPRA_LIMITS = {"motor_torque", "speed"}
DENSE_OK = 1.001
CLASSES = ("angular_speed", "motor_power", "motor_speed")


@dataclass
class Row:
    seed: int
    limits: dict[str, float]
    status: str
    message: str
    wall: float
    build: float
    iterations: int
    solves: int
    refinements: int
    dense_family: str
    dense_max: float
    sample_family: str
    sample_max: float
    duration: float
    toppra_seconds: float
    toppra_duration: float

    @property
    def ratio(self) -> float:
        return self.wall / self.toppra_seconds

    @property
    def comparable(self) -> bool:
        return set(self.limits) <= TOPPRA_LIMITS

    @property
    def kind(self) -> str:
        return next((c for c in CLASSES if c in self.limits), "torque/speed")


def run_one(n: int, seed: int) -> Row:
    req = general_route(n, seed)
    problem = PlanProblem.from_request(req)
    tr = toppra_plan(problem)
    t0 = time.perf_counter()
    res = plan(problem)
    wall = time.perf_counter() - t0
    dense = res.verification.dense_limit_ratios if res.verification else {}
    fam, worst = max(dense.items(), key=lambda kv: kv[1], default=("", math.nan))
    on_samples = res.verification.limit_ratios if res.verification else {}
    s_fam, s_worst = max(on_samples.items(), key=lambda kv: kv[1], default=("", math.nan))
    return Row(
        seed=seed,
        limits=req["limits"],
        status=res.status.value,
        message=res.message,
        wall=wall,
        build=res.solver.build_seconds,
        iterations=res.solver.iterations,
        solves=res.solver.solves,
        refinements=res.solver.refinements,
        dense_family=fam,
        dense_max=worst,
        sample_family=s_fam,
        sample_max=s_worst,
        duration=res.duration if res.duration is not None else math.nan,
        toppra_seconds=tr.seconds,
        toppra_duration=tr.duration,
    )


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if values else math.nan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, default=10, help="waypoints per route")
    ap.add_argument("--routes", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    built = warm_up()
    print(f"warm-up: {built} NLPs built in {time.perf_counter() - t0:.1f} s")
    print(
        f"{'seed':>4s} {'class':>13s} {'status':>10s} {'wall s':>7s} {'x TOPP':>7s} "
        f"{'build':>6s} {'iters':>5s} {'solves':>6s} {'refine':>6s} {'dense max':>24s} "
        f"{'samples max':>24s} {'dur/TOPP':>8s}"
    )
    rows: list[Row] = []
    for seed in range(args.seed, args.seed + args.routes):
        r = run_one(args.n, seed)
        rows.append(r)
        dur = f"{r.duration / r.toppra_duration:8.3f}" if r.comparable else f"{'-':>8s}"
        print(
            f"{r.seed:4d} {r.kind:>13s} {r.status:>10s} {r.wall:7.3f} {r.ratio:7.1f} "
            f"{r.build / r.wall:6.1%} {r.iterations:5d} {r.solves:6d} {r.refinements:6d} "
            f"{r.dense_family:>15s} {r.dense_max:8.5f} {r.sample_family:>15s} "
            f"{r.sample_max:8.5f} {dur}",
            flush=True,
        )
        if r.status != PlanStatus.optimal.value:
            print(f"       {r.message}")
    print(
        f"\n{'class':>13s} {'routes':>6s} {'p50 x TOPP':>10s} {'p95 x TOPP':>10s} "
        f"{'p95 s':>7s} {'statuses':>26s} {'dense max':>9s}"
    )
    for kind in ("torque/speed", *CLASSES):
        rs = [r for r in rows if r.kind == kind]
        if not rs:
            continue
        st: dict[str, int] = {}
        for r in rs:
            st[r.status] = st.get(r.status, 0) + 1
        print(
            f"{kind:>13s} {len(rs):6d} {pct([r.ratio for r in rs], 50):10.1f} "
            f"{pct([r.ratio for r in rs], 95):10.1f} {pct([r.wall for r in rs], 95):7.2f} "
            f"{', '.join(f'{k} {v}' for k, v in sorted(st.items())):>26s} "
            f"{max(r.dense_max for r in rs):9.5f}"
        )
    comparable = [r.duration / r.toppra_duration for r in rows if r.comparable]
    if comparable:
        print(
            f"\nduration / TOPP-RA on the {len(comparable)} torque/speed routes: median "
            f"{pct(comparable, 50):.3f}, max {max(comparable):.3f}"
        )
    planned = [r for r in rows if r.status in ("optimal", "acceptable")]
    unnamed = [r for r in planned if not named_reason(r.status, r.message)]
    loose = [r for r in rows if r.status == "optimal" and not r.dense_max <= DENSE_OK]
    # an acceptable plan may still exceed the limits it names (its message)
    over = [
        r
        for r in planned
        if not r.sample_max <= DENSE_OK
        and not (r.status == "acceptable" and r.sample_family in r.message)
    ]
    print(
        f"a plan for every route, acceptable only with a named reason: "
        f"{len(planned)}/{len(rows)}, {len(unnamed)} unnamed: "
        f"{'PASS' if len(planned) == len(rows) and not unnamed else 'FAIL'}"
    )
    print(
        f"optimal plans within {DENSE_OK} of every limit on the dense check: "
        f"{len(loose)} outside: {'PASS' if not loose else 'FAIL'}"
    )
    print(
        f"every returned sample (states and torque references) within {DENSE_OK} of every "
        f"limit it does not name: {len(over)} plans outside: {'PASS' if not over else 'FAIL'}"
    )
    acc = [r for r in rows if r.status == "acceptable"]
    print(f"acceptable (a limit still exceeded between mesh points, named): {len(acc)}/{len(rows)}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump([asdict(r) for r in rows], f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

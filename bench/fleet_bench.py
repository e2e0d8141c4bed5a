"""Fleet bench: plans for routes the planner has never seen, as a fleet planner waits for them.

Run from the repository root (about 8 minutes with the HTTP part on a 2-core machine):

    PYTHONPATH=. .venv/bin/python bench/fleet_bench.py [--routes 10] [--sizes 5,10,20,50,100,200]
        [--seed 1000] [--no-http] [--http-routes 10] [--json out.json]

Routes: ``examples/warehouse_routes.py`` (aisle grid, legs of 1-6 m, 90-degree turns, some
stops, a corridor on some, a goal heading on some; ``motor_torque`` 0.6 N m, ``speed``
1.5 m/s, the default robot), ``--routes`` of each size N (waypoints), seeds from ``--seed``.

A. ``plan()`` in this process, each route once (the process has solved other routes before,
   never this one; solver structures built for earlier routes stay cached, as in a service,
   and the process first builds the common NLPs as a service worker does in its warm-up,
   ``planners.warm_up``). The sizes are interleaved (the first route of every N, then the
   second of every N, ...), so that the machine's drift falls on every N alike.
   Per route: wall time, the share spent building NLPs, IPOPT iterations, status, duration,
   open-loop re-simulation error; and TOPP-RA (``bench/toppra_baseline.py``: cubic spline,
   400 grid points) on the same waypoints in the same run: its wall time and duration. Per N:
   p50 / p95 of the wall time, in seconds and over TOPP-RA's time, the largest building
   share, iterations, statuses, our duration over TOPP-RA's (median, max), and the growth
   p50(N=200) / p50(N=50).
B. ``time_limit`` 0.2 s on every N = 200 route (``plan()``): wall time, status, checks.
C. HTTP end to end (client side, ``python -m app`` on loopback, one worker): the same routes
   with ``currents: false`` and with the default currents (p50 per N); repeats of
   ``square-4m`` and ``long-route-30`` (``currents: false``, p50 of 10) and of ``square-4m``
   with currents; ``time_limit: 0.2`` on the N = 200 routes.

Machines of this kind differ in speed, so every time target of the fleet is judged as a ratio
to TOPP-RA's compute time on the same waypoints in the same run (the targets' seconds are
those ratios times 25 ms, TOPP-RA's time where they were set); the printed "scale" is this
machine's TOPP-RA median over 25 ms. The machine's speed drifts within a run (2-4x within an
hour on a shared host), so each HTTP target of part C is multiplied by the scale measured
beside it instead (:func:`local_scale`: TOPP-RA on one route of each size, just before and
just after that figure's requests; both scales are printed).
"""

from __future__ import annotations

import os

# one thread per process, as the service's workers run (MUMPS's and OpenBLAS's helper
# threads otherwise spin on the other core)
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import httpx
import numpy as np

from bench.http_bench import Server
from bench.toppra_baseline import toppra_plan
from examples.warehouse_routes import warehouse_route
from model import native
from planners import PlanProblem, PlanStatus, plan, warm_up
from planners.forked import idle_cores
from planners.transcription import COMMON_FAMILIES, interval_functions

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "examples" / "scenarios"
#: TOPP-RA's time [s] on the machine where the targets' seconds were set
REFERENCE_TOPPRA = 0.025
#: p95 of plan() wall time over TOPP-RA's time, per N
P95_TARGETS = {10: 10.0, 50: 40.0, 200: 120.0}
GROWTH_TARGET = 4.5
BUILD_SHARE_TARGET = 0.10
DURATION_MAX = 1.005
DURATION_MEDIAN = 0.97
RESIM_200 = 0.05  # m at the goal
TIME_LIMIT = 0.2
TIME_LIMIT_ANSWER = 0.35  # s, scaled
HTTP_TARGETS = {"square-4m currents": 0.5, "square-4m repeat": 0.060, "long-route-30 repeat": 0.450}


@dataclass
class Row:
    n: int
    seed: int
    status: str
    message: str
    wall: float
    build: float
    solve: float
    iterations: int
    solves: int
    intervals: int
    duration: float
    resim: float
    dense_max: float
    toppra_seconds: float
    toppra_duration: float

    @property
    def ratio(self) -> float:
        return self.wall / self.toppra_seconds

    @property
    def duration_ratio(self) -> float:
        return self.duration / self.toppra_duration


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if values else math.nan


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


#: words of the planner's messages that name why a plan is ``acceptable`` and not
#: ``optimal``: a limit still exceeded between mesh points, IPOPT's acceptable tolerance, the
#: time limit, the open-loop drift note (``planners.solve._drift_note``)
NAMED_REASONS = ("exceeds", "acceptable tolerance", "time limit", "miss a waypoint")


def named_reason(status: str, message: str) -> bool:
    """Whether a plan of ``status`` is one the benches accept: ``optimal``, or ``acceptable``
    with a named reason (:data:`NAMED_REASONS`)."""
    return status == "optimal" or (
        status == "acceptable" and any(x in message for x in NAMED_REASONS)
    )


def plan_row(n: int, seed: int, req: dict[str, Any]) -> Row:
    problem = PlanProblem.from_request(req)
    tr = toppra_plan(problem)
    t0 = time.perf_counter()
    res = plan(problem)
    wall = time.perf_counter() - t0
    ver = res.verification
    return Row(
        n=n,
        seed=seed,
        status=res.status.value,
        message=res.message,
        wall=wall,
        build=res.solver.build_seconds,
        solve=res.solver.solve_seconds,
        iterations=res.solver.iterations,
        solves=res.solver.solves,
        intervals=sum(res.mesh),
        duration=res.duration if res.duration is not None else math.nan,
        resim=ver.resim_final_error if ver else math.nan,
        dense_max=max(ver.dense_limit_ratios.values()) if ver else math.nan,
        toppra_seconds=tr.seconds,
        toppra_duration=tr.duration,
    )


def section_a(sizes: list[int], routes: int, seed0: int) -> tuple[list[Row], list[str]]:
    print("\n== A. plan() on new routes, TOPP-RA on the same waypoints")
    print(
        f"{'N':>4s} {'seed':>5s} {'status':>10s} {'wall s':>7s} {'x TOPP':>7s} {'build':>6s} "
        f"{'iters':>5s} {'solves':>6s} {'ints':>5s} {'dur s':>8s} {'/TOPP':>6s} {'resim mm':>8s} "
        f"{'dense':>7s} {'TOPP ms':>7s}"
    )
    rows: list[Row] = []
    # the sizes interleaved (every N's k-th route, then every N's next one), so that this
    # machine's drift in speed over the minutes of the section falls on every N alike: a
    # slower minute spent on the N=200 routes alone moved the growth p50(200) / p50(50)
    # from 3.2 to 4.6 between two runs of the same code
    for k in range(routes):
        for n in sizes:
            seed = seed0 + k
            r = plan_row(n, seed, warehouse_route(n, seed))
            rows.append(r)
            print(
                f"{n:4d} {seed:5d} {r.status:>10s} {r.wall:7.2f} {r.ratio:7.1f} "
                f"{r.build / r.wall:6.1%} {r.iterations:5d} {r.solves:6d} {r.intervals:5d} "
                f"{r.duration:8.2f} {r.duration_ratio:6.3f} {r.resim * 1e3:8.2f} "
                f"{r.dense_max:7.4f} {r.toppra_seconds * 1e3:7.1f}",
                flush=True,
            )
            if r.status != PlanStatus.optimal.value:
                print(f"       {r.message}")
    verdicts: list[str] = []
    print(
        f"\n{'N':>4s} {'p50 s':>7s} {'p95 s':>7s} {'p95 x TOPP':>10s} {'TOPP p50 ms':>11s} "
        f"{'build max':>9s} {'iters p50':>9s} {'statuses':>22s} {'dur/TOPP p50':>12s} "
        f"{'max':>6s}"
    )
    p50: dict[int, float] = {}
    for n in sizes:
        rs = [r for r in rows if r.n == n]
        walls = [r.wall for r in rs]
        p50[n] = pct(walls, 50)
        statuses: dict[str, int] = {}
        for r in rs:
            statuses[r.status] = statuses.get(r.status, 0) + 1
        ratios = [r.duration_ratio for r in rs]
        st = ", ".join(f"{k} {v}" for k, v in sorted(statuses.items()))
        print(
            f"{n:4d} {p50[n]:7.2f} {pct(walls, 95):7.2f} {pct([r.ratio for r in rs], 95):10.1f} "
            f"{pct([r.toppra_seconds for r in rs], 50) * 1e3:11.1f} "
            f"{max(r.build / r.wall for r in rs):9.1%} {pct([r.iterations for r in rs], 50):9.0f} "
            f"{st:>22s} {pct(ratios, 50):12.3f} {max(ratios):6.3f}"
        )
        if n in P95_TARGETS:
            got = pct([r.ratio for r in rs], 95)
            ok = got <= P95_TARGETS[n]
            verdicts.append(
                f"N={n} plan() p95 {got:.1f} x TOPP-RA (target <= {P95_TARGETS[n]:g}x): "
                f"{verdict(ok)}"
            )
    if 50 in p50 and 200 in p50:
        growth = p50[200] / p50[50]
        verdicts.append(
            f"growth p50(N=200) / p50(N=50) = {growth:.2f} (target <= {GROWTH_TARGET}): "
            f"{verdict(growth <= GROWTH_TARGET)}"
        )
    share = max(r.build / r.wall for r in rows)
    verdicts.append(
        f"building at most {share:.1%} of a request (target <= 10 %): "
        f"{verdict(share <= BUILD_SHARE_TARGET)}"
    )
    bad = [r for r in rows if r.status not in ("optimal", "acceptable")]
    acceptable = [r for r in rows if r.status == "acceptable"]
    unnamed = [r for r in acceptable if not named_reason(r.status, r.message)]
    verdicts.append(
        f"statuses: {len(rows) - len(bad)}/{len(rows)} with a plan, {len(unnamed)} acceptable "
        f"without a named reason: {verdict(not bad and not unnamed)}"
    )
    ratios = [r.duration_ratio for r in rows]
    verdicts.append(
        f"durations / TOPP-RA: max {max(ratios):.4f} (target <= {DURATION_MAX}), median "
        f"{pct(ratios, 50):.4f} (target <= {DURATION_MEDIAN}): "
        f"{verdict(max(ratios) <= DURATION_MAX and pct(ratios, 50) <= DURATION_MEDIAN)}"
    )
    big = [r for r in rows if r.n == 200]
    if big:
        worst = max(r.resim for r in big)
        verdicts.append(
            f"N=200 re-simulation at the goal at most {worst * 1e3:.1f} mm (target <= 50 mm): "
            f"{verdict(worst <= RESIM_200)}"
        )
    return rows, verdicts


def section_b(n: int, routes: int, seed0: int, scale: float) -> list[str]:
    print(f"\n== B. time_limit {TIME_LIMIT} s on N={n} routes (plan())")
    walls, oks = [], []
    for k in range(routes):
        problem = PlanProblem.from_request(warehouse_route(n, seed0 + k))
        t0 = time.perf_counter()
        res = plan(problem, time_limit=TIME_LIMIT)
        wall = time.perf_counter() - t0
        ver = res.verification
        ok = (
            res.status.ok
            and ver is not None
            and max(ver.limit_ratios.values()) <= 1.001
            and ver.resim_max_waypoint_error <= 0.05
        )
        walls.append(wall)
        oks.append(ok)
        print(
            f"  seed {seed0 + k}: {wall:.3f} s {res.status.value} duration {res.duration:.1f} s "
            f"checks {'ok' if ok else 'FAILED'}"
        )
    target = TIME_LIMIT_ANSWER * scale
    return [
        f"plan() time_limit {TIME_LIMIT} s on N={n}: max {max(walls):.3f} s, every answer a "
        f"checked plan: {all(oks)} (target: within {target:.3f} s = 0.35 s x scale over HTTP)"
    ]


def local_scale(sizes: list[int], seed0: int) -> float:
    """This machine's speed now: TOPP-RA's median compute time on one route of each size in
    ``sizes`` (the mix whose median gives the run's scale), over REFERENCE_TOPPRA."""
    seconds = [
        toppra_plan(PlanProblem.from_request(warehouse_route(n, seed0))).seconds for n in sizes
    ]
    return statistics.median(seconds) / REFERENCE_TOPPRA


def _post(client: httpx.Client, body: dict[str, Any]) -> tuple[float, int, dict[str, Any]]:
    t0 = time.perf_counter()
    r = client.post("/v1/plan", json=body)
    wall = time.perf_counter() - t0
    return wall, r.status_code, r.json()


def _scenario(name: str) -> dict[str, Any]:
    with (SCENARIOS / f"{name}.json").open(encoding="utf-8") as f:
        body: dict[str, Any] = json.load(f)["request"]
    return body


def section_c(sizes: list[int], routes: int, seed0: int, scale: float) -> list[str]:
    print("\n== C. HTTP end to end (client side, one worker)")
    verdicts: list[str] = []
    server = Server(workers=1)
    try:
        with httpx.Client(base_url=server.url, timeout=600) as client:
            print(f"{'N':>4s} {'currents false p50 s':>20s} {'with currents p50 s':>20s}")
            for n in sizes:
                off, on = [], []
                for k in range(routes):
                    req = warehouse_route(n, seed0 + k)
                    w, code, _ = _post(client, {**req, "currents": False})
                    off.append(w if code == 200 else math.nan)
                    w, code, _ = _post(client, req)
                    on.append(w if code == 200 else math.nan)
                print(f"{n:4d} {pct(off, 50):20.3f} {pct(on, 50):20.3f}", flush=True)
            figures: dict[str, float] = {}
            reps = {
                "square-4m repeat": {**_scenario("square-4m"), "currents": False},
                "long-route-30 repeat": {**_scenario("long-route-30"), "currents": False},
                "square-4m currents": _scenario("square-4m"),
            }
            local: dict[str, float] = {}
            for name, body in reps.items():
                walls = []
                before = local_scale(sizes, seed0)
                for _ in range(11):
                    w, code, _ = _post(client, body)
                    walls.append(w)
                figures[name] = pct(walls[1:], 50)
                local[name] = 0.5 * (before + local_scale(sizes, seed0))
            for name, got in figures.items():
                # the machine's speed drifts within a run (2-4x within an hour here), so each
                # repeat figure is judged by TOPP-RA timed beside it (before and after it)
                target = HTTP_TARGETS[name] * local[name]
                verdicts.append(
                    f"HTTP {name}: p50 {got * 1e3:.0f} ms (target <= {target * 1e3:.0f} ms = "
                    f"{HTTP_TARGETS[name] * 1e3:.0f} ms x scale {local[name]:.2f} beside it; "
                    f"x the run's scale {scale:.2f}: {HTTP_TARGETS[name] * scale * 1e3:.0f} ms): "
                    f"{verdict(got <= target)}"
                )
            if 200 in sizes:
                walls, oks = [], []
                before = local_scale(sizes, seed0)
                for k in range(routes):
                    body = {**warehouse_route(200, seed0 + k), "currents": False}
                    w, code, plan_ = _post(client, {**body, "time_limit": TIME_LIMIT})
                    walls.append(w)
                    oks.append(code == 200 and plan_.get("verification") is not None)
                beside = 0.5 * (before + local_scale(sizes, seed0))
                target = TIME_LIMIT_ANSWER * beside
                verdicts.append(
                    f"HTTP time_limit {TIME_LIMIT} s on N=200: every answer 200 and verified "
                    f"{all(oks)}, max {max(walls):.3f} s (target <= {target:.3f} s = 0.35 s x "
                    f"scale {beside:.2f} beside it; x the run's scale {scale:.2f}: "
                    f"{TIME_LIMIT_ANSWER * scale:.3f} s): "
                    f"{verdict(all(oks) and max(walls) <= target)}"
                )
    finally:
        server.stop()
    return verdicts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--routes", type=int, default=10)
    ap.add_argument("--sizes", default="5,10,20,50,100,200")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--no-http", action="store_true")
    ap.add_argument("--no-warm-up", action="store_true", help="skip planners.warm_up()")
    ap.add_argument("--http-routes", type=int, default=None, help="routes per N over HTTP")
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    start = time.perf_counter()
    print(
        f"fleet bench | python {platform.python_version()} casadi {ca.CasadiMeta.version()} | "
        f"{platform.machine()} | {os.cpu_count()} cores | load {os.getloadavg()[0]:.2f}"
    )
    t0 = time.perf_counter()
    built = 0 if args.no_warm_up else warm_up()
    print(
        f"warm-up as a service worker does it: {built} NLPs built in "
        f"{time.perf_counter() - t0:.1f} s (planners.warm_up; --no-warm-up skips it)"
        if not args.no_warm_up
        else "no warm-up: the first routes build their NLPs"
    )
    compiled = interval_functions(COMMON_FAMILIES[0]).rows.is_a("External")
    print(
        "interval functions: "
        + (
            f"compiled (model.native, {native.library_dir()})"
            if compiled
            else f"interpreted (PLANNER_NATIVE={native.mode()}, compiler {native.compiler()})"
        )
    )
    mode = os.environ.get("PLANNER_WINDOW_PROCESSES", "auto")
    print(
        f"window processes: PLANNER_WINDOW_PROCESSES={mode} (auto: a forked helper for a "
        f"long route's second chain of windows when a core is idle; idle now: {idle_cores()}; "
        "PLANNER_WINDOW_PROCESSES=1 measures one chain)"
    )
    rows, verdicts = section_a(sizes, args.routes, args.seed)
    scale = statistics.median(r.toppra_seconds for r in rows) / REFERENCE_TOPPRA
    print(f"\nscale: TOPP-RA median {scale * REFERENCE_TOPPRA * 1e3:.1f} ms = {scale:.2f} x 25 ms")
    if 200 in sizes:
        verdicts += section_b(200, args.routes, args.seed, scale)
    if not args.no_http:
        verdicts += section_c(sizes, args.http_routes or args.routes, args.seed, scale)
    if args.json:
        args.json.write_text(json.dumps([asdict(r) for r in rows], indent=1), encoding="utf-8")
    took = time.perf_counter() - start
    print(f"\n== summary (load at the end {os.getloadavg()[0]:.2f}, {took:.0f} s)")
    for line in verdicts:
        print(f"  {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

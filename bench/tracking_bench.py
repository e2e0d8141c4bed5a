"""Tracking benchmark: the closed-loop tracking figures and bounds per scenario.

Run from the repository root:

    PYTHONPATH=. .venv/bin/python bench/tracking_bench.py [--scenarios NAME ...] [--noise] [--srm]

For every scenario of ``examples/scenarios/`` (planned once with the default planner):

A. nominal plant, ideal torque loop, default controller (100 Hz, RK4 plant at 1 kHz): the
   largest distance between the robot and the plan at the same time, the largest and RMS
   cross-track error, the final error, and the plan's own kinematic inconsistency
   (:func:`tracking.kinematic_inconsistency`, 0.5 s windows), the floor for any controller;
B. plant +20 % platform mass, +20 % platform inertia, wheel radius -3 %: open loop (plan
   torques through ``model.direct.simulate``) and closed loop, final and cross-track errors,
   arrival delay, lowest speed scale, largest |T| and the share of time at the limit;
C. rolling resistance C_rr = 0.03 (v_s = 1 mm/s) the plan does not know, closed loop with and
   without integral action: final error and the steady along-track lag in the cruise;
D. (``--noise``) B again with 1 mm position noise (seed 0) and a 10 ms measurement delay;
E. (``--srm``) the switching-level SRM drives in the loop (:class:`tracking.SrmTorqueLoop`,
   default motor, 1 us step) against twice the ideal loop's bounds: the nominal plant on the
   scenario plans and on plans made with ``limits.motor_envelope`` (max |p - p_plan|, cross-
   track, final error, arrival), the B plant (final, cross-track), C with integral action
   (final); with the drives' largest delivered torque, largest period-mean torque, mean
   tracking error, peak phase current and the share of flagged (untracked) buckets.

The PASS/FAIL lines are the tracking bounds (nominal: 2 mm, time-indexed; the plans are
consistent with their own kinematics to 1.5 mm per 0.5 s, which the planner ensures and the
table shows).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from planners import PlanProblem, plan
from tracking import (
    ControllerOptions,
    PlantPerturbation,
    Reference,
    SimulationOptions,
    SrmTorqueLoop,
    closed_loop,
    compute_gains,
    kinematic_inconsistency,
    track,
)

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "examples" / "scenarios"
PERTURBED = PlantPerturbation(
    platform_mass_scale=1.2, platform_inertia_scale=1.2, wheel_radius_scale=0.97
)
ROLLING = PlantPerturbation(rolling_resistance=0.03, rolling_smoothing_speed=1e-3)


def _request(name: str) -> dict[str, Any]:
    with (SCENARIOS / f"{name}.json").open(encoding="utf-8") as f:
        body: dict[str, Any] = json.load(f)["request"]
    return body


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenarios", nargs="*", help="subset of scenario names")
    ap.add_argument("--noise", action="store_true", help="also run section D")
    ap.add_argument("--srm", action="store_true", help="also run section E (SRM drives)")
    args = ap.parse_args(argv)
    names = args.scenarios or sorted(p.stem for p in SCENARIOS.glob("*.json"))
    t_start = time.perf_counter()
    print(
        f"tracking bench {dt.datetime.now().isoformat(timespec='seconds')} | python "
        f"{platform.python_version()} casadi {ca.CasadiMeta.version()} | "
        f"{platform.machine()} | load average {os.getloadavg()[0]:.2f}"
    )
    fails: list[str] = []
    planned = {}
    for name in names:
        problem = PlanProblem.from_request(_request(name))
        result = plan(problem)
        if not result.status.ok:
            print(f"{name}: plan {result.status}: {result.message}")
            fails.append(f"{name} plan")
            continue
        planned[name] = (problem, result, Reference.from_plan(result))

    print("\n== A. nominal plant, ideal torque loop")
    print(
        f"{'scenario':17s} {'dur s':>7s} {'max|p-p_plan| mm':>16s} {'max ct mm':>9s} "
        f"{'rms ct mm':>9s} {'final mm':>9s} {'plan incons. mm':>15s} {'run s':>6s}"
    )
    opts = ControllerOptions()
    for name, (problem, _, ref) in planned.items():
        t0 = time.perf_counter()
        g = compute_gains(ref, problem.robot, problem.limits.motor_torque, opts)
        run = closed_loop(ref, g, problem.robot, problem.robot, opts)
        inside = run.t <= ref.duration + 1e-9
        dev = float(np.max(np.hypot(*(run.states[inside, :2] - ref.state(run.t[inside])[:, :2]).T)))
        own = kinematic_inconsistency(ref)
        print(
            f"{name:17s} {ref.duration:7.3f} {dev * 1e3:16.3f} "
            f"{run.max_cross_track_error * 1e3:9.3f} {run.rms_cross_track_error * 1e3:9.3f} "
            f"{run.final_error * 1e3:9.4f} {own * 1e3:15.3f} {time.perf_counter() - t0:6.1f}"
        )
        if dev > 2e-3:
            fails.append(f"{name} nominal {dev * 1e3:.3f} mm")

    def wrong_model(section: str, sim: SimulationOptions) -> None:
        print(f"\n== {section}: plant +20 % m1, +20 % J1, r -3 %")
        print(
            f"{'scenario':17s} {'OL final m':>10s} {'OL ct m':>8s} {'CL final mm':>11s} "
            f"{'CL max ct mm':>12s} {'CL rms ct mm':>12s} {'late s':>6s} {'min sigma':>9s} "
            f"{'max|T| N m':>10s} {'T_max':>5s} {'at lim':>6s} {'run s':>6s}"
        )
        for name, (problem, result, ref) in planned.items():
            t0 = time.perf_counter()
            limit = problem.limits.motor_torque
            c = track(result, problem.robot, limit, PERTURBED, simulation=sim)
            cl, ol = c.closed_loop, c.open_loop
            print(
                f"{name:17s} {ol.final_error:10.3f} {ol.max_cross_track_error:8.3f} "
                f"{cl.final_error * 1e3:11.3f} {cl.max_cross_track_error * 1e3:12.3f} "
                f"{cl.rms_cross_track_error * 1e3:12.3f} {cl.arrival_time - ref.duration:6.2f} "
                f"{np.min(cl.speed_scale):9.3f} {cl.max_torque:10.4f} {limit:5.2f} "
                f"{cl.saturation_share:6.1%} {time.perf_counter() - t0:6.1f}"
            )
            ok = (
                cl.final_error <= 0.02
                and cl.max_cross_track_error <= 0.05
                and cl.max_torque <= limit * (1 + 1e-12)
                and ol.final_error > 0.1
            )
            if not ok:
                fails.append(f"{name} {section}")

    wrong_model("B", SimulationOptions())

    print("\n== C. rolling resistance C_rr = 0.03 unknown to the plan")
    print(
        f"{'scenario':17s} {'OL final m':>10s} {'I final mm':>10s} {'I lag mm':>9s} "
        f"{'P final mm':>10s} {'P lag mm':>9s}"
    )
    for name, (problem, result, ref) in planned.items():
        if name not in ("straight-10m", "square-4m", "warehouse-aisles", "slalom-10"):
            continue
        limit = problem.limits.motor_torque
        out = {}
        for integral in (True, False):
            c = track(result, problem.robot, limit, ROLLING, ControllerOptions(integral=integral))
            run = c.closed_loop
            mid = (run.t > ref.duration / 3) & (run.t < 2 * ref.duration / 3)
            out[integral] = (run.final_error, float(np.median(run.controller_error[mid, 0])))
            ol = c.open_loop.final_error
        (fi, li), (fp, lp) = out[True], out[False]
        print(
            f"{name:17s} {ol:10.3f} {fi * 1e3:10.4f} {li * 1e3:9.3f} {fp * 1e3:10.4f} "
            f"{lp * 1e3:9.3f}"
        )
        if fi > 0.01 or not fp > fi:
            fails.append(f"{name} rolling")

    if args.noise:
        wrong_model(
            "D (1 mm noise, 10 ms delay)",
            SimulationOptions(position_noise=1e-3, measurement_delay=0.01),
        )

    if args.srm:
        _srm_section(planned, fails)

    print(f"\n{'PASS' if not fails else 'FAIL'} tracking bounds" + (f": {fails}" if fails else ""))
    print(f"total bench time {time.perf_counter() - t_start:.0f} s")
    return 0 if not fails else 1


def _srm_section(planned: dict[str, tuple[PlanProblem, Any, Reference]], fails: list[str]) -> None:
    """Section E: the SRM drives in the loop, bounds twice the ideal loop's."""

    def run_srm(
        problem: PlanProblem, ref: Reference, plant: Any, opts: ControllerOptions | None = None
    ) -> tuple[Any, Any, float]:
        t0 = time.perf_counter()
        o = opts or ControllerOptions()
        limit = problem.resolved().limits.motor_torque
        g = compute_gains(ref, problem.robot, limit, o)
        loop = SrmTorqueLoop(plant, problem.motor)
        run = closed_loop(ref, g, problem.robot, plant, o, torque_loop=loop)
        return run, loop.stats, time.perf_counter() - t0

    def drive_cols(run: Any, stats: Any, limit: float) -> str:
        flagged = float(np.sum(stats.flagged_buckets)) / max(2 * stats.buckets, 1)
        return (
            f"{(run.max_torque / limit - 1) * 100:+8.2f} "
            f"{(float(np.max(stats.max_period_torque)) / limit - 1) * 100:+8.2f} "
            f"{float(np.max(stats.mean_relative_error)) * 100:7.2f} "
            f"{float(np.max(stats.peak_current)):7.2f} {flagged:8.2%}"
        )

    drive_head = f"{'max|T| %':>8s} {'period %':>8s} {'err %':>7s} {'peak A':>7s} {'flagged':>8s}"

    def nominal(title: str, cases: dict[str, tuple[PlanProblem, Any, Reference]]) -> None:
        print(f"\n== E. SRM drives in the loop, nominal plant, {title}")
        print(
            f"{'scenario':17s} {'dur s':>7s} {'max|p-p_plan| mm':>16s} {'max ct mm':>9s} "
            f"{'final mm':>9s} {'arr s':>6s} {drive_head} {'run s':>6s}"
        )
        for name, (problem, _, ref) in cases.items():
            run, stats, secs = run_srm(problem, ref, problem.robot)
            inside = run.t <= ref.duration + 1e-9
            d = run.states[inside, :2] - ref.state(run.t[inside])[:, :2]
            dev = float(np.max(np.hypot(d[:, 0], d[:, 1])))
            bound = 2.0 * 2e-3
            limit = problem.resolved().limits.motor_torque
            print(
                f"{name:17s} {ref.duration:7.3f} {dev * 1e3:16.3f} "
                f"{run.max_cross_track_error * 1e3:9.3f} {run.final_error * 1e3:9.4f} "
                f"{run.arrival_time - ref.duration:+6.3f} {drive_cols(run, stats, limit)} "
                f"{secs:6.1f}"
            )
            if run.max_cross_track_error > bound or run.final_error > 2e-3:
                fails.append(
                    f"{name} SRM nominal {title} ct {run.max_cross_track_error * 1e3:.1f} mm"
                )

    nominal("scenario plans", planned)
    envelope_plans = {}
    for name in planned:
        body = _request(name)
        body["limits"] = {**body["limits"], "motor_envelope": True}
        ep = PlanProblem.from_request(body)
        res = plan(ep)
        if res.status.ok:
            envelope_plans[name] = (ep, res, Reference.from_plan(res))
        else:
            print(f"{name}: envelope plan {res.status}: {res.message}")
    nominal("plans with limits.motor_envelope", envelope_plans)

    print("\n== E. SRM drives in the loop, plant +20 % m1, +20 % J1, r -3 %")
    print(
        f"{'scenario':17s} {'CL final mm':>11s} {'CL max ct mm':>12s} {'late s':>6s} "
        f"{drive_head} {'run s':>6s}"
    )
    for name, (problem, _, ref) in planned.items():
        run, stats, secs = run_srm(problem, ref, PERTURBED.apply(problem.robot))
        limit = problem.limits.motor_torque
        print(
            f"{name:17s} {run.final_error * 1e3:11.3f} {run.max_cross_track_error * 1e3:12.3f} "
            f"{run.arrival_time - ref.duration:6.2f} {drive_cols(run, stats, limit)} {secs:6.1f}"
        )
        if run.final_error > 0.04 or run.max_cross_track_error > 0.10 or run.diverged:
            fails.append(f"{name} SRM perturbed")

    print("\n== E. SRM drives in the loop, C_rr = 0.03 unknown to the plan, integral action")
    print(f"{'scenario':17s} {'I final mm':>10s} {drive_head} {'run s':>6s}")
    for name, (problem, _, ref) in planned.items():
        if name not in ("straight-10m", "square-4m", "warehouse-aisles", "slalom-10"):
            continue
        run, stats, secs = run_srm(problem, ref, ROLLING.apply(problem.robot))
        limit = problem.limits.motor_torque
        print(
            f"{name:17s} {run.final_error * 1e3:10.4f} {drive_cols(run, stats, limit)} {secs:6.1f}"
        )
        if run.final_error > 0.02:
            fails.append(f"{name} SRM rolling")


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark of the switching-level SRM drive simulation (both wheel motors).

Prints, for the 10 s example trajectory of the default robot and motor
(:mod:`model.srm.example`, motor torques within +-0.36 N m, speeds up to ~1.5 m/s):

1. the compile time of the numba kernel (a fresh ``NUMBA_CACHE_DIR`` in a subprocess) and
   the first-call time with the on-disk cache, and the time to build the motor's tables;
2. the time of one simulation at the default step (best of ``--repeat`` runs, wall and CPU
   time of this process), with the step and the phase-steps per second
   (steps x phases x 2 motors / time); target <= 0.5 s;
3. the accuracy of the default step against a 10x finer one: RMS over all phases and both
   motors of the difference of the instantaneous phase currents sampled every 100 us,
   relative to the peak phase current; target < 2 %;
4. the same measure in the hardest steady case (one motor chopping continuously at 5 rad/s
   and 0.6 N m for 0.1 s) at 1 us, 2 us and the default step against 0.1 us; target < 2 %
   at the default step.

Run: ``.venv/bin/python bench/srm_bench.py`` (``--quick`` skips the fine-step run).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model.params import default_robot
from model.srm.drives import DriveResult, simulate_drives
from model.srm.example import example_trajectory
from model.srm.harness import constant_speed_run
from model.srm.motor import DEFAULT_CONTROL_PERIOD, DEFAULT_STEP
from model.srm.params import default_motor
from model.srm.tables import drive_tables

_COMPILE_SNIPPET = """
import time, numpy as np
t0 = time.perf_counter()
from model.params import default_robot
from model.srm.params import default_motor
from model.srm.drives import simulate_drives
from model.srm.tables import drive_tables
robot, motor = default_robot(), default_motor()
drive_tables(motor)
t1 = time.perf_counter()
t = np.array([0.0, 1e-3])
z = np.zeros(2)
simulate_drives(robot, motor, t, z + 0.3, z + 0.3, z + 10.0, z + 10.0)
t2 = time.perf_counter()
print(f"{t1 - t0:.6f} {t2 - t1:.6f}")
"""


def _first_call(cache_dir: str | None) -> tuple[float, float]:
    """(import + tables, first simulate call) seconds in a fresh interpreter."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run(
        [sys.executable, "-c", _COMPILE_SNIPPET],
        check=True,
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    ).stdout.split()
    return float(out[0]), float(out[1])


def _run(step: float, output_period: float) -> DriveResult:
    tr = _TRAJ
    return simulate_drives(
        _ROBOT,
        _MOTOR,
        tr.t,
        tr.torque_left,
        tr.torque_right,
        tr.motor_speed_left,
        tr.motor_speed_right,
        step=step,
        output_period=output_period,
    )


#: the hardest steady case of ``docs/srm.md``: continuous chopping at low speed, full torque
HARD_SPEED = 5.0  # rad/s
HARD_TORQUE = 0.6  # N m
HARD_DURATION = 0.1  # s

_ROBOT = default_robot()
_MOTOR = default_motor()
_TRAJ = example_trajectory(_ROBOT)


def main() -> None:
    ap = argparse.ArgumentParser(description="SRM drive simulation benchmark")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs (best is reported)")
    ap.add_argument("--quick", action="store_true", help="skip the 10x finer accuracy run")
    args = ap.parse_args()

    motor = _MOTOR
    duration = float(_TRAJ.t[-1] - _TRAJ.t[0])
    print("SRM drive benchmark: default robot, default 8/6 48 V motor, both wheels")
    print(
        f"  trajectory: {duration:.1f} s, {_TRAJ.t.size} samples, |T| <= "
        f"{np.max(np.abs(np.r_[_TRAJ.torque_left, _TRAJ.torque_right])):.2f} N m, motor speed "
        f"<= {np.max(np.r_[_TRAJ.motor_speed_left, _TRAJ.motor_speed_right]):.0f} rad/s, "
        f"V <= {np.max(_TRAJ.states[:, 3]):.2f} m/s"
    )

    # 1. compile and start-up
    with tempfile.TemporaryDirectory() as tmp:
        _, first_fresh = _first_call(tmp)
    imp_cached, first_cached = _first_call(None)
    drive_tables.cache_clear()
    t0 = time.perf_counter()
    drive_tables(motor)
    t_tables = time.perf_counter() - t0
    print(f"  numba compile (fresh cache, first call): {first_fresh:.2f} s")
    print(f"  first call with the on-disk cache:       {first_cached:.2f} s")
    print(f"  fresh interpreter: imports + tables      {imp_cached:.2f} s")
    print(f"  motor tables (flux, reference, freewheel): {t_tables:.2f} s (once per motor)")

    # 2. timing at the default step
    _run(DEFAULT_STEP, 0.01)  # warm (tables and kernel in memory)
    walls, cpus = [], []
    for _ in range(args.repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        res = _run(DEFAULT_STEP, 0.01)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    n_steps = round(duration / DEFAULT_STEP)
    phase_steps = n_steps * motor.phases * 2
    best_wall, best_cpu = min(walls), min(cpus)
    print(
        f"  step {DEFAULT_STEP * 1e6:.2f} us, control period "
        f"{DEFAULT_CONTROL_PERIOD * 1e6:.1f} us, {n_steps} steps per motor, "
        f"{phase_steps:.3g} phase-steps"
    )
    print(
        f"  simulate_drives, 10 s, both motors: best wall {best_wall:.3f} s, best CPU "
        f"{best_cpu:.3f} s (median wall {float(np.median(walls)):.3f} s, {args.repeat} runs)"
        f"  [target <= 0.5 s]"
    )
    print(
        f"  throughput: {phase_steps / best_wall / 1e6:.0f} M phase-steps/s "
        f"({best_wall / (2 * n_steps) * 1e9:.1f} ns per motor-step)"
    )
    print(
        f"  peak phase current {np.max(res.peak_current):.2f} A, energy residual "
        f"{np.max(np.abs(res.energy_residual) / np.abs(res.bus_energy)):.1e} of the bus energy"
    )

    # 3. accuracy against a 10x finer step
    if args.quick:
        return
    period = 100e-6
    coarse = _run(DEFAULT_STEP, period)
    w0 = time.perf_counter()
    fine = _run(DEFAULT_STEP / 10.0, period)
    t_fine = time.perf_counter() - w0
    d = coarse.phase_current_last - fine.phase_current_last
    rms = float(np.sqrt(np.mean(d**2)))
    peak = float(np.max(fine.peak_current))
    dmean = coarse.phase_current_mean - fine.phase_current_mean
    dt = np.max(np.abs(coarse.torque_mean - fine.torque_mean))
    print(
        f"  accuracy vs step {DEFAULT_STEP / 10 * 1e6:.2f} us ({t_fine:.1f} s): RMS phase-"
        f"current difference {rms * 1e3:.1f} mA = {100 * rms / peak:.2f} % of the "
        f"{peak:.2f} A peak  [target < 2 %]"
    )
    print(
        f"    (instantaneous currents every {period * 1e6:.0f} us; bucket means differ by "
        f"{float(np.sqrt(np.mean(dmean**2))) * 1e3:.1f} mA RMS, bucket mean torques by "
        f"<= {dt * 1e3:.1f} mN m)"
    )

    # 4. the hardest steady case: continuous chopping at low speed
    print(
        f"  continuous chopping, {HARD_SPEED:.0f} rad/s, {HARD_TORQUE} N m, "
        f"{HARD_DURATION:.1f} s, one motor (instantaneous currents every {period * 1e6:.0f} us):"
    )
    ref = constant_speed_run(
        motor, HARD_SPEED, HARD_TORQUE, HARD_DURATION, step=1e-7, output_period=period
    )
    peak = float(np.max(ref.current_last))
    for h in sorted({1e-6, 2e-6, DEFAULT_STEP}):
        run = constant_speed_run(
            motor, HARD_SPEED, HARD_TORQUE, HARD_DURATION, step=h, output_period=period
        )
        d = run.current_last - ref.current_last
        rel = float(np.sqrt(np.mean(d**2))) / peak
        print(
            f"    step {h * 1e6:.2f} us against 0.10 us: RMS difference {100 * rel:.2f} % of the "
            f"{peak:.2f} A peak{'  [target < 2 %]' if h == DEFAULT_STEP else ''}"
        )


if __name__ == "__main__":
    main()

"""The drive kernel is resumable: one run of N steps equals k consecutive runs, each started
from the previous one's final state (phase flux linkages, currents, hysteresis modes,
chopping decisions, rotor angle, control-tick phase, time origin and step count).

Asserted on 1.5 s windows of the 10 s example trajectory: 0.5-2.0 s (motoring at 0.18-0.36 N m
while accelerating from 12 to 132 rad/s) and 6.0-7.5 s (torque changing sign, braking at up to
0.17 N m from 146 rad/s):

- cut on bucket boundaries (10 pieces of 0.15 s): every per-bucket output, the final state and
  the energies are identical (bit for bit; the step times are origin + n h with the same n);
- cut anywhere (pieces of 12 347 steps, not a multiple of the control period's steps or of
  the bucket): the final state is identical and the energies agree to 1e-12 relative (only the
  summation order of the accumulators changes);
- :class:`DriveStepper` over 10 intervals equals ``simulate_drives`` over the whole.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from model.params import RobotParams
from model.srm import DriveState, DriveStepper, MotorParams, simulate_drives
from model.srm.example import ExampleTrajectory
from model.srm.motor import DEFAULT_STEP, MotorRun, run_motor

WINDOWS = ((0.5, 2.0), (6.0, 7.5))  # s: motoring while accelerating; sign change, braking
T0, T1 = WINDOWS[1]
OUTPUT = 1e-3


def _window(
    tr: ExampleTrajectory, t0: float = T0, t1: float = T1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    keep = (tr.t >= t0 - 1e-12) & (tr.t <= t1 + 1e-12)
    return tr.t[keep], tr.torque_right[keep], tr.motor_speed_right[keep]


def _chain(
    motor: MotorParams,
    ts: np.ndarray,
    tq: np.ndarray,
    w: np.ndarray,
    pieces: list[int],
    t0: float = T0,
) -> list[MotorRun]:
    runs: list[MotorRun] = []
    state: DriveState | None = None
    done = 0  # steps
    for n in pieces:
        t = t0 + done * DEFAULT_STEP
        run = run_motor(motor, t, n * DEFAULT_STEP, ts, tq, w, output_period=OUTPUT, state=state)
        runs.append(run)
        state = run.end_state
        done += n
    return runs


@pytest.mark.parametrize("window", WINDOWS)
def test_ten_chained_runs_equal_one(
    window: tuple[float, float], motor: MotorParams, trajectory: ExampleTrajectory
) -> None:
    t0, t1 = window
    ts, tq, w = _window(trajectory, t0, t1)
    n_total = round((t1 - t0) / DEFAULT_STEP)
    one = run_motor(motor, t0, t1 - t0, ts, tq, w, output_period=OUTPUT)
    runs = _chain(motor, ts, tq, w, [n_total // 10] * 10, t0)
    for name in (
        "current_min",
        "current_max",
        "current_mean",
        "current_last",
        "torque_mean",
        "torque_min",
        "torque_max",
        "torque_reference_mean",
        "speed_mean",
        "untracked_fraction",
        "clamped_fraction",
    ):
        chained = np.concatenate([getattr(r, name) for r in runs], axis=-1)
        np.testing.assert_array_equal(chained, getattr(one, name), err_msg=name)
    np.testing.assert_array_equal(runs[-1].end_state.drive, one.end_state.drive)
    np.testing.assert_array_equal(runs[-1].end_state.phases, one.end_state.phases)
    mean_one = float(np.mean(one.torque_mean))
    mean_chain = float(np.mean(np.concatenate([r.torque_mean for r in runs])))
    print(
        f"mean torque: one run {mean_one:.15f} N m, 10 chained {mean_chain:.15f} N m "
        f"(mean |T| {float(np.mean(np.abs(one.torque_mean))):.3f} N m, peak current "
        f"{float(np.max(one.peak_current)):.2f} A)"
    )
    assert mean_chain == mean_one
    assert np.max(one.peak_current) > 1.0  # the window really drives the motor
    for name in ("copper_energy", "bus_energy", "mechanical_work"):
        total = sum(getattr(r, name) for r in runs)
        assert abs(total - getattr(one, name)) <= 1e-12 * abs(getattr(one, name)), name
    # the field energy is carried: each piece's start is the previous piece's end
    for a, b in itertools.pairwise(runs):
        assert b.field_energy_start == a.field_energy_end
    residual = sum(r.energy_residual for r in runs)
    assert abs(residual - one.energy_residual) <= 1e-9 * abs(one.bus_energy)


def test_cut_anywhere_gives_the_same_final_state(
    motor: MotorParams, trajectory: ExampleTrajectory
) -> None:
    ts, tq, w = _window(trajectory)
    n_total = round((T1 - T0) / DEFAULT_STEP)
    one = run_motor(motor, T0, T1 - T0, ts, tq, w, output_period=OUTPUT)
    pieces = [12_347] * (n_total // 12_347)
    pieces.append(n_total - sum(pieces))
    runs = _chain(motor, ts, tq, w, pieces)
    np.testing.assert_array_equal(runs[-1].end_state.phases, one.end_state.phases)
    np.testing.assert_array_equal(runs[-1].end_state.drive, one.end_state.drive)
    for name in ("copper_energy", "bus_energy", "mechanical_work"):
        total = sum(getattr(r, name) for r in runs)
        assert abs(total - getattr(one, name)) <= 1e-12 * abs(getattr(one, name)), name
    peak = max(float(np.max(r.peak_current)) for r in runs)
    assert peak == float(np.max(one.peak_current))


def test_resume_checks_the_time(motor: MotorParams, trajectory: ExampleTrajectory) -> None:
    ts, tq, w = _window(trajectory)
    first = run_motor(motor, T0, 0.01, ts, tq, w, output_period=OUTPUT)
    try:
        run_motor(motor, T0, 0.01, ts, tq, w, state=first.end_state)
    except ValueError as e:
        assert "reached" in str(e)
    else:
        raise AssertionError("resuming at the wrong time must fail")


def test_stepper_equals_simulate_drives(
    robot: RobotParams, motor: MotorParams, trajectory: ExampleTrajectory
) -> None:
    tr = trajectory
    keep = (tr.t >= T0 - 1e-12) & (tr.t <= T1 + 1e-12)
    ts = tr.t[keep]
    tq = np.stack([tr.torque_left[keep], tr.torque_right[keep]])
    w = np.stack([tr.motor_speed_left[keep], tr.motor_speed_right[keep]])
    whole = simulate_drives(robot, motor, ts, tq[0], tq[1], w[0], w[1], output_period=OUTPUT)
    stepper = DriveStepper(motor, output_period=OUTPUT, t0=T0)
    steps = []
    for _ in range(10):
        steps.append(stepper.advance((T1 - T0) / 10, ts, tq, w))
    assert abs(stepper.time - T1) < 1e-9
    torque = np.concatenate([s.torque_mean for s in steps], axis=1)
    current = np.concatenate([s.current_mean for s in steps], axis=2)
    np.testing.assert_array_equal(torque, whole.torque_mean)
    np.testing.assert_array_equal(current, whole.phase_current_mean)
    np.testing.assert_array_equal(
        np.max([s.peak_current for s in steps], axis=0), whole.peak_current
    )
    np.testing.assert_array_equal(
        np.concatenate([s.motor_torque_mean for s in steps], axis=1), whole.torque_mean
    )
    copper = np.sum([s.copper_energy for s in steps], axis=0)
    np.testing.assert_allclose(copper, whole.copper_energy, rtol=1e-12)
    # (the first bucket is flagged in both: the phases start de-energised at 146 rad/s)
    np.testing.assert_array_equal(
        np.concatenate([s.tracking_flag for s in steps], axis=1), whole.tracking_flag
    )


def test_stepper_holds_a_constant_speed(motor: MotorParams) -> None:
    """(2,) speeds are held over the interval; the mean torque follows the reference."""
    stepper = DriveStepper(motor, output_period=0.01)
    ts = np.array([0.0, 0.05])
    out = None
    for _ in range(5):
        out = stepper.advance(
            0.01, ts + stepper.time, np.full((2, 2), 0.5), np.array([50.0, -50.0])
        )
    assert out is not None
    np.testing.assert_allclose(out.speed_mean, [[50.0], [-50.0]])
    np.testing.assert_allclose(out.torque_mean, 0.5, rtol=0.03)
    assert np.all(out.peak_current <= motor.current_limit)

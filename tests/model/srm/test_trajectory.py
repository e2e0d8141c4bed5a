"""Both drives along a planned-like trajectory of the default robot."""

from __future__ import annotations

import numpy as np
import pytest

from model.params import RobotParams
from model.srm.drives import DriveResult, simulate_drives
from model.srm.envelope import envelope
from model.srm.example import ExampleTrajectory
from model.srm.params import MotorParams

#: relative torque tolerance, and the floor below which it applies to |T*| = this value
TOL = 0.03
FLOOR = 0.05  # N m


@pytest.fixture(scope="module")
def result(robot: RobotParams, motor: MotorParams, trajectory: ExampleTrajectory) -> DriveResult:
    tr = trajectory
    return simulate_drives(
        robot,
        motor,
        tr.t,
        tr.torque_left,
        tr.torque_right,
        tr.motor_speed_left,
        tr.motor_speed_right,
        output_period=0.01,
    )


def test_trajectory_is_the_intended_one(trajectory: ExampleTrajectory) -> None:
    tr = trajectory
    assert np.max(np.abs(np.r_[tr.torque_left, tr.torque_right])) <= 0.6
    assert 1.4 <= np.max(tr.states[:, 3]) <= 1.6  # up to ~1.5 m/s
    assert tr.t[-1] == pytest.approx(10.0)


def test_mean_torque_tracks_the_reference_below_base_speed(
    result: DriveResult, motor: MotorParams
) -> None:
    base = envelope(motor).base_speed
    below = np.abs(result.motor_speed_mean) < base
    assert np.all(below)  # this trajectory never reaches the base speed (~400 rad/s)
    ref, got = result.torque_reference_mean, result.torque_mean
    err = np.abs(got - ref)
    assert np.all(err[below] <= TOL * np.maximum(np.abs(ref[below]), FLOOR))
    loaded = below & (np.abs(ref) >= FLOOR)
    assert np.max(err[loaded] / np.abs(ref[loaded])) <= TOL
    assert not np.any(result.tracking_flag)
    assert result.untracked_intervals == ((), ())


def test_currents_never_negative_and_within_the_limit(
    result: DriveResult, motor: MotorParams
) -> None:
    assert np.min(result.phase_current_min) >= 0.0
    assert np.max(result.phase_current_max) <= motor.current_limit
    assert np.max(result.peak_current) <= motor.current_limit
    assert np.all(result.phase_current_min <= result.phase_current_mean + 1e-12)
    assert np.all(result.phase_current_mean <= result.phase_current_max + 1e-12)


def test_energy_balance_over_the_trajectory(result: DriveResult) -> None:
    """Bus energy = copper loss + stored field energy change + mechanical work (< 1 %)."""
    for k in range(2):
        lhs = result.bus_energy[k]
        rhs = result.copper_energy[k] + result.field_energy_end[k] + result.mechanical_work[k]
        assert abs(lhs - rhs) < 0.01 * abs(lhs)
        assert result.energy_residual[k] == pytest.approx(lhs - rhs, abs=1e-12)
        assert result.copper_energy[k] > 0.0


def test_result_shapes(result: DriveResult, motor: MotorParams) -> None:
    b = result.t.size
    assert b == 1000
    assert result.phase_current_max.shape == (2, motor.phases, b)
    assert result.torque_mean.shape == (2, b)
    assert result.peak_current.shape == (2, motor.phases)
    assert result.phase_voltage_mean is None
    assert np.sum(result.bucket_duration) == pytest.approx(10.0)

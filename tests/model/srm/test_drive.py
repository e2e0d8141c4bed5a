"""Drive kernel behaviour: mirror symmetry, voltages, decimation, input checks."""

from __future__ import annotations

import numpy as np
import pytest

from model.params import RobotParams
from model.srm.drives import simulate_drives
from model.srm.harness import constant_speed_run
from model.srm.params import MotorParams


@pytest.mark.parametrize(("speed", "torque"), [(100.0, 0.6), (100.0, -0.6), (150.0, 1.0)])
def test_mirror_symmetry(motor: MotorParams, speed: float, torque: float) -> None:
    """(omega, T) and (-omega, -T) are mirror images: same mean torque magnitude and currents."""
    a = constant_speed_run(motor, speed, torque, 0.1, output_period=0.05)
    b = constant_speed_run(motor, -speed, -torque, 0.1, output_period=0.05)
    assert np.allclose(a.torque_mean, -b.torque_mean, rtol=1e-6, atol=1e-9)
    assert np.allclose(np.sort(a.peak_current), np.sort(b.peak_current), rtol=1e-6)
    assert abs(np.mean(a.torque_mean) - torque) < 0.03 * abs(torque)


def test_min_max_decimation_keeps_the_peaks(motor: MotorParams) -> None:
    fine = constant_speed_run(motor, 50.0, 0.6, 0.05, output_period=1e-5)
    coarse = constant_speed_run(motor, 50.0, 0.6, 0.05, output_period=1e-2)
    assert np.max(coarse.current_max) == pytest.approx(np.max(fine.current_max), rel=1e-12)
    assert np.allclose(coarse.peak_current, fine.peak_current, rtol=1e-12)
    per = fine.current_max.reshape(motor.phases, 5, -1).max(axis=-1)
    assert np.allclose(coarse.current_max, per, rtol=1e-12)
    assert np.allclose(coarse.current_min, fine.current_min.reshape(motor.phases, 5, -1).min(-1))


def test_voltages_on_request(robot: RobotParams, motor: MotorParams) -> None:
    t = np.array([0.0, 0.05])
    tq = np.array([0.5, 0.5])
    w = np.array([80.0, 80.0])
    res = simulate_drives(robot, motor, t, tq, tq, w, w, output_period=1e-3, include_voltages=True)
    v = res.phase_voltage_mean
    assert v is not None and v.shape == (2, motor.phases, 50)
    assert np.all(np.abs(v) <= motor.bus_voltage + 1e-9)
    assert np.any(v > 0.0) and np.any(v < 0.0)  # magnetising and de-fluxing
    assert res.rotor_angle_end == pytest.approx(80.0 * 0.05, rel=1e-9)
    assert res.wheel_angle_end == pytest.approx(80.0 * 0.05 / robot.gear_ratio, rel=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"t": [0.0, 0.0]}, "strictly increasing"),
        ({"torque_left": [0.1, 0.2, 0.3]}, "torque_left"),
        ({"motor_speed_right": [0.0, float("nan")]}, "motor_speed_right"),
        ({"step": -1e-6}, "step"),
        ({"output_period": 0.0}, "output_period"),
    ],
)
def test_input_checks(
    robot: RobotParams, motor: MotorParams, kwargs: dict[str, object], message: str
) -> None:
    args: dict[str, object] = {
        "t": [0.0, 0.01],
        "torque_left": [0.1, 0.1],
        "torque_right": [0.1, 0.1],
        "motor_speed_left": [10.0, 10.0],
        "motor_speed_right": [10.0, 10.0],
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        simulate_drives(robot, motor, **args)  # type: ignore[arg-type]


def test_untrackable_reference_is_flagged(robot: RobotParams, motor: MotorParams) -> None:
    """2.5 N m at 450 rad/s is above the envelope: the drive falls short and says where."""
    t = np.array([0.0, 0.04])
    w = np.array([450.0, 450.0])
    high = np.array([2.5, 2.5])
    low = np.array([0.3, 0.3])
    res = simulate_drives(robot, motor, t, high, low, w, w, output_period=0.005)
    assert np.all(res.torque_mean[0, 1:] < 0.8 * 2.5)
    assert np.all(res.tracking_flag[0, 1:])
    assert np.all(res.untracked_fraction[0, 1:] > 0.5)
    assert len(res.untracked_intervals[0]) == 1
    t0, t1 = res.untracked_intervals[0][0]
    assert t0 <= 0.005 and t1 == pytest.approx(0.04)
    # the light reference on the right motor is tracked at the same speed
    assert not np.any(res.tracking_flag[1])
    assert res.untracked_intervals[1] == ()

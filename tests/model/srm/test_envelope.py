"""Torque-speed envelope: stored for the default motor, consistent with fresh simulations."""

from __future__ import annotations

import numpy as np
import pytest

from model.srm.envelope import (
    DEFICIT_TOLERANCE,
    _stored,
    envelope,
    envelope_torque,
    mean_torque,
    torque_speed_envelope,
)
from model.srm.params import MotorParams


def test_default_envelope_is_stored_for_these_parameters(motor: MotorParams) -> None:
    assert _stored(motor) is not None  # regenerate with python -m model.srm envelope --write


def test_envelope_shape_and_limits(motor: MotorParams) -> None:
    speeds, torques = torque_speed_envelope(motor)
    env = envelope(motor)
    assert speeds[0] == 0.0 and np.all(np.diff(speeds) > 0)
    assert np.all(np.diff(torques) <= 0.0) and np.all(np.diff(env.braking) <= 0.0)
    # standstill: current limit through the TSF, near the 2.9 N m peak phase torque
    assert 2.5 < torques[0] < 3.0
    assert 300.0 < env.base_speed < 450.0
    assert torques[-1] < 0.05 * torques[0]
    # quadrants: positive torque at negative speed is braking by the mirror symmetry
    w = 150.0
    assert envelope_torque(motor, w, 1.0) == pytest.approx(np.interp(w, speeds, torques))
    assert envelope_torque(motor, -w, -1.0) == pytest.approx(np.interp(w, speeds, torques))
    assert envelope_torque(motor, -w, 1.0) == pytest.approx(np.interp(w, speeds, env.braking))


@pytest.mark.parametrize("speed", [200.0, 450.0])
def test_envelope_value_is_tracked_and_more_is_not(motor: MotorParams, speed: float) -> None:
    limit = float(envelope_torque(motor, speed))
    ok = mean_torque(motor, speed, 0.98 * limit)
    assert ok >= (1.0 - DEFICIT_TOLERANCE) * 0.98 * limit
    over = 1.3 * limit
    assert mean_torque(motor, speed, over) < (1.0 - DEFICIT_TOLERANCE) * over

"""Shared fixtures of the SRM drive tests."""

from __future__ import annotations

import pytest

from model.params import RobotParams, default_robot
from model.srm.example import ExampleTrajectory, example_trajectory
from model.srm.magnetic_params import FourierProfile, LinearMagnetics
from model.srm.params import MotorParams, default_motor
from model.srm.params import motor_6_4_linear as _motor_6_4


@pytest.fixture(scope="session")
def robot() -> RobotParams:
    return default_robot()


@pytest.fixture(scope="session")
def motor() -> MotorParams:
    return default_motor()


@pytest.fixture(scope="session")
def motor_6_4() -> MotorParams:
    return _motor_6_4()


@pytest.fixture(scope="session")
def motor_fourier() -> MotorParams:
    """The 6/4 case with a two-term Fourier profile of the same L_a, L_u."""
    base = _motor_6_4()
    prof = FourierProfile(coefficients=(0.085, 0.065))
    return base.with_overrides(magnetics=LinearMagnetics(profile=prof).model_dump())


@pytest.fixture(scope="session")
def trajectory(robot: RobotParams) -> ExampleTrajectory:
    return example_trajectory(robot)

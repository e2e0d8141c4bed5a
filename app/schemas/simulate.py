"""``POST /v1/simulate``: the direct problem (initial state and torque samples in)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from app.schemas.common import (
    BIG,
    MAX_ARRAY,
    Angle,
    Coordinate,
    Floats,
    RequestModel,
    StateColumns,
    check_torque_samples,
)
from app.schemas.plan import CurrentsOptions, CurrentsOut
from app.schemas.robot import RobotOverride

SampleTimes = Annotated[
    list[Annotated[float, Field(ge=0.0, le=1e5, allow_inf_nan=False)]],
    Field(min_length=2, max_length=MAX_ARRAY, description="strictly increasing times [s]"),
]
TorqueSamples = Annotated[
    list[Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False)]],
    Field(min_length=2, max_length=MAX_ARRAY, description="motor-side torque [N m]"),
]


class InitialState(RequestModel):
    """The robot's state at the first sample time (SI units)."""

    x: Coordinate = 0.0
    y: Coordinate = 0.0
    heading: Angle = 0.0
    v: float = Field(default=0.0, ge=-100.0, le=100.0, allow_inf_nan=False, description="[m/s]")
    omega: float = Field(
        default=0.0, ge=-100.0, le=100.0, allow_inf_nan=False, description="[rad/s]"
    )


class TorqueInput(RequestModel):
    """Motor-side torque samples, interpolated linearly between samples."""

    t: SampleTimes
    left: TorqueSamples
    right: TorqueSamples

    @model_validator(mode="after")
    def _check(self) -> TorqueInput:
        check_torque_samples(self.t, self.left, self.right)
        return self


class SimulateRequest(RequestModel):
    """The direct problem: integrate the robot's dynamics from a state under torque samples."""

    initial_state: InitialState = Field(default_factory=InitialState)
    torques: TorqueInput
    t_out: (
        Annotated[
            list[Annotated[float, Field(ge=0.0, le=1e5, allow_inf_nan=False)]],
            Field(min_length=1, max_length=MAX_ARRAY),
        ]
        | None
    ) = Field(
        default=None,
        description="output times inside [t_0, t_end] [s]; default: the torque sample times",
    )
    robot: RobotOverride | None = Field(default=None, description="partial robot override")
    rtol: float = Field(
        default=1e-8, ge=1e-12, le=1e-2, allow_inf_nan=False, description="relative tolerance"
    )
    currents: bool | CurrentsOptions = Field(
        default=False, description="also simulate the SRM phase currents (true or options)"
    )


class SimulateResponse(StateColumns):
    """States on the output grid and the torques there (interpolated)."""

    torque_left: Floats = Field(description="[N m]")
    torque_right: Floats = Field(description="[N m]")
    motor_speed_left: Floats = Field(description="[rad/s]")
    motor_speed_right: Floats = Field(description="[rad/s]")
    currents: CurrentsOut | None
    warnings: list[str]


__all__ = ["BIG", "SimulateRequest", "SimulateResponse"]

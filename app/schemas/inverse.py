"""``POST /v1/inverse-dynamics``: the inverse problem (timed x, y samples in)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from app.schemas.common import (
    MAX_ARRAY,
    Floats,
    RequestModel,
    ResponseModel,
    strictly_increasing,
)
from app.schemas.robot import RobotOverride
from planners.problem import LimitBounds

_Positions = Annotated[
    list[Annotated[float, Field(ge=-1e4, le=1e4, allow_inf_nan=False)]],
    Field(min_length=6, max_length=MAX_ARRAY, description="[m]"),
]


class InverseLimits(LimitBounds, RequestModel):
    """Limits to check the motion against; each one left out is not checked."""


class InverseRequest(RequestModel):
    """Timed path samples; derivatives come from an interpolating quintic spline."""

    t: Annotated[
        list[Annotated[float, Field(ge=0.0, le=1e5, allow_inf_nan=False)]],
        Field(
            min_length=6, max_length=MAX_ARRAY, description="strictly increasing [s], at least 6"
        ),
    ]
    x: _Positions
    y: _Positions
    initial_heading: float | None = Field(
        default=None,
        ge=-100.0,
        le=100.0,
        allow_inf_nan=False,
        description="heading at t_0 [rad]; default: the direction of travel",
    )
    min_speed: float = Field(
        default=1e-3,
        ge=1e-6,
        le=1.0,
        allow_inf_nan=False,
        description="below this speed [m/s] the heading is interpolated",
    )
    robot: RobotOverride | None = None
    limits: InverseLimits | None = Field(default=None, description="limits to check")

    @model_validator(mode="after")
    def _check(self) -> InverseRequest:
        if not (len(self.t) == len(self.x) == len(self.y)):
            raise ValueError("t, x and y must have the same length")
        if not strictly_increasing(self.t):
            raise ValueError("t must be strictly increasing")
        return self


class Exceedance(ResponseModel):
    """Where one limit is exceeded."""

    limit: str = Field(description="the limit's field name")
    value: float = Field(description="the limit [its unit]")
    max_ratio: float = Field(description="max |quantity| / limit")
    samples: int = Field(description="samples above the limit")
    intervals: list[list[float]] = Field(description="[start, end] time intervals [s]")


class InverseResponse(ResponseModel):
    """Heading, speeds and the torques that produce the motion."""

    t: Floats = Field(description="[s]")
    heading: Floats = Field(description="[rad]")
    v: Floats = Field(description="[m/s]")
    omega: Floats = Field(description="[rad/s]")
    acceleration: Floats = Field(description="[m/s^2]")
    angular_acceleration: Floats = Field(description="[rad/s^2]")
    torque_left: Floats = Field(description="motor side [N m]")
    torque_right: Floats = Field(description="motor side [N m]")
    wheel_torque_left: Floats = Field(description="wheel side [N m]")
    wheel_torque_right: Floats = Field(description="wheel side [N m]")
    motor_speed_left: Floats = Field(description="[rad/s]")
    motor_speed_right: Floats = Field(description="[rad/s]")
    low_speed: Annotated[list[bool], Field(max_length=MAX_ARRAY)] = Field(
        description="heading undefined by x, y there (interpolated)"
    )
    limit_ratios: dict[str, float] = Field(description="per limit given: max |quantity| / limit")
    within_limits: bool
    exceeded: list[Exceedance]

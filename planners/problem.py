"""The planning problem: waypoints, limits, objective and options (SI units).

These are validated pydantic models with the field names of the HTTP API, so the files of
``examples/scenarios/`` (their ``request`` part) validate as they are.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Annotated, Any, Self

from pydantic import BaseModel, ConfigDict, Field, model_validator

from model.params import RobotParams, default_robot
from model.srm import MotorParams, default_motor

MAX_WAYPOINTS = 200
MIN_WAYPOINT_SPACING = 0.01  # m: consecutive waypoints closer than this are rejected
DEFAULT_TORQUE_RAMP_TIME = 0.05  # s: default rate limit ramps 0 -> motor_torque in 50 ms

Finite = Annotated[float, Field(allow_inf_nan=False)]


class Objective(StrEnum):
    """``time``: minimise the duration. ``energy``: minimise the copper-loss proxy
    integral (T_L^2 + T_R^2) dt over a given ``duration``."""

    time = "time"
    energy = "energy"


class Waypoint(BaseModel):
    """A point the path passes, in order. ``heading`` [rad] if given is met exactly there;
    ``stop`` means the robot is at rest there (V = 0, omega = 0)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    x: Annotated[float, Field(allow_inf_nan=False, ge=-1e4, le=1e4, description="[m]")]
    y: Annotated[float, Field(allow_inf_nan=False, ge=-1e4, le=1e4, description="[m]")]
    heading: Annotated[
        float | None,
        Field(allow_inf_nan=False, ge=-100.0, le=100.0, description="[rad], CCW from +x"),
    ] = None
    stop: bool = False


class Limits(BaseModel):
    """Limits per motor (motor side of the gear) and of the platform, SI units.

    motor_torque       |T_i| <= T_max                        [N m], required
    motor_torque_rate  |dT_i/dt| <= R                        [N m/s], default T_max / 0.05 s
    motor_speed        |n (V -+ l omega) / r| <= W           [rad/s]
    motor_power        |T_i omega_m,i| <= P                  [W]
    speed              |V| <= v_max (V >= 0 unless reversing) [m/s]
    angular_speed      |omega| <= omega_max                  [rad/s]
    lateral_acceleration |V omega| <= a_lat                  [m/s^2]
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    motor_torque: Annotated[float, Field(gt=0.0, le=1e3, allow_inf_nan=False, description="[N m]")]
    motor_torque_rate: Annotated[
        float | None, Field(gt=0.0, le=1e7, allow_inf_nan=False, description="[N m/s]")
    ] = None
    motor_speed: Annotated[
        float | None, Field(gt=0.0, le=1e5, allow_inf_nan=False, description="[rad/s]")
    ] = None
    motor_power: Annotated[
        float | None, Field(gt=0.0, le=1e6, allow_inf_nan=False, description="[W]")
    ] = None
    speed: Annotated[
        float | None, Field(gt=0.0, le=100.0, allow_inf_nan=False, description="[m/s]")
    ] = None
    angular_speed: Annotated[
        float | None, Field(gt=0.0, le=100.0, allow_inf_nan=False, description="[rad/s]")
    ] = None
    lateral_acceleration: Annotated[
        float | None, Field(gt=0.0, le=100.0, allow_inf_nan=False, description="[m/s^2]")
    ] = None
    motor_envelope: bool = Field(
        default=False,
        description="also keep each motor inside its SRM torque-speed envelope at the bus "
        "voltage (tightens motor_torque, motor_power and motor_speed, see planners.envelope)",
    )

    @property
    def torque_rate(self) -> float:
        """The torque slew limit in force [N m/s] (the default when not given)."""
        if self.motor_torque_rate is not None:
            return self.motor_torque_rate
        return self.motor_torque / DEFAULT_TORQUE_RAMP_TIME


class PlanProblem(BaseModel):
    """A planning request as the planner sees it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    waypoints: Annotated[list[Waypoint], Field(min_length=2, max_length=MAX_WAYPOINTS)]
    limits: Limits
    objective: Objective = Objective.time
    duration: Annotated[
        float | None, Field(gt=0.0, le=3600.0, allow_inf_nan=False, description="[s]")
    ] = None
    allow_reverse: bool = False
    corridor: Annotated[
        float | None, Field(gt=0.0, le=100.0, allow_inf_nan=False, description="[m]")
    ] = None
    robot: RobotParams = Field(default_factory=default_robot)
    motor: MotorParams = Field(default_factory=default_motor)
    sample_period: Annotated[float, Field(ge=1e-3, le=1.0, allow_inf_nan=False)] = 0.01

    @model_validator(mode="after")
    def _check(self) -> Self:
        for k in range(len(self.waypoints) - 1):
            a, b = self.waypoints[k], self.waypoints[k + 1]
            if math.hypot(b.x - a.x, b.y - a.y) < MIN_WAYPOINT_SPACING:
                raise ValueError(
                    f"waypoints {k} and {k + 1} are closer than {MIN_WAYPOINT_SPACING} m"
                )
        if self.objective is Objective.energy and self.duration is None:
            raise ValueError("objective 'energy' needs a 'duration'")
        return self

    def resolved(self) -> PlanProblem:
        """This problem with ``limits.motor_envelope`` applied to the numeric limits."""
        if not self.limits.motor_envelope:
            return self
        from planners.envelope import envelope_limits

        env = envelope_limits(self.motor)
        lim = self.limits

        def tighter(mine: float | None, theirs: float) -> float:
            return theirs if mine is None else min(mine, theirs)

        new = lim.model_copy(
            update={
                "motor_torque": tighter(lim.motor_torque, env.motor_torque),
                "motor_power": tighter(lim.motor_power, env.motor_power),
                "motor_speed": tighter(lim.motor_speed, env.motor_speed),
            }
        )
        return self.model_copy(update={"limits": new})

    @classmethod
    def from_request(cls, body: dict[str, Any], robot: RobotParams | None = None) -> PlanProblem:
        """From a request body (scenario ``request``); ``robot`` there is a partial override."""
        data = dict(body)
        base = robot or default_robot()
        overrides = data.pop("robot", None) or {}
        for key in ("currents", "gains"):
            data.pop(key, None)
        return cls.model_validate({**data, "robot": base.with_overrides(**overrides)})

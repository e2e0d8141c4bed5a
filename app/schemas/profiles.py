"""Named robot and motor profiles: the profile file (``SRM_PROFILES_DIR/<name>.json``) and
``GET /v1/profiles``.

A profile is a partial robot override, a partial motor override and default limits, applied
to the default robot (``model/data/default_robot.json``) and the default SRM motor
(``model/data/default_motor.json``); a plan request that names it may still override any
single field (docs/service.md, "Robot and motor profiles").
"""

from __future__ import annotations

from pydantic import Field

from app.schemas.common import RequestModel, ResponseModel
from app.schemas.plan import LimitsIn
from app.schemas.robot import MotorOverride, Parameter, ProfileName, RobotOverride


class ProfileFile(RequestModel):
    """One profile file: JSON, one profile per file, named by the file's stem (``name``, if
    given, must equal it). Unknown fields are errors; every number has the range of the
    request field of the same name."""

    name: ProfileName | None = Field(
        default=None, description="the profile's name; must equal the file's stem"
    )
    description: str = Field(default="", max_length=2000, description="what the profile is")
    robot: RobotOverride | None = Field(
        default=None, description="partial override of the default robot"
    )
    motor: MotorOverride | None = Field(
        default=None, description="partial override of the default SRM motor"
    )
    limits: LimitsIn | None = Field(
        default=None,
        description="default limits; a request's limits fields replace them one by one",
    )
    provenance: dict[str, str] = Field(
        default_factory=dict, description="where the numbers come from, per field or topic"
    )


class ProfileOut(ResponseModel):
    """One profile as the service plans with it: every robot and motor parameter in force
    (the defaults with the profile's overrides), its default limits, with units."""

    name: str
    description: str
    source: str | None = Field(description="the profile's file name; null for the built-in one")
    overrides: list[str] = Field(
        description="the parameters the profile changes, e.g. robot.platform_mass, "
        "motor.bus_voltage, motor.magnetics.max_current"
    )
    robot: dict[str, Parameter] = Field(description="robot parameters (GET /v1/robot names)")
    motor: dict[str, Parameter] = Field(
        description="motor parameters, nested groups joined with '.' (e.g. magnetics.kind)"
    )
    limits: dict[str, Parameter] = Field(
        description="the default limits (those of LimitsIn the profile gives)"
    )
    provenance: dict[str, str] = Field(description="where the numbers come from")


class ProfileList(ResponseModel):
    """The profiles a plan request may name in ``profile``; ``default`` is always there."""

    profiles: list[ProfileOut]

"""Robot parameter overrides (requests) and the robot/motor profile (``GET /v1/robot``).

Field names and descriptions are those of :class:`model.params.RobotParams`; the API adds an
upper bound to every one of them so that each number has a physical range.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from app.schemas.common import RequestModel, ResponseModel
from model.params import RobotParams


def _desc(name: str) -> str:
    description = RobotParams.model_fields[name].description
    return description or name


def _pos(name: str, lo: float, hi: float) -> Any:
    return Field(default=None, ge=lo, le=hi, allow_inf_nan=False, description=_desc(name))


def _nonneg(name: str, hi: float) -> Any:
    return Field(default=None, ge=0.0, le=hi, allow_inf_nan=False, description=_desc(name))


class RobotOverride(RequestModel):
    """A partial override of the default robot profile (``GET /v1/robot``); SI units.

    Fields left out keep their default; the result is validated as a whole robot. The
    ranges are wider than any real robot's but keep the lumped mass and inertia of eq. (8)
    well away from zero.
    """

    platform_mass: float | None = _pos("platform_mass", 0.1, 1e4)
    wheel_mass: float | None = _pos("wheel_mass", 1e-3, 1e3)
    wheel_radius: float | None = _pos("wheel_radius", 1e-3, 10.0)
    half_track: float | None = _pos("half_track", 1e-3, 10.0)
    com_offset: float | None = Field(
        default=None, ge=-10.0, le=10.0, allow_inf_nan=False, description=_desc("com_offset")
    )
    platform_inertia: float | None = _nonneg("platform_inertia", 1e5)
    wheel_inertia_yaw: float | None = _nonneg("wheel_inertia_yaw", 1e3)
    wheel_inertia_spin: float | None = _nonneg("wheel_inertia_spin", 1e3)
    gear_ratio: float | None = _pos("gear_ratio", 1e-2, 1e3)
    rotor_inertia: float | None = _nonneg("rotor_inertia", 10.0)
    gear_efficiency: float | None = _pos("gear_efficiency", 0.01, 1.0)
    viscous_friction: float | None = _nonneg("viscous_friction", 1e3)
    rolling_resistance: float | None = _nonneg("rolling_resistance", 1.0)
    rolling_smoothing_speed: float | None = _pos("rolling_smoothing_speed", 1e-4, 10.0)


class Parameter(ResponseModel):
    """One parameter of a profile: its value, SI unit and meaning."""

    value: float | int | str | bool | list[float] | None
    unit: str = Field(description="SI unit ('-' for dimensionless, '' for non-numbers)")
    description: str


class Profile(ResponseModel):
    """A named parameter profile (robot or motor)."""

    name: str
    description: str
    parameters: dict[str, Parameter] = Field(
        description="flat map; nested groups are joined with '.' (e.g. magnetics.kind)"
    )
    derived: dict[str, Parameter] = Field(
        default_factory=dict, description="quantities derived from the parameters"
    )
    provenance: dict[str, str] = Field(default_factory=dict, description="where numbers come from")


class RobotInfo(ResponseModel):
    """The default robot and motor profiles the service plans and simulates with."""

    robot: Profile
    motor: Profile | None = Field(description="null when the SRM drive model is not installed")

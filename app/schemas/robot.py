"""Robot and motor parameter overrides (requests, profiles) and the robot/motor profile
(``GET /v1/robot``).

Field names and descriptions are those of :class:`model.params.RobotParams` and
:class:`model.srm.MotorParams` (with its magnetics models); the API adds a lower and an upper
bound to every number so that each has a physical range.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field

from app.schemas.common import RequestModel, ResponseModel
from model.params import RobotParams
from model.srm.magnetic_params import (
    FourierProfile,
    LinearMagnetics,
    SaturatingMagnetics,
    TrapezoidalProfile,
)
from model.srm.params import MotorParams


def _desc(name: str, model: type[BaseModel] = RobotParams) -> str:
    description = model.model_fields[name].description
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


def _num(model: type[BaseModel], name: str, lo: float, hi: float) -> Any:
    """An optional bounded number whose description is the model field's."""
    return Field(default=None, ge=lo, le=hi, allow_inf_nan=False, description=_desc(name, model))


def _opt(model: type[BaseModel], name: str) -> Any:
    """An optional non-numeric field whose description is the model field's."""
    return Field(default=None, description=_desc(name, model))


#: the name of a robot and motor profile (``GET /v1/profiles``): its file's stem
ProfileName = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[a-z0-9][a-z0-9._-]*$")]
#: the built-in profile: the default robot and motor, no default limits
DEFAULT_PROFILE = "default"

_Tr, _Fo = TrapezoidalProfile, FourierProfile
_Sat, _Lin, _Mot = SaturatingMagnetics, LinearMagnetics, MotorParams
#: one cosine coefficient of a Fourier inductance profile [H]
_Coefficient = Annotated[float, Field(ge=-10.0, le=10.0, allow_inf_nan=False)]


class InductanceProfileOverride(RequestModel):
    """A partial override of a linear motor's inductance profile L(theta) (SI units, angles
    in degrees). With ``shape`` left out or the base motor's, the fields given replace the
    base profile's; with another ``shape`` the profile is replaced whole (give all its
    fields)."""

    shape: Literal["trapezoidal", "fourier"] | None = Field(
        default=None, description="trapezoidal or fourier (default: the base motor's)"
    )
    unaligned_inductance: float | None = _num(_Tr, "unaligned_inductance", 1e-7, 10.0)
    aligned_inductance: float | None = _num(_Tr, "aligned_inductance", 1e-7, 10.0)
    rise_width: float | None = _num(_Tr, "rise_width", 1e-3, 180.0)
    aligned_width: float | None = _num(_Tr, "aligned_width", 0.0, 180.0)
    coefficients: Annotated[list[_Coefficient], Field(min_length=2, max_length=32)] | None = Field(
        default=None, description=_desc("coefficients", _Fo)
    )


class MagneticsOverride(RequestModel):
    """A partial override of the motor's magnetic model (SI units). With ``kind`` left out
    or the base motor's, the fields given replace the base model's (the saturating fields,
    or ``profile`` of a linear model); with another ``kind`` the model is replaced whole."""

    kind: Literal["saturating", "linear"] | None = Field(
        default=None, description="saturating or linear (default: the base motor's)"
    )
    unaligned_inductance: float | None = _num(_Sat, "unaligned_inductance", 1e-7, 10.0)
    aligned_inductance: float | None = _num(_Sat, "aligned_inductance", 1e-7, 10.0)
    saturated_inductance: float | None = _num(_Sat, "saturated_inductance", 1e-8, 10.0)
    max_current: float | None = _num(_Sat, "max_current", 1e-3, 1e4)
    max_flux_linkage: float | None = _num(_Sat, "max_flux_linkage", 1e-6, 100.0)
    profile: InductanceProfileOverride | None = _opt(_Lin, "profile")


class MotorOverride(RequestModel):
    """A partial override of the default SRM wheel motor and its drive (``GET /v1/robot``,
    ``motor``); SI units, angles in mechanical degrees.

    Fields left out keep the base motor's (the profile's, else the default); the result is
    validated as a whole motor (pole counts, commutation angles, magnetics), and an error
    names the field, e.g. ``motor.hysteresis_band``. ``turn_off_angle`` is re-derived from
    the others unless given. Both wheel drives use this motor.
    """

    phases: int | None = Field(default=None, ge=2, le=12, description=_desc("phases", _Mot))
    stator_poles: int | None = Field(
        default=None, ge=4, le=96, description=_desc("stator_poles", _Mot)
    )
    rotor_poles: int | None = Field(
        default=None, ge=2, le=96, description=_desc("rotor_poles", _Mot)
    )
    phase_resistance: float | None = _num(_Mot, "phase_resistance", 1e-6, 100.0)
    magnetics: MagneticsOverride | None = _opt(_Mot, "magnetics")
    bus_voltage: float | None = _num(_Mot, "bus_voltage", 1.0, 2000.0)
    current_limit: float | None = _num(_Mot, "current_limit", 1e-3, 1e4)
    hysteresis_band: float | None = _num(_Mot, "hysteresis_band", 1e-5, 1e3)
    tsf_kind: Literal["cubic", "linear", "sinusoidal"] | None = _opt(_Mot, "tsf_kind")
    tsf_overlap: float | None = _num(_Mot, "tsf_overlap", 0.0, 180.0)
    turn_on_angle: float | None = _num(_Mot, "turn_on_angle", 0.0, 180.0)
    turn_off_angle: float | None = _num(_Mot, "turn_off_angle", 0.0, 180.0)
    chopping: Literal["soft", "hard"] | None = _opt(_Mot, "chopping")
    friction: float | None = _num(_Mot, "friction", 0.0, 100.0)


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
    motor: Profile

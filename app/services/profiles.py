"""Named robot and motor profiles: loading (start-up), ``GET /v1/profiles``, and the robot,
motor and limits of a plan request (its profile with its own overrides, in the service
process before the queue).

A profile file is ``<name>.json`` in the directory of the setting ``SRM_PROFILES_DIR``
(schema :class:`app.schemas.profiles.ProfileFile`): a partial robot override, a partial
motor override and default limits. Every file is validated when the service starts, the
overrides applied to the default robot and motor and each result validated as a whole; the
first bad file stops the start with a :class:`ProfileError` naming the file and the field.
The built-in profile ``default`` (the default robot and motor, no limits) is always there.

Precedence, field by field: the request's ``robot``, ``motor`` and ``limits`` fields, then
the profile's, then the defaults. A nested ``motor.magnetics`` (and its linear ``profile``)
is merged field by field too, unless it changes the magnetic model's ``kind`` (or the
profile's ``shape``): then it replaces the base model whole.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from app.core.errors import ProblemError
from app.schemas.common import ProblemCode
from app.schemas.plan import LimitsIn, PlanRequest
from app.schemas.profiles import ProfileFile
from app.schemas.robot import DEFAULT_PROFILE
from app.services import currents as srm
from app.services.robot import flatten, parameter
from app.services.validation import field_errors, validation_problem
from model.params import RobotParams, default_robot
from model.srm import MotorParams, default_motor
from planners.problem import Limits

#: keys that select a variant of a nested motor model (discriminator -> its values)
_TAGS = {"kind": ("linear", "saturating"), "shape": ("trapezoidal", "fourier")}
#: the fields whose discriminated value appears in pydantic's error locations
_TAGGED_FIELDS = {"magnetics": _TAGS["kind"], "profile": _TAGS["shape"]}


class ProfileError(ValueError):
    """A profile file that is not valid: the file, the field (dotted path) and why."""

    def __init__(self, path: Path, field: str, message: str) -> None:
        super().__init__(f"profile file {path}: {field}: {message}")
        self.path = path
        self.field = field
        self.message = message


@dataclass(frozen=True)
class Profile:
    """One loaded profile: the overrides as given, and the robot and motor they make.

    ``robot_override`` and ``motor_override`` are the fields the file sets (nested for
    ``magnetics``); ``limits`` the LimitsIn fields it sets (SI units, see LimitsIn).
    """

    name: str
    description: str
    source: Path | None
    robot: RobotParams
    motor: MotorParams
    robot_override: dict[str, Any] = field(default_factory=dict)
    motor_override: dict[str, Any] = field(default_factory=dict)
    limits: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, str] = field(default_factory=dict)

    @property
    def motor_name(self) -> str:
        """The name the currents report: the default motor's, or this profile's when it
        changes the motor."""
        return self.name if self.motor_override else srm.default_motor_name()


class ProfileRegistry(Mapping[str, Profile]):
    """The profiles of one service, by name (``default`` first, the others sorted)."""

    def __init__(self, profiles: Iterable[Profile]) -> None:
        items = {p.name: p for p in profiles}
        names = sorted(items, key=lambda n: (n != DEFAULT_PROFILE, n))
        self._items = {n: items[n] for n in names}

    def __getitem__(self, name: str) -> Profile:
        return self._items[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def lookup(self, name: str | None, loc: Sequence[str | int] = ("body",)) -> Profile:
        """The profile called ``name`` (``default`` for None); an unknown name is a 422
        ``validation_error`` naming ``profile`` and listing the known names."""
        if name is None:
            return self._items[DEFAULT_PROFILE]
        found = self._items.get(name)
        if found is not None:
            return found
        known = list(self._items)
        message = f"unknown profile {name!r}; the known profiles are {', '.join(known)}"
        errors = field_errors(
            [{"loc": ("profile",), "msg": message, "type": "unknown_profile"}], loc
        )
        raise ProblemError(
            ProblemCode.validation_error,
            422,
            f"the request is not valid: {message}",
            errors=errors,
            profiles=known,
        )


# ---- merging overrides -----------------------------------------------------------------------


def merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """``top``'s fields over ``base``'s, nested objects merged field by field, except that a
    nested object whose ``kind``/``shape`` differs from the base's replaces it whole."""
    for tag in _TAGS:
        if tag in top and tag in base and top[tag] != base[tag]:
            return dict(top)
    out = dict(base)
    for key, value in top.items():
        below = out.get(key)
        if isinstance(value, Mapping) and isinstance(below, Mapping):
            out[key] = merge(below, value)
        else:
            out[key] = value
    return out


def untagged(errors: Iterable[Any]) -> list[dict[str, Any]]:
    """pydantic errors with the discriminator values dropped from their locations
    (``magnetics.saturating.max_current`` -> ``magnetics.max_current``)."""
    out = []
    for err in errors:
        loc: list[Any] = []
        for part in err.get("loc", ()):
            if loc and isinstance(part, str) and part in _TAGGED_FIELDS.get(str(loc[-1]), ()):
                continue
            loc.append(part)
        out.append({**err, "loc": tuple(loc)})
    return out


def apply_motor(base: MotorParams, override: Mapping[str, Any]) -> MotorParams:
    """``base`` with a (nested, partial) motor override, validated as a whole motor; the
    turn-off angle is re-derived unless the override gives it. Raises ValidationError
    (pass its errors through :func:`untagged` for locations without discriminator values)."""
    if not override:
        return base
    data = base.model_dump()
    data["turn_off_angle"] = None
    return MotorParams.model_validate(merge(data, override))


def _overrides(model: BaseModel | None) -> dict[str, Any]:
    return {} if model is None else model.model_dump(exclude_none=True)


def _dotted(prefix: str, data: Mapping[str, Any]) -> list[str]:
    out = []
    for key, value in data.items():
        if isinstance(value, Mapping):
            out += _dotted(f"{prefix}{key}.", value)
        else:
            out.append(f"{prefix}{key}")
    return out


# ---- loading -----------------------------------------------------------------------------------


@cache
def _default_motor() -> MotorParams:
    return default_motor()


@cache
def default_profile() -> Profile:
    """The built-in profile: the default robot and motor, no default limits."""
    return Profile(
        name=DEFAULT_PROFILE,
        description="the default robot and motor (GET /v1/robot), no default limits",
        source=None,
        robot=default_robot(),
        motor=_default_motor(),
    )


def _fail(path: Path, exc: ValidationError, prefix: str = "") -> ProfileError:
    first = field_errors(untagged(exc.errors()), ())[0]
    name = first["field"] if first["type"] != "json_invalid" else "(json)"
    if prefix:
        name = prefix if name == "body" else f"{prefix}.{name}"
    return ProfileError(path, name, first["message"])


def load_profile(path: Path) -> Profile:
    """One profile file, validated (schema, then the robot and motor as a whole); raises
    :class:`ProfileError` naming the file and the first bad field."""
    try:
        text = path.read_text("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(path, "(file)", f"cannot be read: {exc}") from None
    try:
        data = ProfileFile.model_validate_json(text)
    except ValidationError as exc:
        raise _fail(path, exc) from None
    name = path.stem
    if data.name is not None and data.name != name:
        raise ProfileError(path, "name", f"{data.name!r} differs from the file's stem {name!r}")
    if name == DEFAULT_PROFILE:
        raise ProfileError(path, "name", f"{DEFAULT_PROFILE!r} is the built-in profile's name")
    robot_override = _overrides(data.robot)
    motor_override = _overrides(data.motor)
    try:
        robot = default_robot().with_overrides(**robot_override)
    except ValidationError as exc:
        raise _fail(path, exc, "robot") from None
    try:
        motor = apply_motor(_default_motor(), motor_override)
    except ValidationError as exc:
        raise _fail(path, exc, "motor") from None
    limits = {} if data.limits is None else data.limits.model_dump(exclude_unset=True)
    return Profile(
        name=name,
        description=data.description,
        source=path,
        robot=robot,
        motor=motor,
        robot_override=robot_override,
        motor_override=motor_override,
        limits=limits,
        provenance=dict(data.provenance),
    )


def load_profiles(directory: Path | None) -> ProfileRegistry:
    """The built-in profile and those of ``directory`` (``*.json``, other files ignored);
    raises :class:`ProfileError` for a missing directory or the first bad file."""
    profiles = [default_profile()]
    if directory is None:
        return ProfileRegistry(profiles)
    if not directory.is_dir():
        raise ProfileError(directory, "SRM_PROFILES_DIR", "is not a directory")
    for path in sorted(directory.glob("*.json")):
        profiles.append(load_profile(path))
    return ProfileRegistry(profiles)


@cache
def builtin_profiles() -> ProfileRegistry:
    """The registry of a process without a profiles directory: ``default`` alone."""
    return ProfileRegistry([default_profile()])


# ---- a request's robot, motor and limits ---------------------------------------------------


@dataclass(frozen=True)
class Resolved:
    """What a plan request drives with: its profile with its own overrides applied."""

    profile: str
    robot: RobotParams
    motor: MotorParams
    limits: Limits  #: the request's limits over the profile's, field by field
    motor_name: str  #: the motor's name in ``currents.motor``


def resolve(
    request: PlanRequest,
    profiles: ProfileRegistry | None = None,
    loc: Sequence[str | int] = ("body",),
) -> Resolved:
    """The robot, motor and limits of ``request`` (``loc``: where the request sits in the
    body, for error locations). Raises a 422 ``validation_error`` problem naming
    ``profile`` (unknown name), ``robot.<field>``, ``motor.<field>`` (the merged motor
    validated as a whole) or ``limits.motor_torque`` (neither the request nor the profile
    gives it)."""
    registry = profiles if profiles is not None else builtin_profiles()
    profile = registry.lookup(request.profile, loc)
    robot_override = _overrides(request.robot)
    robot = profile.robot
    if robot_override:
        try:
            robot = robot.with_overrides(**robot_override)
        except ValidationError as exc:
            raise validation_problem(exc.errors(), prefix=(*loc, "robot")) from None
    motor_override = _overrides(request.motor)
    motor_name = profile.motor_name
    motor = profile.motor
    if motor_override:
        try:
            motor = apply_motor(motor, motor_override)
        except ValidationError as exc:
            raise validation_problem(untagged(exc.errors()), prefix=(*loc, "motor")) from None
        motor_name = f"{motor_name}+request"
    limits = {**profile.limits, **request.limits.model_dump(exclude_unset=True)}
    limits = {k: v for k, v in limits.items() if v is not None}
    if "motor_torque" not in limits:
        if request.profile is None:
            why = "Field required (or name a profile whose limits give it)"
        else:
            why = f"Field required (profile {profile.name!r} gives no motor_torque)"
        missing = {"loc": ("limits", "motor_torque"), "msg": why, "type": "missing"}
        raise validation_problem([missing], prefix=loc)
    return Resolved(profile.name, robot, motor, Limits.model_validate(limits), motor_name)


# ---- GET /v1/profiles --------------------------------------------------------------------------


def _limits_out(limits: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    return {
        name: parameter(value, LimitsIn.model_fields[name].description or name)
        for name, value in limits.items()
    }


def profile_out(profile: Profile) -> dict[str, Any]:
    """One entry of ``GET /v1/profiles`` (see :class:`app.schemas.profiles.ProfileOut`)."""
    return {
        "name": profile.name,
        "description": profile.description,
        "source": None if profile.source is None else profile.source.name,
        "overrides": [
            *_dotted("robot.", profile.robot_override),
            *_dotted("motor.", profile.motor_override),
        ],
        "robot": flatten(profile.robot),
        "motor": flatten(profile.motor),
        "limits": _limits_out(profile.limits),
        "provenance": dict(profile.provenance),
    }


def profiles_info(profiles: ProfileRegistry) -> dict[str, Any]:
    """The body of ``GET /v1/profiles``."""
    return {"profiles": [profile_out(p) for p in profiles.values()]}


def describe(profiles: ProfileRegistry) -> str:
    """One line for the start-up log: the names and their files."""
    return json.dumps(
        {n: (None if p.source is None else str(p.source)) for n, p in profiles.items()}
    )


__all__ = [
    "Profile",
    "ProfileError",
    "ProfileRegistry",
    "Resolved",
    "apply_motor",
    "builtin_profiles",
    "load_profiles",
    "merge",
    "profiles_info",
    "resolve",
]

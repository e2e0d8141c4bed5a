"""Robot profiles for requests (defaults + override) and for ``GET /v1/robot``."""

from __future__ import annotations

import json
import re
from functools import cache
from importlib import resources
from typing import Any

from pydantic import BaseModel, ValidationError

from app.core.errors import ProblemError
from app.schemas.robot import RobotOverride
from app.services.validation import validation_problem
from model.params import RobotParams, default_robot
from model.srm import default_motor


def robot_for(override: RobotOverride | None, field: str = "robot") -> RobotParams:
    """The default robot with a request's override applied (a 422 problem if invalid)."""
    if override is None:
        return default_robot()
    try:
        return default_robot().with_overrides(**override.model_dump(exclude_none=True))
    except ValidationError as exc:
        raise validation_problem(exc.errors(), prefix=("body", field)) from None


def unit_of(description: str) -> str:
    """The SI unit written as ``[unit]`` in a field description ('' when none)."""
    found = re.findall(r"\[([^\[\]]+)\]", description)
    return found[-1] if found else ""


def flatten(model: BaseModel, prefix: str = "") -> dict[str, dict[str, Any]]:
    """A model's fields as ``{name: {value, unit, description}}`` (nested models' fields
    joined with '.'; the unit is the ``[unit]`` of the field's description)."""
    out: dict[str, dict[str, Any]] = {}
    fields = type(model).model_fields
    for name, info in fields.items():
        value = getattr(model, name)
        key = f"{prefix}{name}"
        description = info.description or name
        if isinstance(value, BaseModel):
            out.update(flatten(value, f"{key}."))
        elif isinstance(value, tuple | list):
            out[key] = {
                "value": [float(v) for v in value],
                "unit": unit_of(description),
                "description": description,
            }
        else:
            out[key] = parameter(value, description)
    return out


def parameter(value: Any, description: str) -> dict[str, Any]:
    """``{value, unit, description}`` of one scalar parameter (the unit of a number is the
    ``[unit]`` of its description; none for text and flags)."""
    numeric = isinstance(value, int | float) and not isinstance(value, bool)
    return {
        "value": value,
        "unit": unit_of(description) if numeric else "",
        "description": description,
    }


@cache
def model_data(name: str) -> dict[str, Any]:
    """The profile file ``model/data/<name>`` (empty if absent)."""
    try:
        text = resources.files("model").joinpath(f"data/{name}").read_text("utf-8")
    except OSError:
        return {}
    data: dict[str, Any] = json.loads(text)
    return data


def _strings(d: Any) -> dict[str, str]:
    if not isinstance(d, dict):
        return {}
    return {str(k): str(v) for k, v in d.items()}


_DERIVED = {
    "J_y": ("kg m^2", "reduced spin inertia of one wheel with its rotor, J_ky + n^2 J_ry (6)"),
    "m": ("kg", "lumped translational mass m1 + 2 m_k + 2 J_y / r^2 (8)"),
    "J": ("kg m^2", "lumped yaw inertia J1 + 2 J_kz + (m - m1) l^2 + m1 a^2 (8)"),
    "total_mass": ("kg", "physical mass m1 + 2 m_k"),
}


@cache
def robot_info() -> dict[str, Any]:
    """The body of ``GET /v1/robot``: default robot and motor with units and descriptions."""
    robot = default_robot()
    derived = {
        k: {"value": float(getattr(robot, k)), "unit": u, "description": d}
        for k, (u, d) in _DERIVED.items()
    }
    return {
        "robot": _profile_info(model_data("default_robot.json"), robot, derived),
        "motor": _profile_info(model_data("default_motor.json"), default_motor(), {}),
    }


def _profile_info(
    data: dict[str, Any], params: BaseModel, derived: dict[str, Any]
) -> dict[str, Any]:
    """One profile of ``GET /v1/robot`` from its file's data and its parameters."""
    return {
        "name": str(data.get("name", "default")),
        "description": str(data.get("description", "")),
        "parameters": flatten(params),
        "derived": derived,
        "provenance": _strings(data.get("provenance")),
    }


__all__ = ["ProblemError", "flatten", "model_data", "robot_for", "robot_info", "unit_of"]

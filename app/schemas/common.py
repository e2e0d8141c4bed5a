"""Shared building blocks of the API schemas: bounded numbers and arrays, pairs, problems."""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum
from itertools import pairwise
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

#: hard upper bound of every array in the schema; the service's own (smaller) limit is the
#: ``max_samples`` setting, answered with 413 ``too_large``
MAX_ARRAY = 2_000_000
#: the largest magnitude any coordinate, time or derived quantity may have in a request
BIG = 1e9

#: strict: no silent coercion (``false`` or ``"1"`` is not a number, ``1`` is not a boolean)
REQUEST_CONFIG = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=True)
RESPONSE_CONFIG = ConfigDict(extra="forbid")


class RequestModel(BaseModel):
    """Base of request bodies: unknown fields are errors, NaN and infinity are rejected."""

    model_config = REQUEST_CONFIG


class ResponseModel(BaseModel):
    """Base of response bodies (documented; the service writes them with orjson)."""

    model_config = RESPONSE_CONFIG


Time = Annotated[float, Field(ge=0.0, le=1e6, allow_inf_nan=False, description="[s]")]
Coordinate = Annotated[float, Field(ge=-1e4, le=1e4, allow_inf_nan=False, description="[m]")]
Angle = Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False, description="[rad]")]

Floats = Annotated[list[float], Field(max_length=MAX_ARRAY)]
"""A response column (finite floats)."""


class StateColumns(ResponseModel):
    """Base of the answers with a trajectory's states as columns on its time grid."""

    t: Floats = Field(description="[s]")
    x: Floats = Field(description="[m]")
    y: Floats = Field(description="[m]")
    heading: Floats = Field(description="[rad]")
    v: Floats = Field(description="[m/s]")
    omega: Floats = Field(description="[rad/s]")


def strictly_increasing(values: Sequence[float]) -> bool:
    """Whether every value is larger than the one before it."""
    return not any(b <= a for a, b in pairwise(values))


def check_torque_samples(
    t: Sequence[float], left: Sequence[float], right: Sequence[float], prefix: str = ""
) -> None:
    """A ``ValueError`` (a validation error of the model) unless the torque samples ``left``
    and ``right`` have the length of ``t`` and ``t`` strictly increases; ``prefix`` names
    the object in the message, e.g. ``torques.``."""
    if not (len(t) == len(left) == len(right)):
        raise ValueError(f"{prefix}t, left and right must have the same length")
    if not strictly_increasing(t):
        raise ValueError(f"{prefix}t must be strictly increasing")


class Pair(ResponseModel):
    """One value per motor (left, right)."""

    left: float
    right: float


class PairColumns(ResponseModel):
    """One column per motor (left, right), each aligned with the enclosing ``t``."""

    left: Floats
    right: Floats


class ProblemCode(StrEnum):
    """Stable machine-readable error codes (the ``code`` of every problem)."""

    validation_error = "validation_error"
    too_large = "too_large"
    infeasible = "infeasible"
    solver_time_limit = "solver_time_limit"
    solver_failure = "solver_failure"
    overloaded = "overloaded"
    not_found = "not_found"
    method_not_allowed = "method_not_allowed"
    internal = "internal"


class FieldError(ResponseModel):
    """One offending field of a request."""

    field: str = Field(description="dotted path of the field in the body, e.g. limits.speed")
    loc: list[str | int] = Field(description="path as a list (pydantic's loc)")
    message: str
    type: str = Field(description="pydantic error type, e.g. greater_than, extra_forbidden")


class DiagnosisOut(ResponseModel):
    """Why the planner found no trajectory, and what to relax."""

    message: str
    culprits: list[str] = Field(description="request fields whose relaxation alone is feasible")
    suggestions: dict[str, str]


class Problem(ResponseModel):
    """An RFC 9457 problem (``application/problem+json``) with a stable ``code``."""

    type: str = Field(description="URI reference identifying the problem type")
    title: str = Field(description="short summary of the problem type")
    status: int = Field(ge=400, le=599, description="HTTP status code")
    detail: str = Field(description="explanation of this occurrence")
    code: ProblemCode
    instance: str | None = Field(default=None, description="the request path")
    request_id: str | None = Field(default=None, description="the X-Request-ID of the request")
    errors: list[FieldError] | None = Field(
        default=None, description="validation_error and too_large: the offending fields"
    )
    solver_status: str | None = Field(
        default=None,
        description="infeasible, solver_time_limit, solver_failure: the planner's status",
    )
    solver_return_status: str | None = Field(
        default=None, description="the solver's own return status (IPOPT)"
    )
    diagnosis: DiagnosisOut | None = Field(default=None, description="infeasible: the diagnosis")
    time_limit: float | None = Field(
        default=None, description="solver_time_limit: the limit in force [s]"
    )
    limit: int | None = Field(default=None, description="too_large: the limit exceeded")
    retry_after: int | None = Field(default=None, description="overloaded: seconds to wait")
    profiles: list[str] | None = Field(
        default=None, description="validation_error of an unknown profile: the known names"
    )


PROBLEM_MEDIA_TYPE = "application/problem+json"

PROBLEM_TITLES: dict[ProblemCode, str] = {
    ProblemCode.validation_error: "Request is not valid",
    ProblemCode.too_large: "Request too large",
    ProblemCode.infeasible: "No feasible trajectory",
    ProblemCode.solver_time_limit: "Solver time limit reached",
    ProblemCode.solver_failure: "Solver did not converge",
    ProblemCode.overloaded: "Service overloaded",
    ProblemCode.not_found: "Not found",
    ProblemCode.method_not_allowed: "Method not allowed",
    ProblemCode.internal: "Internal error",
}


def problem_type(code: ProblemCode) -> str:
    """The ``type`` URI of a problem code (a URN: stable, not meant to be dereferenced)."""
    return f"urn:srm-trajectory:problem:{code.value}"


def problem_body(code: ProblemCode, status: int, detail: str, **extensions: Any) -> dict[str, Any]:
    """A problem object as a plain dict (``None`` extensions are left out)."""
    body: dict[str, Any] = {
        "type": problem_type(code),
        "title": PROBLEM_TITLES[code],
        "status": status,
        "detail": detail,
        "code": code.value,
    }
    body.update({k: v for k, v in extensions.items() if v is not None})
    return body

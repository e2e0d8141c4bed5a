"""Validation errors as 422 ``validation_error`` problems (or 413 ``too_large``)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from app.core.errors import ProblemError
from app.schemas.common import ProblemCode

#: array fields whose ``too_long`` error is a 413 (too many waypoints or samples)
_SIZE_ERRORS = frozenset({"too_long"})


def _is_union_tag(part: str) -> bool:
    """Whether a loc part is pydantic's name of a union member (``constrained-float``,
    ``list[...]``, a model's class name), not a field: the API's fields are snake_case."""
    return "[" in part or "-" in part or part[:1].isupper()


def _loc(raw: Iterable[Any], prefix: Sequence[str | int]) -> list[str | int]:
    loc: list[str | int] = list(prefix)
    for part in raw:
        if isinstance(part, int):
            loc.append(part)
        elif not _is_union_tag(str(part)):
            loc.append(str(part))
    return loc


def field_errors(errors: Iterable[Any], prefix: Sequence[str | int] = ()) -> list[dict[str, Any]]:
    """pydantic error dicts as :class:`app.schemas.common.FieldError` dicts."""
    out = []
    for err in errors:
        loc = _loc(err.get("loc", ()), prefix)
        body_loc = loc[1:] if loc and loc[0] == "body" else loc
        if err.get("type") == "json_invalid":
            body_loc = []  # the loc is a position in the text, not a field
        field = ".".join(str(p) for p in body_loc) or "body"
        out.append(
            {
                "field": field,
                "loc": loc,
                "message": str(err.get("msg", "invalid")),
                "type": str(err.get("type", "value_error")),
            }
        )
    return out


def validation_problem(
    errors: Iterable[Any], prefix: Sequence[str | int] = ("body",)
) -> ProblemError:
    """A 422 problem listing the offending fields; a 413 when an array is too long."""
    errors = list(errors)
    items = field_errors(errors, prefix)
    too_long = [e for e in items if e["type"] in _SIZE_ERRORS]
    if too_long:
        names = ", ".join(e["field"] for e in too_long)
        limits = [
            int(err["ctx"]["max_length"])
            for err in errors
            if err.get("type") in _SIZE_ERRORS and "max_length" in (err.get("ctx") or {})
        ]
        return ProblemError(
            ProblemCode.too_large,
            413,
            f"too many items in {names}",
            errors=too_long,
            limit=min(limits) if limits else None,
        )
    names = ", ".join(sorted({e["field"] for e in items})) or "body"
    return ProblemError(
        ProblemCode.validation_error,
        422,
        f"the request is not valid: {names}",
        errors=items,
    )

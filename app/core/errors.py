"""The service's one exception type for answers that are problems (RFC 9457).

Raised by request handling in the service process and by task code in the worker processes
(it pickles), turned into an ``application/problem+json`` response by the API layer.
"""

from __future__ import annotations

from typing import Any

from app.schemas.common import ProblemCode, problem_body


class ProblemError(Exception):
    """An error answer: HTTP ``status``, stable ``code``, human ``detail`` and extensions."""

    def __init__(
        self,
        code: ProblemCode,
        status: int,
        detail: str,
        headers: dict[str, str] | None = None,
        **extensions: Any,
    ) -> None:
        super().__init__(detail)
        self.code = code
        self.status = status
        self.detail = detail
        self.headers = headers or {}
        self.extensions = extensions
        #: worker-side statistics for the metrics (solver status, solve time), not sent
        self.stats: dict[str, Any] = {}

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (self.code, self.status, self.detail, self.headers, self.extensions))

    def body(self) -> dict[str, Any]:
        """The problem object (without ``instance`` and ``request_id``)."""
        return problem_body(self.code, self.status, self.detail, **self.extensions)


def _rebuild(
    code: ProblemCode,
    status: int,
    detail: str,
    headers: dict[str, str],
    extensions: dict[str, Any],
) -> ProblemError:
    return ProblemError(code, status, detail, headers, **extensions)


def internal_error(detail: str = "the request failed inside the service") -> ProblemError:
    """A 500 ``internal`` problem (never with a stack trace)."""
    return ProblemError(ProblemCode.internal, 500, detail)


def too_large(detail: str, limit: int, field: str | None = None) -> ProblemError:
    """A 413 ``too_large`` problem naming the limit (and the field, if one)."""
    errors = None
    if field is not None:
        errors = [{"field": field, "loc": field.split("."), "message": detail, "type": "too_long"}]
    return ProblemError(ProblemCode.too_large, 413, detail, limit=limit, errors=errors)

"""The error responses each operation declares in the OpenAPI document."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from app.schemas.common import Problem

_DESCRIPTIONS: dict[int, str] = {
    413: "too_large: body over the limit, too many waypoints or samples",
    422: "validation_error (with the offending fields), infeasible (with the planner's "
    "diagnosis and solver status), solver_time_limit or solver_failure",
    500: "internal: the request failed inside the service (no stack trace)",
    503: "overloaded: every worker is busy and the queue is full; retry after Retry-After",
}


def problem_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """``responses=`` entries for ``statuses`` with the problem schema."""
    out: dict[int | str, dict[str, Any]] = {}
    for status in statuses:
        entry: dict[str, Any] = {"model": Problem, "description": _DESCRIPTIONS[status]}
        if status == 503:
            entry["headers"] = {
                "Retry-After": {
                    "description": "seconds to wait before retrying",
                    "schema": {"type": "integer", "minimum": 0},
                }
            }
        out[status] = entry
    return out


#: the errors every POST that runs in the worker pool can answer
WORKER_ERRORS = problem_responses(413, 422, 500, 503)


def worker_operation(answer: type[BaseModel], description: str) -> dict[str, Any]:
    """The route arguments of a POST that runs in the worker pool: its 200 ``answer`` model
    (documented only: the worker's JSON bytes are sent as they are) and the worker errors."""
    return {
        "response_model": None,
        "responses": {200: {"model": answer, "description": description}, **WORKER_ERRORS},
    }

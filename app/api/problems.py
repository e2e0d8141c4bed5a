"""Problem (RFC 9457) responses and the exception handlers that produce them."""

from __future__ import annotations

import logging
from typing import Any

import orjson
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.responses import Response

from app.core.errors import ProblemError, internal_error
from app.core.logging import request_id_var
from app.schemas.common import PROBLEM_MEDIA_TYPE, ProblemCode, problem_body
from app.services.validation import validation_problem

log = logging.getLogger("app.errors")


def problem_response(
    body: dict[str, Any], headers: dict[str, str] | None = None, instance: str | None = None
) -> Response:
    """An ``application/problem+json`` response of a problem object."""
    out = dict(body)
    if instance is not None:
        out.setdefault("instance", instance)
    rid = request_id_var.get()
    if rid:
        out.setdefault("request_id", rid)
    return Response(
        content=orjson.dumps(out),
        status_code=int(out["status"]),
        media_type=PROBLEM_MEDIA_TYPE,
        headers=headers,
    )


def error_response(exc: ProblemError, instance: str | None = None) -> Response:
    """The response of a :class:`ProblemError`."""
    return problem_response(exc.body(), exc.headers, instance)


_HTTP_CODES = {
    404: ProblemCode.not_found,
    405: ProblemCode.method_not_allowed,
    413: ProblemCode.too_large,
}


async def _on_problem(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, ProblemError)
    return error_response(exc, request.url.path)


async def _on_validation(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, RequestValidationError)
    return error_response(validation_problem(exc.errors(), prefix=()), request.url.path)


async def _on_http(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, StarletteHTTPException)
    status = exc.status_code
    detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
    if status == 400:
        # FastAPI's "error parsing the body" (not UTF-8, not JSON): a body that is not valid
        status, detail = 422, "the request body is not valid JSON"
    code = _HTTP_CODES.get(status)
    if code is None:
        code = ProblemCode.internal if status >= 500 else ProblemCode.validation_error
    headers = dict(exc.headers) if exc.headers else None
    return problem_response(problem_body(code, status, detail), headers, request.url.path)


async def _on_error(request: Request, exc: Exception) -> Response:
    log.exception("unhandled error", exc_info=exc)
    return error_response(internal_error(), request.url.path)


def install_handlers(app: FastAPI) -> None:
    """Every error the app can raise answers as a problem."""
    app.add_exception_handler(ProblemError, _on_problem)
    app.add_exception_handler(RequestValidationError, _on_validation)
    app.add_exception_handler(StarletteHTTPException, _on_http)
    app.add_exception_handler(Exception, _on_error)

"""The outermost ASGI middleware: request id, body size limit, access log and metrics.

- ``X-Request-ID``: taken from the request when it is 1-128 characters of
  ``[A-Za-z0-9._:-]``, generated otherwise; echoed on every response and put in every log
  line of the request (also in the worker's, see :mod:`app.workers.tasks`).
- The request body is read here, up to ``max_body_bytes``; past it the answer is 413
  ``too_large`` without reading further (a ``Content-Length`` over the limit is refused at
  once).
- One JSON access log line and the request metrics per request, labelled by the matched
  route template.
"""

from __future__ import annotations

import logging
import re
import time
import uuid
from typing import Any

import orjson
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.core.errors import internal_error, too_large
from app.core.logging import request_id_var
from app.core.metrics import Metrics
from app.schemas.common import PROBLEM_MEDIA_TYPE

log = logging.getLogger("app.access")
_VALID_ID = re.compile(r"^[A-Za-z0-9._:\-]{1,128}$")


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope.get("headers", ()):
        if key == name:
            return bytes(value).decode("latin-1")
    return None


class RequestContextMiddleware:
    """See the module docstring."""

    def __init__(
        self, app: ASGIApp, *, metrics: Metrics, max_body_bytes: int, access_log: bool = True
    ) -> None:
        self.app = app
        self.metrics = metrics
        self.max_body_bytes = max_body_bytes
        self.access_log = access_log

    async def _problem(self, send: Send, body: dict[str, Any], rid: str) -> None:
        body = {**body, "request_id": rid}
        data = orjson.dumps(body)
        await send(
            {
                "type": "http.response.start",
                "status": int(body["status"]),
                "headers": [
                    (b"content-type", PROBLEM_MEDIA_TYPE.encode()),
                    (b"content-length", str(len(data)).encode()),
                    (b"x-request-id", rid.encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": data})

    async def _read_body(self, scope: Scope, receive: Receive) -> tuple[bytes, bool]:
        """(body, too large); stops reading as soon as the limit is passed."""
        declared = _header(scope, b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_body_bytes:
            return b"", True
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                break
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_body_bytes:
                return b"", True
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        return b"".join(chunks), False

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        given = _header(scope, b"x-request-id")
        rid = given if given is not None and _VALID_ID.match(given) else uuid.uuid4().hex
        token = request_id_var.set(rid)
        scope.setdefault("state", {})["request_id"] = rid
        status = 500
        started = False

        async def send_wrapper(message: Message) -> None:
            nonlocal status, started
            if message["type"] == "http.response.start":
                started = True
                status = int(message["status"])
                headers = list(message.get("headers", []))
                headers.append((b"x-request-id", rid.encode()))
                app_ms = 1e3 * (time.perf_counter() - start)
                headers.append((b"server-timing", f"app;dur={app_ms:.3f}".encode()))
                message = {**message, "headers": headers}
            await send(message)

        try:
            body, over = await self._read_body(scope, receive)
            if over:
                problem = too_large(
                    f"the request body is larger than {self.max_body_bytes} bytes",
                    self.max_body_bytes,
                )
                status = 413
                started = True
                await self._problem(send, {**problem.body(), "instance": scope["path"]}, rid)
                return
            replayed = False

            async def replay() -> Message:
                nonlocal replayed
                if not replayed:
                    replayed = True
                    return {"type": "http.request", "body": body, "more_body": False}
                return await receive()

            await self.app(scope, replay, send_wrapper)
        except Exception:
            log.exception("unhandled error")
            if not started:
                status = 500
                started = True
                await self._problem(
                    send, {**internal_error().body(), "instance": scope["path"]}, rid
                )
        finally:
            elapsed = time.perf_counter() - start
            route = scope.get("route")
            template = getattr(route, "path", None) or "unmatched"
            method = str(scope.get("method", ""))
            self.metrics.requests.labels(method, template, str(status)).inc()
            self.metrics.latency.labels(method, template).observe(elapsed)
            if self.access_log:
                log.info(
                    "request",
                    extra={
                        "method": method,
                        "path": scope.get("path", ""),
                        "route": template,
                        "status": status,
                        "duration_ms": round(elapsed * 1e3, 3),
                        "client": (scope.get("client") or ("", 0))[0],
                    },
                )
            request_id_var.reset(token)

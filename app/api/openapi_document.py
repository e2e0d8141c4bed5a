"""The OpenAPI document the app serves: FastAPI's, post-processed.

Post-processing: error responses carry ``application/problem+json`` with the ``Problem``
schema; 503 declares ``Retry-After``; the plan operations get the request examples of
``examples/scenarios/``; FastAPI's unused default validation schemas are dropped.
The ``make openapi`` writer of the committed document is :mod:`app.api.openapi`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from app.schemas.common import PROBLEM_MEDIA_TYPE

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "examples" / "scenarios"
PLAN_OPERATIONS = ("plan", "plan_unversioned")


def scenario_examples(folder: Path = SCENARIOS) -> dict[str, dict[str, Any]]:
    """OpenAPI ``examples`` from the scenario files (name -> summary, value)."""
    out: dict[str, dict[str, Any]] = {}
    if not folder.is_dir():
        return out
    for path in sorted(folder.glob("*.json")):
        data = json.loads(path.read_text("utf-8"))
        if "request" not in data:
            continue
        name = str(data.get("name", path.stem))
        out[name] = {"summary": str(data.get("description", name)), "value": data["request"]}
    return out


def _operations(doc: dict[str, Any]) -> list[dict[str, Any]]:
    ops = []
    for item in doc.get("paths", {}).values():
        for method, op in item.items():
            if method in ("get", "post", "put", "patch", "delete"):
                ops.append(op)
    return ops


def build_openapi(app: FastAPI) -> dict[str, Any]:
    """The app's OpenAPI document (see the module docstring)."""
    doc = get_openapi(
        title=app.title,
        version=app.version,
        description=app.description,
        routes=app.routes,
    )
    examples = scenario_examples()
    for op in _operations(doc):
        for status, resp in op.get("responses", {}).items():
            code = int(status) if str(status).isdigit() else 0
            content = resp.get("content", {})
            if code >= 400 and "application/json" in content and op["operationId"] != "readyz":
                content[PROBLEM_MEDIA_TYPE] = content.pop("application/json")
        if op.get("operationId") in PLAN_OPERATIONS and examples:
            body = op["requestBody"]["content"]["application/json"]
            body["examples"] = examples
    schemas = doc.get("components", {}).get("schemas", {})
    text = json.dumps(doc)
    for unused in ("HTTPValidationError", "ValidationError"):
        if unused in schemas and f"#/components/schemas/{unused}" not in text.replace(
            f'"{unused}": {{', ""
        ):
            del schemas[unused]
    return doc

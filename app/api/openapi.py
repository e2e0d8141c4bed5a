"""The OpenAPI document: FastAPI's, post-processed, and the ``make openapi`` writer.

Post-processing: error responses carry ``application/problem+json`` with the ``Problem``
schema; 503 declares ``Retry-After``; the plan operations get the request examples of
``examples/scenarios/``; FastAPI's unused default validation schemas are dropped.
``python -m app.api.openapi [PATH]`` writes the document with sorted keys (default
``openapi/openapi.json``); ``--check`` exits 1 when the file differs.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from app.schemas.common import PROBLEM_MEDIA_TYPE

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "examples" / "scenarios"
DEFAULT_PATH = ROOT / "openapi" / "openapi.json"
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


def render(doc: dict[str, Any]) -> str:
    """The committed form: sorted keys, two-space indent, trailing newline."""
    return json.dumps(doc, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) the committed document."""
    args = list(sys.argv[1:] if argv is None else argv)
    check = "--check" in args
    paths = [a for a in args if not a.startswith("--")]
    path = Path(paths[0]) if paths else DEFAULT_PATH
    from app.core.config import Settings
    from app.main import create_app

    text = render(create_app(Settings(workers=1, _env_file=None)).openapi())
    if check:
        current = path.read_text("utf-8") if path.exists() else ""
        if current != text:
            print(f"{path} is out of date: run `make openapi`", file=sys.stderr)
            return 1
        return 0
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, "utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The example planning requests of ``examples/scenarios/`` (read once, validated)."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

from app.schemas.plan import PlanRequest

#: the folder of the scenario files (absent in an installation without the examples)
SCENARIOS_DIR = Path(__file__).resolve().parents[2] / "examples" / "scenarios"


def read_scenarios(folder: Path) -> list[dict[str, Any]]:
    """The scenarios of ``folder`` sorted by file name; each ``request`` is checked to be a
    valid plan request (a file that is not raises ``pydantic.ValidationError``)."""
    out: list[dict[str, Any]] = []
    if not folder.is_dir():
        return out
    for path in sorted(folder.glob("*.json")):
        data = json.loads(path.read_text("utf-8"))
        if not isinstance(data, dict) or "request" not in data:
            continue
        PlanRequest.model_validate(data["request"])
        out.append(
            {
                "name": str(data.get("name", path.stem)),
                "description": str(data.get("description", "")),
                "request": data["request"],
            }
        )
    return out


@cache
def scenarios() -> list[dict[str, Any]]:
    """The shipped scenarios (:data:`SCENARIOS_DIR`), read on first use."""
    return read_scenarios(SCENARIOS_DIR)

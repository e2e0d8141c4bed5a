"""Save or compare the service's answers: every suite scenario through every endpoint.

A refactor that must not change behaviour is checked by saving the answers before it and
comparing after it::

    PYTHONPATH=. .venv/bin/python bench/answers.py save /tmp/answers-before
    ... the refactor ...
    PYTHONPATH=. .venv/bin/python bench/answers.py compare /tmp/answers-before

The answers are those of a fresh ``python -m app`` (one worker, no warm-up, so every plan is
a first solve in a fresh process) over HTTP, in a fixed order: per suite scenario its plan
(with currents and gains), the inverse dynamics of its trajectory, the direct simulation of
its torques (with currents), the closed-loop tracking on a perturbed plant with a replan, the
VDA 5050 and ROS 2 exports; then ``GET /v1/robot``, ``/v1/profiles``, ``/v1/scenarios``, a
plan with a profile and a motor override, and a set of rejected requests (their problem
documents). Wall-time fields (``timing``, ``*_seconds``, the solver's ``time_limit``) and
request ids are dropped. ``compare`` prints every
number that differs by more than ``--rtol`` relative (default 1e-9, with an absolute floor of
1e-12) and every other difference, and exits 1 on any.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "examples" / "scenarios"
PROFILES = ROOT / "examples" / "profiles"
#: keys whose values are wall times (not behaviour)
_TIMES = {"timing", "build_seconds", "solve_seconds", "plan_seconds", "currents_seconds"}
#: keys that differ from run to run by design: the request id, and the time limit of a
#: replan inside ``POST /v1/track`` (what is left of the request's budget)
_VARYING = {"request_id"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _strip(value: Any) -> Any:
    if isinstance(value, dict):
        drop = _TIMES | _VARYING | ({"time_limit"} if "return_status" in value else set())
        return {k: _strip(v) for k, v in value.items() if k not in drop}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def _requests(client: httpx.Client) -> dict[str, tuple[str, str, Any]]:
    """name -> (method, path, body) in the order sent; the plan of each scenario is sent
    first and its answer feeds the requests that need a plan."""
    out: dict[str, tuple[str, str, Any]] = {}
    for path in sorted(SCENARIOS.glob("*.json")):
        body = json.loads(path.read_text())["request"]
        name = path.stem
        out[f"{name}/plan"] = ("POST", "/v1/plan", {**body, "gains": {}})
        out[f"{name}/plan-no-currents"] = ("POST", "/v1/plan", {**body, "currents": False})
        out[f"{name}/track"] = (
            "POST",
            "/v1/track",
            {
                "plan_request": {**body, "currents": False},
                "plant": {"platform_mass_scale": 1.2, "rolling_resistance": 0.01},
                "gains": True,
                "replan_at": 1.0,
            },
        )
        export = {**body, "currents": False, "include_plan": True}
        out[f"{name}/export-vda5050"] = (
            "POST",
            "/v1/plan/export/vda5050",
            {
                **export,
                "order_id": f"order-{name}",
                "order_update_id": 0,
                "map_id": "warehouse",
                "timestamp": "2026-12-17T09:30:00Z",
            },
        )
        out[f"{name}/export-ros2"] = ("POST", "/v1/plan/export/ros2", export)
    return out


def _derived(name: str, plan: dict[str, Any]) -> dict[str, tuple[str, str, Any]]:
    """The inverse dynamics and the direct simulation of one plan's answer."""
    tr, tq = plan["trajectory"], plan["torques"]
    step = max(1, len(tr["t"]) // 400)
    return {
        f"{name}/inverse": (
            "POST",
            "/v1/inverse-dynamics",
            {
                "t": tr["t"][::step],
                "x": tr["x"][::step],
                "y": tr["y"][::step],
                "initial_heading": tr["heading"][0],
                "limits": {"motor_torque": 0.6, "speed": 1.5, "motor_power": 40.0},
            },
        ),
        f"{name}/simulate": (
            "POST",
            "/v1/simulate",
            {
                "initial_state": {"heading": tr["heading"][0]},
                "torques": {"t": tq["t"], "left": tq["left"], "right": tq["right"]},
                "currents": {"envelope": True},
            },
        ),
    }


_EXTRA: dict[str, tuple[str, str, Any]] = {
    "robot": ("GET", "/v1/robot", None),
    "profiles": ("GET", "/v1/profiles", None),
    "scenarios": ("GET", "/v1/scenarios", None),
    "profile-plan": (
        "POST",
        "/v1/plan",
        {
            "profile": "compact-amr",
            "waypoints": [{"x": 0, "y": 0}, {"x": 2, "y": 0}, {"x": 2, "y": 1.5}],
            "limits": {"speed": 1.0, "motor_envelope": True},
            "motor": {"bus_voltage": 60.0},
            "currents": {"envelope": True},
        },
    ),
    "bad-close-waypoints": (
        "POST",
        "/v1/plan",
        {"waypoints": [{"x": 0, "y": 0}, {"x": 0.005, "y": 0}], "limits": {"motor_torque": 0.6}},
    ),
    "bad-nan": (
        "POST",
        "/v1/plan",
        {"waypoints": [{"x": 0, "y": 0}, {"x": "NaN", "y": 0}], "limits": {"motor_torque": 0.6}},
    ),
    "bad-start": (
        "POST",
        "/v1/plan",
        {
            "waypoints": [{"x": 0, "y": 0, "heading": 0}, {"x": 3, "y": 0}],
            "limits": {"motor_torque": 0.6, "speed": 1.0},
            "start": {"v": 1.5},
        },
    ),
    "bad-energy": (
        "POST",
        "/v1/plan",
        {
            "waypoints": [{"x": 0, "y": 0}, {"x": 3, "y": 0}],
            "limits": {"motor_torque": 0.6},
            "objective": "energy",
        },
    ),
    "infeasible": (
        "POST",
        "/v1/plan",
        {
            "waypoints": [{"x": 0, "y": 0}, {"x": 3, "y": 0}],
            "limits": {"motor_torque": 0.6, "speed": 1.0},
            "duration": 1.0,
            "currents": False,
        },
    ),
    "bad-inverse": (
        "POST",
        "/v1/inverse-dynamics",
        {"t": [0, 1, 1, 2, 3, 4], "x": [0, 1, 2, 3, 4, 5], "y": [0, 0, 0, 0, 0, 0]},
    ),
    "bad-limits": (
        "POST",
        "/v1/plan",
        {"waypoints": [{"x": 0, "y": 0}, {"x": 3, "y": 0}], "limits": {"motor_torque": 0}},
    ),
}


def collect() -> dict[str, Any]:
    """Every answer of a fresh one-worker service (module docstring)."""
    port = _free_port()
    env = {
        **os.environ,
        "SRM_PORT": str(port),
        "SRM_HOST": "127.0.0.1",
        "SRM_WORKERS": "1",
        "SRM_WARMUP": "false",
        "SRM_ACCESS_LOG": "false",
        "SRM_PROFILES_DIR": str(PROFILES),
        "SRM_SOLVER_TIME_LIMIT": "120",
    }
    proc = subprocess.Popen([sys.executable, "-m", "app"], cwd=ROOT, env=env)
    url = f"http://127.0.0.1:{port}"
    answers: dict[str, Any] = {}
    try:
        with httpx.Client(base_url=url, timeout=600.0) as client:
            for _ in range(600):
                try:
                    if client.get("/readyz").status_code == 200:
                        break
                except httpx.TransportError:
                    pass
                time.sleep(0.2)
            todo = _requests(client)
            for name, (method, path, body) in {**todo, **_EXTRA}.items():
                r = client.request(method, path, json=body)
                answers[name] = {"status": r.status_code, "body": _strip(r.json())}
                print(f"{name}: {r.status_code}", file=sys.stderr)
                if name.endswith("/plan") and r.status_code == 200:
                    for dname, (m, p, b) in _derived(name[:-5], r.json()).items():
                        d = client.request(m, p, json=b)
                        answers[dname] = {"status": d.status_code, "body": _strip(d.json())}
                        print(f"{dname}: {d.status_code}", file=sys.stderr)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(60)
    return answers


def _diff(a: Any, b: Any, where: str, rtol: float, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{where}.{k}: only in {'after' if k in b else 'before'}")
            else:
                _diff(a[k], b[k], f"{where}.{k}", rtol, out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{where}: length {len(a)} -> {len(b)}")
            return
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _diff(x, y, f"{where}[{i}]", rtol, out)
    elif (
        isinstance(a, float | int)
        and isinstance(b, float | int)
        and not isinstance(a, bool)
        and not isinstance(b, bool)
    ):
        if not math.isclose(a, b, rel_tol=rtol, abs_tol=1e-12):
            out.append(f"{where}: {a!r} -> {b!r}")
    elif a != b:
        out.append(f"{where}: {a!r} -> {b!r}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("save", "compare"))
    parser.add_argument("directory", type=Path)
    parser.add_argument("--rtol", type=float, default=1e-9)
    args = parser.parse_args()
    answers = collect()
    if args.mode == "save":
        args.directory.mkdir(parents=True, exist_ok=True)
        (args.directory / "answers.json").write_text(json.dumps(answers))
        print(f"saved {len(answers)} answers to {args.directory}")
        return 0
    before = json.loads((args.directory / "answers.json").read_text())
    diffs: list[str] = []
    _diff(before, answers, "", args.rtol, diffs)
    for line in diffs[:200]:
        print(line)
    print(f"{len(answers)} answers compared, {len(diffs)} differences (rtol {args.rtol:g})")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())

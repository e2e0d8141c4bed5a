"""Robot and motor profiles (``SRM_PROFILES_DIR``, ``GET /v1/profiles``, ``profile`` in a plan
request) and the ``motor`` override: loading and its errors, precedence of the request's
fields, the 422s, the motor's effect on the envelope and the currents, and a solver cache
that does not mix profiles (docs/service.md, "Robot and motor profiles")."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import httpx
import pytest
from pydantic import ValidationError

from app.core.config import Settings
from app.core.errors import ProblemError
from app.schemas.common import Problem
from app.schemas.export import Ros2ExportRequest
from app.schemas.plan import PlanRequest, PlanResponse
from app.schemas.profiles import ProfileList
from app.schemas.robot import MotorOverride, RobotInfo
from app.schemas.track import TrackRequest
from app.services.exports import build_export_task
from app.services.planning import build_plan_task, check_envelope
from app.services.profiles import ProfileError, ProfileRegistry, load_profile, load_profiles
from app.services.track import build_track_task
from model.params import default_robot
from model.srm import MotorParams, default_motor
from model.srm.magnetic_params import SaturatingMagnetics
from planners import envelope
from tests.app.conftest import PROFILES, ROOT, LiveServer, free_port

ROUTE = [{"x": 0.0, "y": 0.0}, {"x": 3.0, "y": 1.0}]
PROBLEM = "application/problem+json"


@pytest.fixture(scope="module")
def profiles() -> ProfileRegistry:
    return load_profiles(PROFILES)


def _task_error(body: dict[str, Any], profiles: ProfileRegistry) -> ProblemError:
    with pytest.raises(ProblemError) as exc:
        build_plan_task(PlanRequest.model_validate(body), profiles=profiles)
    assert exc.value.status == 422
    return exc.value


def _fields(err: ProblemError) -> list[str]:
    return [e["field"] for e in err.extensions["errors"]]


# ---- loading ---------------------------------------------------------------------------------


def test_the_example_profiles_load_beside_the_built_in_one(profiles: ProfileRegistry) -> None:
    assert list(profiles) == ["default", "compact-amr", "heavy-cart"]
    default = profiles["default"]
    assert default.robot == default_robot() and default.motor == default_motor()
    assert default.limits == {} and default.source is None
    cart = profiles["heavy-cart"]
    assert cart.source == PROFILES / "heavy-cart.json"
    assert cart.robot.platform_mass == 140.0 and cart.robot.gear_ratio == 20.0
    assert cart.robot.rotor_inertia == default_robot().rotor_inertia  # not overridden
    assert cart.motor.phase_resistance == 0.0688
    assert cart.motor.bus_voltage == default_motor().bus_voltage
    assert cart.limits["motor_torque"] == 1.0 and cart.limits["motor_envelope"] is True
    amr = profiles["compact-amr"]
    assert amr.motor.bus_voltage == 24.0 and amr.motor.current_limit == 20.0
    for p in (cart, amr):
        assert "example values" in p.provenance["status"]


def test_settings_read_the_profiles_dir(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SRM_PROFILES_DIR", str(PROFILES))
    assert Settings().profiles_dir == PROFILES
    monkeypatch.setenv("SRM_PROFILES_DIR", "")
    assert Settings().profiles_dir is None
    assert load_profiles(None).keys() == {"default"}


def _file(tmp: Path, name: str, data: dict[str, Any] | str) -> Path:
    path = tmp / f"{name}.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"motor": {"phase_resistance": -0.1}}, "motor.phase_resistance"),
        # valid alone, not as a whole motor: the band exceeds current_limit / 4
        ({"motor": {"hysteresis_band": 9.0}}, "motor.hysteresis_band"),
        ({"motor": {"magnetics": {"max_flux_linkage": 1.0}}}, "motor.magnetics.max_flux_linkage"),
        ({"robot": {"platform_mas": 30.0}}, "robot.platform_mas"),
        ({"limits": {"speed": 0.0}}, "limits.speed"),
        ({"limits": {"speed": "fast"}}, "limits.speed"),
        ({"name": "other"}, "name"),
        ({"colour": "red"}, "colour"),
        ('{"robot": {', "(json)"),
    ],
)
def test_a_bad_profile_file_is_named_with_its_field(
    tmp_path: Path, data: dict[str, Any] | str, field: str
) -> None:
    path = _file(tmp_path, "bad-one", data)
    with pytest.raises(ProfileError) as exc:
        load_profile(path)
    assert exc.value.path == path and exc.value.field == field
    assert str(path) in str(exc.value) and field in str(exc.value)
    # the directory loader stops at it too
    with pytest.raises(ProfileError, match=r"bad-one\.json"):
        load_profiles(tmp_path)


def test_default_is_reserved_and_the_directory_must_exist(tmp_path: Path) -> None:
    _file(tmp_path, "default", {"description": "mine"})
    with pytest.raises(ProfileError, match="built-in"):
        load_profiles(tmp_path)
    with pytest.raises(ProfileError, match="not a directory"):
        load_profiles(tmp_path / "missing")


def test_the_service_does_not_start_with_a_bad_profile(tmp_path: Path) -> None:
    """The real server process: it exits non-zero at once with the file and the field on
    stderr (before any worker starts)."""
    _file(tmp_path, "good", {"robot": {"platform_mass": 30.0}})
    bad = _file(tmp_path, "broken-cart", {"motor": {"phase_resistance": -1.0}})
    env = {
        **os.environ,
        "SRM_PROFILES_DIR": str(tmp_path),
        "SRM_WORKERS": "1",
        "HOST": "127.0.0.1",
        "PORT": str(free_port()),
    }
    proc = subprocess.run(
        [sys.executable, "-m", "app"], cwd=ROOT, env=env, capture_output=True, timeout=120
    )
    assert proc.returncode == 3, proc.stderr.decode()
    err = proc.stderr.decode()
    assert str(bad) in err and "motor.phase_resistance" in err and "Traceback" not in err


# ---- a request's profile and overrides ---------------------------------------------------------


def test_request_fields_win_over_the_profile_one_by_one(profiles: ProfileRegistry) -> None:
    body = {
        "waypoints": ROUTE,
        "profile": "compact-amr",
        "robot": {"platform_mass": 25.0},
        "motor": {"current_limit": 24.0},
        "limits": {"speed": 0.8, "angular_speed": None},
    }
    task = build_plan_task(PlanRequest.model_validate(body), profiles=profiles)
    p = task.problem
    assert p.robot.platform_mass == 25.0 and p.robot.gear_ratio == 6.0  # request, profile
    assert p.motor.current_limit == 24.0 and p.motor.bus_voltage == 24.0
    assert p.motor.hysteresis_band == 0.4
    lim = p.limits
    assert lim.motor_torque == 0.35 and lim.speed == 0.8  # profile, request
    assert lim.angular_speed is None and lim.lateral_acceleration == 1.0  # null removes it
    assert lim.motor_envelope is True
    assert task.motor_name == "compact-amr+request"
    assert (
        build_plan_task(
            PlanRequest.model_validate({"waypoints": ROUTE, "profile": "compact-amr"}),
            profiles=profiles,
        ).motor_name
        == "compact-amr"
    )
    plain = {"waypoints": ROUTE, "limits": {"motor_torque": 0.6}}
    task = build_plan_task(PlanRequest.model_validate(plain), profiles=profiles)
    assert task.problem.motor == default_motor() and task.motor_name == "srm-8-6-48v"


def test_a_partial_magnetics_override_keeps_the_other_fields(profiles: ProfileRegistry) -> None:
    body = {
        "waypoints": ROUTE,
        "limits": {"motor_torque": 0.6},
        "motor": {"magnetics": {"max_current": 30.0}, "turn_on_angle": 2.0},
    }
    motor = build_plan_task(PlanRequest.model_validate(body), profiles=profiles).problem.motor
    base = default_motor()
    assert isinstance(motor.magnetics, SaturatingMagnetics)
    assert isinstance(base.magnetics, SaturatingMagnetics)
    assert motor.magnetics.max_current == 30.0
    assert motor.magnetics.max_flux_linkage == base.magnetics.max_flux_linkage
    assert motor.turn_off_angle == pytest.approx(2.0 + 15.0 + 12.0)  # re-derived
    # another kind replaces the magnetics whole: a linear model needs its profile
    body["motor"] = {"magnetics": {"kind": "linear"}}
    err = _task_error(body, profiles)
    assert _fields(err) == ["motor.magnetics.profile"]


def test_unknown_profile_is_a_422_naming_profile_with_the_known_names(
    profiles: ProfileRegistry,
) -> None:
    err = _task_error({"waypoints": ROUTE, "profile": "forklift"}, profiles)
    assert _fields(err) == ["profile"]
    assert err.extensions["profiles"] == ["default", "compact-amr", "heavy-cart"]
    assert "forklift" in err.detail and "heavy-cart" in err.detail
    # without a profiles directory only the built-in one is known
    err = _task_error({"waypoints": ROUTE, "profile": "heavy-cart"}, load_profiles(None))
    assert err.extensions["profiles"] == ["default"]


def test_motor_torque_is_required_unless_the_profile_gives_it(profiles: ProfileRegistry) -> None:
    err = _task_error({"waypoints": ROUTE}, profiles)
    assert _fields(err) == ["limits.motor_torque"]
    err = _task_error({"waypoints": ROUTE, "profile": "default"}, profiles)
    assert _fields(err) == ["limits.motor_torque"] and "'default'" in str(err.extensions)


def test_a_bad_motor_override_names_its_field(profiles: ProfileRegistry) -> None:
    with pytest.raises(ValidationError) as exc:  # the schema's own range
        PlanRequest.model_validate({"waypoints": ROUTE, "motor": {"phase_resistance": -0.05}})
    assert exc.value.errors()[0]["loc"] == ("motor", "phase_resistance")
    body = {"waypoints": ROUTE, "profile": "heavy-cart", "motor": {"current_limit": 1.0}}
    err = _task_error(body, profiles)  # as a whole motor: band 0.5 A > 1 A / 4
    assert _fields(err) == ["motor.hysteresis_band"]
    # the pole counts: the field whose value breaks the rule (8 stator poles, 3 phases)
    geometry = {"phases": 3, "stator_poles": 8, "rotor_poles": 6}
    err = _task_error({"waypoints": ROUTE, "motor": geometry}, profiles)
    assert _fields(err) == ["motor.stator_poles"]
    assert "multiple of 2 * phases" in err.extensions["errors"][0]["message"]


def test_exports_and_track_plan_requests_take_the_profile(profiles: ProfileRegistry) -> None:
    body = {"waypoints": ROUTE, "profile": "heavy-cart", "motor": {"bus_voltage": 36.0}}
    export = build_export_task(
        Ros2ExportRequest.model_validate(body), 10_000, 200_000, profiles=profiles
    )
    assert export.plan.problem.robot.platform_mass == 140.0
    assert export.plan.problem.motor.bus_voltage == 36.0
    track = build_track_task(
        TrackRequest.model_validate({"plan_request": body}), 200_000, profiles=profiles
    )
    assert track.problem is not None and track.problem.robot.gear_ratio == 20.0
    with pytest.raises(ProblemError) as exc:
        build_track_task(
            TrackRequest.model_validate({"plan_request": {**body, "profile": "forklift"}}),
            200_000,
            profiles=profiles,
        )
    assert _fields(exc.value) == ["plan_request.profile"]


def test_a_motor_whose_envelope_holds_no_torque_is_a_422_in_the_worker(
    profiles: ProfileRegistry, monkeypatch: pytest.MonkeyPatch
) -> None:
    """(A 10 V bus on 15 ohm windings has such an envelope; it takes 7 s to compute, so the
    envelope is stubbed here.)"""
    body = {"waypoints": ROUTE, "profile": "compact-amr", "motor": {"bus_voltage": 10.0}}
    task = build_plan_task(PlanRequest.model_validate(body), profiles=profiles)
    weak = envelope.EnvelopeLimits(motor_torque=0.0, motor_power=0.0, motor_speed=2.0)
    monkeypatch.setattr(envelope, "envelope_limits", lambda motor: weak)
    with pytest.raises(ProblemError) as exc:
        check_envelope(task.problem)
    assert _fields(exc.value) == ["motor", "limits.motor_envelope"]
    assert "motor_torque 0" in exc.value.detail and "motor_speed" not in exc.value.detail


def test_motor_override_mirrors_motor_params() -> None:
    assert set(MotorOverride.model_fields) == set(MotorParams.model_fields)
    for name, info in MotorOverride.model_fields.items():
        assert info.description == MotorParams.model_fields[name].description, name


# ---- on the live server ------------------------------------------------------------------------


def _problem(r: httpx.Response, field: str) -> Problem:
    assert r.status_code == 422, r.text
    assert r.headers["content-type"] == PROBLEM
    p = Problem.model_validate(r.json())
    assert p.code == "validation_error" and [e.field for e in p.errors or []] == [field]
    return p


def test_get_profiles_lists_them_with_units(client: httpx.Client) -> None:
    r = client.get("/v1/profiles")
    assert r.status_code == 200
    listed = ProfileList.model_validate(r.json())
    by_name = {p.name: p for p in listed.profiles}
    assert list(by_name) == ["default", "compact-amr", "heavy-cart"]
    cart = by_name["heavy-cart"]
    assert cart.source == "heavy-cart.json" and "tugger" in cart.description
    assert cart.robot["platform_mass"].value == 140.0 and cart.robot["platform_mass"].unit == "kg"
    assert cart.motor is not None and cart.motor["phase_resistance"].unit == "ohm"
    assert cart.limits["motor_torque"].value == 1.0 and cart.limits["motor_torque"].unit == "N m"
    assert "robot.platform_mass" in cart.overrides and "motor.phase_resistance" in cart.overrides
    assert by_name["default"].overrides == [] and by_name["default"].limits == {}
    for p in listed.profiles:
        assert p.motor is not None
        for name, param in {**p.robot, **p.motor, **p.limits}.items():
            numeric = isinstance(param.value, int | float) and not isinstance(param.value, bool)
            assert param.unit or not numeric, (p.name, name)
            assert param.description and param.description != name.split(".")[-1], name


def test_get_robot_shows_every_motor_field_with_unit_and_description(
    client: httpx.Client,
) -> None:
    info = RobotInfo.model_validate(client.get("/v1/robot").json())
    assert info.motor is not None
    params = info.motor.parameters
    assert {"bus_voltage", "phase_resistance", "magnetics.kind", "magnetics.max_current"} <= set(
        params
    )
    for name, param in params.items():
        numeric = isinstance(param.value, int | float) and not isinstance(param.value, bool)
        assert param.unit if numeric else param.unit == "", name
        assert param.description and param.description != name.split(".")[-1], name
    assert params["bus_voltage"].unit == "V" and params["tsf_overlap"].unit == "deg"


def test_plan_errors_of_profile_and_motor_are_422s(client: httpx.Client) -> None:
    p = _problem(
        client.post("/v1/plan", json={"waypoints": ROUTE, "profile": "forklift"}), "profile"
    )
    assert p.profiles == ["default", "compact-amr", "heavy-cart"]
    body = {"waypoints": ROUTE, "profile": "heavy-cart", "motor": {"phase_resistance": -0.05}}
    _problem(client.post("/v1/plan", json=body), "motor.phase_resistance")
    body["motor"] = {"hysteresis_band": 9.0}
    _problem(client.post("/v1/plan", json=body), "motor.hysteresis_band")
    body = {"waypoints": ROUTE, "profile": "heavy-cart", "motor": {"magnetics": {"kind": "x"}}}
    _problem(client.post("/v1/plan", json=body), "motor.magnetics.kind")


def _plan(client: httpx.Client, body: dict[str, Any]) -> PlanResponse:
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 200, r.text
    return PlanResponse.model_validate(r.json())


def test_a_lower_bus_voltage_under_the_envelope_gives_a_longer_plan(client: httpx.Client) -> None:
    body = {
        "waypoints": [{"x": 0.0, "y": 0.0}, {"x": 6.0, "y": 0.0}],
        "limits": {"motor_torque": 2.0, "motor_envelope": True},
        "currents": False,
    }
    full = _plan(client, body)
    half = _plan(client, {**body, "motor": {"bus_voltage": 24.0}})
    # the back-EMF eats half the bus at half the speed: the 24 V envelope's speed cap is
    # about half the 48 V one's (observed 79 vs 162 rad/s, 8.0 vs 4.0 s)
    assert half.duration > 1.5 * full.duration, (full.duration, half.duration)
    top = [max(map(abs, p.trajectory.motor_speed_left)) for p in (full, half)]
    assert top[1] < 0.6 * top[0], top


def test_the_currents_use_the_requests_motor_and_name_it(client: httpx.Client) -> None:
    body = {
        "waypoints": [{"x": 0.0, "y": 0.0}, {"x": 2.0, "y": 0.0}],
        "profile": "heavy-cart",
        "limits": {"motor_envelope": False},
        "currents": {"output_period": 0.05},
    }
    cart = _plan(client, body)
    hot = _plan(client, {**body, "motor": {"phase_resistance": 2 * 0.0688}})
    assert cart.currents is not None and hot.currents is not None
    assert cart.currents.motor == "heavy-cart" and hot.currents.motor == "heavy-cart+request"
    assert hot.duration == pytest.approx(cart.duration, rel=1e-6)  # the plan is the same
    ratio = hot.currents.energy.copper.left / cart.currents.energy.copper.left
    assert 1.8 < ratio < 2.2, ratio  # the same currents through twice the resistance


#: a fresh process plans each body with a new solver cache, then alternates them on its
#: process-wide cache (argv: profiles dir, bodies as JSON)
FRESH = """
import json, sys
from pathlib import Path
from app.schemas.plan import PlanRequest
from app.services.exports import build_export_task
from app.services.planning import build_plan_task, check_envelope
from app.services.profiles import load_profiles
from planners import plan
from planners.transcription import TranscriptionCache

registry = load_profiles(Path(sys.argv[1]))
bodies = json.loads(sys.argv[2])
def problem(body):
    return build_plan_task(PlanRequest.model_validate(body), profiles=registry).problem
fresh = {n: plan(problem(b), cache=TranscriptionCache()).duration for n, b in bodies.items()}
shared = [[n, plan(problem(b)).duration] for _ in range(2) for n, b in bodies.items()]
print(json.dumps({"fresh": fresh, "shared": shared}))
"""


def test_the_solver_cache_does_not_mix_profiles(server: LiveServer) -> None:
    bodies = {
        name: {
            "waypoints": ROUTE,
            "profile": name,
            "limits": {"motor_envelope": False},
            "currents": False,
        }
        for name in ("heavy-cart", "compact-amr")
    }
    served: list[tuple[str, float]] = []
    with httpx.Client(base_url=server.url, timeout=120) as c:
        for _ in range(2):
            for name, body in bodies.items():
                served.append((name, _plan(c, body).duration))
    out = subprocess.run(
        [sys.executable, "-c", FRESH, str(PROFILES), json.dumps(bodies)],
        cwd=ROOT,
        capture_output=True,
        check=True,
        timeout=300,
    )
    ref = json.loads(out.stdout.decode().strip().splitlines()[-1])
    fresh: dict[str, float] = ref["fresh"]
    # the two robots plan differently, so a mixed-up cache would show
    assert abs(fresh["heavy-cart"] / fresh["compact-amr"] - 1) > 0.01, fresh
    # a repeat is solved again as one NLP on the mesh its first plan ended on, which IPOPT
    # (tol 1e-5) may end some 1e-5 of the duration away from the first plan; a mixed-up
    # cache would be 10 % off
    for name, duration in [*served, *ref["shared"]]:
        assert duration == pytest.approx(fresh[name], rel=1e-4), (name, duration, served, ref)

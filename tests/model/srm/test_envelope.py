"""Torque-speed envelope: stored for the default motor, consistent with fresh simulations,
kept on disk for later processes."""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest

from model.srm.envelope import (
    DEFICIT_TOLERANCE,
    TorqueSpeedEnvelope,
    _stored,
    envelope,
    envelope_torque,
    mean_torque,
    motor_key,
    torque_speed_envelope,
)
from model.srm.envelope_cache import read, write
from model.srm.params import MotorParams

#: the module itself (``model.srm.envelope`` is also the name of the package's function)
envelope_module = importlib.import_module("model.srm.envelope")


def test_default_envelope_is_stored_for_these_parameters(motor: MotorParams) -> None:
    assert _stored(motor) is not None  # regenerate with python -m model.srm envelope --write


def test_envelope_shape_and_limits(motor: MotorParams) -> None:
    speeds, torques = torque_speed_envelope(motor)
    env = envelope(motor)
    assert speeds[0] == 0.0 and np.all(np.diff(speeds) > 0)
    assert np.all(np.diff(torques) <= 0.0) and np.all(np.diff(env.braking) <= 0.0)
    # standstill: current limit through the TSF, near the 2.9 N m peak phase torque
    assert 2.5 < torques[0] < 3.0
    assert 300.0 < env.base_speed < 450.0
    assert torques[-1] < 0.05 * torques[0]
    # quadrants: positive torque at negative speed is braking by the mirror symmetry
    w = 150.0
    assert envelope_torque(motor, w, 1.0) == pytest.approx(np.interp(w, speeds, torques))
    assert envelope_torque(motor, -w, -1.0) == pytest.approx(np.interp(w, speeds, torques))
    assert envelope_torque(motor, -w, 1.0) == pytest.approx(np.interp(w, speeds, env.braking))


@pytest.mark.parametrize("speed", [200.0, 450.0])
def test_envelope_value_is_tracked_and_more_is_not(motor: MotorParams, speed: float) -> None:
    limit = float(envelope_torque(motor, speed))
    ok = mean_torque(motor, speed, 0.98 * limit)
    assert ok >= (1.0 - DEFICIT_TOLERANCE) * 0.98 * limit
    over = 1.3 * limit
    assert mean_torque(motor, speed, over) < (1.0 - DEFICIT_TOLERANCE) * over


def _other_motor(motor: MotorParams, bus_voltage: float) -> MotorParams:
    """The default motor at another bus voltage: an envelope nobody stored."""
    return motor.model_copy(update={"bus_voltage": bus_voltage})


def test_disk_cache_round_trip_is_exact(
    motor: MotorParams, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PLANNER_ENVELOPE_DIR", str(tmp_path / "envelopes"))
    env = envelope(motor)
    key = "0" * 64
    write(key, env.speeds, env.motoring, env.braking, env.base_speed)
    back = read(key)
    assert back is not None
    for got, want in zip(back, (env.speeds, env.motoring, env.braking), strict=False):
        np.testing.assert_array_equal(got, want)
    assert back[3] == env.base_speed
    assert read("1" * 64) is None  # another key has no file
    # no temporary file is left beside the envelope
    assert [p.name for p in (tmp_path / "envelopes").iterdir()] == [f"envelope-{key}.json"]


def test_envelope_read_from_disk_is_not_computed_again(
    motor: MotorParams, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An envelope an earlier process computed is read, not simulated again."""
    monkeypatch.setenv("PLANNER_ENVELOPE_DIR", str(tmp_path))
    other = _other_motor(motor, 47.25)
    known = envelope(motor)
    calls: list[MotorParams] = []

    def compute(m: MotorParams) -> TorqueSpeedEnvelope:
        calls.append(m)
        return known

    monkeypatch.setattr(envelope_module, "compute_envelope", compute)
    # an earlier process: computes (here: the stand-in) and writes the file
    assert read(motor_key(other)) is None
    first = envelope.__wrapped__(other)
    assert calls == [other] and first is known
    # a later process (the in-process memo bypassed): reads it, computes nothing
    second = envelope.__wrapped__(other)
    assert calls == [other]
    np.testing.assert_array_equal(second.motoring, known.motoring)
    assert second.base_speed == known.base_speed


@pytest.mark.parametrize(
    "content",
    [
        "{not json",
        "[1, 2]",
        '{"motor_key": "KEY", "speeds": [0.0, 1.0], "motoring": [1.0], '
        '"braking": [1.0, 0.5], "base_speed": 1.0}',
        '{"motor_key": "KEY", "speeds": [0.0, 1.0], "motoring": [1.0, NaN], '
        '"braking": [1.0, 0.5], "base_speed": 1.0}',
        '{"motor_key": "KEY", "speeds": [1.0, 0.0], "motoring": [1.0, 0.5], '
        '"braking": [1.0, 0.5], "base_speed": 1.0}',
        '{"motor_key": "another", "speeds": [0.0, 1.0], "motoring": [1.0, 0.5], '
        '"braking": [1.0, 0.5], "base_speed": 1.0}',
    ],
    ids=["not-json", "not-an-object", "lengths", "nan", "speeds-falling", "other-key"],
)
def test_a_bad_cache_file_is_ignored_and_replaced(
    motor: MotorParams, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, content: str
) -> None:
    monkeypatch.setenv("PLANNER_ENVELOPE_DIR", str(tmp_path))
    other = _other_motor(motor, 46.5)
    key = motor_key(other)
    path = tmp_path / f"envelope-{key}.json"
    path.write_text(content.replace("KEY", key), "utf-8")
    known = envelope(motor)
    monkeypatch.setattr(envelope_module, "compute_envelope", lambda m: known)
    got = envelope.__wrapped__(other)
    assert got is known
    replaced = read(key)
    assert replaced is not None
    np.testing.assert_array_equal(replaced[0], known.speeds)


def test_an_unwritable_cache_costs_only_the_cache(
    motor: MotorParams, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("", "utf-8")
    monkeypatch.setenv("PLANNER_ENVELOPE_DIR", str(blocker / "envelopes"))
    known = envelope(motor)
    monkeypatch.setattr(envelope_module, "compute_envelope", lambda m: known)
    assert envelope.__wrapped__(_other_motor(motor, 45.75)) is known

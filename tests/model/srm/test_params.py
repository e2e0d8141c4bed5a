"""Motor parameters: validation names the field; the default profile follows the turns rule."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pydantic import ValidationError

from model.srm.magnetic_params import SaturatingMagnetics
from model.srm.params import MotorParams, default_motor, motor_6_4_linear


def _data() -> dict[str, Any]:
    return default_motor().model_dump()


def _loc(err: ValidationError) -> tuple[Any, ...]:
    return tuple(err.errors()[0]["loc"])


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("phase_resistance", 0.0),
        ("phase_resistance", float("nan")),
        ("bus_voltage", float("inf")),
        ("current_limit", -1.0),
        ("hysteresis_band", 0.0),
        ("hysteresis_band", 10.0),  # more than current_limit / 4
        ("tsf_overlap", 16.0),  # more than the 15 deg stroke
        ("turn_on_angle", -1.0),
        ("turn_off_angle", 30.0),  # must be turn_on + stroke + overlap = 28
        ("friction", -0.1),
        ("tsf_kind", "quadratic"),
        ("chopping", "medium"),
        ("rotor_poles", 4),  # 8/4 does not give 4 phases
        ("phases", 1),
    ],
)
def test_invalid_value_names_the_field(field: str, value: object) -> None:
    data = _data()
    data[field] = value
    with pytest.raises(ValidationError) as exc:
        MotorParams.model_validate(data)
    assert _loc(exc.value)[0] == field


def test_turn_on_too_late_is_rejected() -> None:
    data = _data()
    data["turn_on_angle"] = 5.0  # window would end at 32 deg, past alignment at 30 deg
    data["turn_off_angle"] = None
    with pytest.raises(ValidationError) as exc:
        MotorParams.model_validate(data)
    assert _loc(exc.value)[0] == "turn_off_angle"
    assert "aligned" in str(exc.value)


def test_nested_magnetics_errors_name_the_subfield() -> None:
    data = _data()
    data["magnetics"]["saturated_inductance"] = float("nan")
    with pytest.raises(ValidationError) as exc:
        MotorParams.model_validate(data)
    assert _loc(exc.value)[:3] == ("magnetics", "saturating", "saturated_inductance")


def test_unknown_fields_and_rotor_inertia_are_forbidden() -> None:
    data = _data()
    data["rotor_inertia"] = 5e-4  # the robot's field, never the motor's
    with pytest.raises(ValidationError) as exc:
        MotorParams.model_validate(data)
    assert _loc(exc.value)[0] == "rotor_inertia"
    assert "rotor_inertia" not in MotorParams.model_fields


def test_frozen() -> None:
    m = default_motor()
    with pytest.raises(ValidationError):
        m.bus_voltage = 24.0  # type: ignore[misc]


def test_turn_off_is_derived() -> None:
    data = _data()
    data["turn_off_angle"] = None
    m = MotorParams.model_validate(data)
    assert m.turn_off == pytest.approx(m.turn_on_angle + m.stroke + m.tsf_overlap, abs=1e-12)
    assert m.turn_off == pytest.approx(28.0, abs=1e-12)


def test_default_motor_is_the_1hp_set_scaled_by_turns() -> None:
    m = default_motor()
    k = 300.0 / 48.0
    assert (m.phases, m.stator_poles, m.rotor_poles, m.bus_voltage) == (4, 8, 6, 48.0)
    mag = m.magnetics
    assert isinstance(mag, SaturatingMagnetics)
    assert m.phase_resistance == pytest.approx(2.15 / k**2, rel=1e-3)
    assert mag.unaligned_inductance == pytest.approx(8.7e-3 / k**2, rel=1e-3)
    assert mag.aligned_inductance == pytest.approx(0.25 / k**2, rel=1e-3)
    assert mag.saturated_inductance == pytest.approx(0.5e-3 / k**2, rel=1e-3)
    assert mag.max_current == pytest.approx(5.0 * k, rel=1e-12)
    assert mag.max_flux_linkage == pytest.approx(0.3 / k, rel=1e-12)
    assert m.stroke == pytest.approx(15.0)


def test_6_4_profile() -> None:
    m = motor_6_4_linear()
    assert (m.phases, m.stator_poles, m.rotor_poles) == (3, 6, 4)
    assert m.stroke == pytest.approx(30.0)
    assert m.turn_off == pytest.approx(43.5)
    assert math.isclose(m.pitch, 90.0)

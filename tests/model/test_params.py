"""Parameter validation names the offending field; lumped values of the default robot."""

import numpy as np
import pytest
from pydantic import ValidationError

from model import RobotParams, default_robot
from model.params import PARAM_ORDER


def test_default_robot_lumped_values() -> None:
    p = default_robot()
    # J_y = 0.0075 + 100 * 5e-4 = 0.0575 kg m^2
    assert p.J_y == pytest.approx(0.0575, rel=1e-12)
    # m = 40 + 3 + 2 (0.0075 + 100 * 5e-4) / 0.01 = 54.5 kg
    assert p.m == pytest.approx(54.5, rel=1e-12)
    # J = 2 + 0.008 + 14.5 * 0.0625 + 40 * 0.0025 = 3.01425 kg m^2
    assert pytest.approx(3.01425, rel=1e-12) == p.J


def test_default_robot_coefficients_of_eq10() -> None:
    p = default_robot()
    assert p.a45 == pytest.approx(40 * 0.05 / 54.5, rel=1e-12)  # 0.0366972 1/m
    assert p.m4 == pytest.approx(1 / (54.5 * 0.1), rel=1e-12)  # 0.183486 1/(kg m)
    assert p.a54 == pytest.approx(-40 * 0.05 / 3.01425, rel=1e-12)  # -0.663515 1/m
    assert p.m5 == pytest.approx(0.25 / (3.01425 * 0.1), rel=1e-12)  # 0.829394, not 1/(J r)
    assert p.total_mass == pytest.approx(43.0)


def test_parameter_vector_follows_param_order() -> None:
    p = default_robot().with_overrides(viscous_friction=0.3, gear_efficiency=0.9)
    v = p.vector()
    assert v.shape == (len(PARAM_ORDER),)
    for i, name in enumerate(PARAM_ORDER):
        assert v[i] == getattr(p, name)
    assert np.count_nonzero(v == 0.3) == 1


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("platform_mass", 0.0),
        ("platform_mass", float("nan")),
        ("wheel_mass", -1.0),
        ("wheel_radius", 0.0),
        ("wheel_radius", float("inf")),
        ("half_track", -0.1),
        ("com_offset", float("nan")),
        ("com_offset", float("-inf")),
        ("com_offset", 11.0),
        ("platform_inertia", -1e-3),
        ("wheel_inertia_yaw", -1e-4),
        ("wheel_inertia_spin", -1e-4),
        ("gear_ratio", 0.0),
        ("gear_ratio", -10.0),
        ("rotor_inertia", -1e-6),
        ("gear_efficiency", 0.0),
        ("gear_efficiency", 1.2),
        ("gear_efficiency", -0.5),
        ("viscous_friction", -0.1),
        ("rolling_resistance", -0.01),
        ("rolling_smoothing_speed", 0.0),
        ("platform_mass", "heavy"),
    ],
)
def test_invalid_parameter_names_the_field(field: str, value: object) -> None:
    data = default_robot().model_dump()
    data[field] = value
    with pytest.raises(ValidationError) as exc:
        RobotParams.model_validate(data)
    errors = exc.value.errors()
    assert len(errors) == 1
    assert errors[0]["loc"] == (field,)
    assert field in str(exc.value)


def test_valid_edge_values_are_accepted() -> None:
    p = default_robot().with_overrides(
        com_offset=-0.3, gear_efficiency=1.0, platform_inertia=0.0, rotor_inertia=0.0
    )
    assert p.com_offset == -0.3
    assert p.a45 < 0 < p.a54  # the a-terms flip sign with a


def test_with_overrides_validates_and_names_the_field() -> None:
    with pytest.raises(ValidationError) as exc:
        default_robot().with_overrides(half_track=0.0)
    assert exc.value.errors()[0]["loc"] == ("half_track",)


def test_unknown_and_missing_fields_are_named() -> None:
    data = default_robot().model_dump()
    data["wheel_base"] = 0.5
    with pytest.raises(ValidationError) as exc:
        RobotParams.model_validate(data)
    assert exc.value.errors()[0]["loc"] == ("wheel_base",)
    data = default_robot().model_dump()
    del data["wheel_radius"]
    with pytest.raises(ValidationError) as exc:
        RobotParams.model_validate(data)
    assert exc.value.errors()[0]["loc"] == ("wheel_radius",)
    assert exc.value.errors()[0]["type"] == "missing"


def test_params_are_immutable() -> None:
    p = default_robot()
    with pytest.raises(ValidationError):
        p.wheel_radius = 0.2  # type: ignore[misc]

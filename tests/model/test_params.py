"""Parameter validation names the offending field; lumped values of the default robot."""

import pytest
from pydantic import ValidationError

from model import RobotParams, default_robot


def test_default_robot_lumped_values() -> None:
    p = default_robot()
    # m = 40 + 3 + 2 (0.0075 + 100 * 5e-4) / 0.01 = 54.5 kg
    assert p.m == pytest.approx(54.5, rel=1e-12)
    # J = 2 + 0.008 + 14.5 * 0.0625 + 40 * 0.0025 = 3.01425 kg m^2
    assert p.J == pytest.approx(3.01425, rel=1e-12)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("platform_mass", 0.0),
        ("wheel_mass", -1.0),
        ("wheel_radius", 0.0),
        ("half_track", -0.1),
        ("platform_inertia", -1e-3),
        ("rotor_inertia", -1e-6),
        ("gear_efficiency", 0.0),
        ("gear_efficiency", 1.2),
        ("platform_mass", float("nan")),
    ],
)
def test_invalid_parameter_names_the_field(field: str, value: float) -> None:
    data = default_robot().model_dump()
    data[field] = value
    with pytest.raises(ValidationError) as exc:
        RobotParams.model_validate(data)
    assert exc.value.errors()[0]["loc"] == (field,)

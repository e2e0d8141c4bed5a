"""The registry of constraint families (:mod:`planners.constraints`)."""

from __future__ import annotations

import numpy as np

from app.schemas.inverse import InverseLimits
from model.kinematics import motor_speeds
from model.params import default_robot
from planners.constraints import (
    BY_LIMIT,
    LIMIT_ROWS,
    PATH_FAMILIES,
    POINT_FAMILIES,
    REGISTRY,
    limit_samples,
)
from planners.problem import Limits


def test_rows_and_families_keep_their_order() -> None:
    """The NLP's rows and the layouts' family names are those the cached NLPs were built
    with: a reordering changes every solve."""
    assert LIMIT_ROWS == (
        ("torque_left", "motor_torque"),
        ("torque_right", "motor_torque"),
        ("speed", "speed"),
        ("angular_speed", "angular_speed"),
        ("motor_speed_left", "motor_speed"),
        ("motor_speed_right", "motor_speed"),
        ("power_left", "motor_power"),
        ("power_right", "motor_power"),
        ("lateral_acceleration", "lateral_acceleration"),
    )
    assert tuple(PATH_FAMILIES) == (
        "angular_speed",
        "motor_speed",
        "motor_power",
        "lateral_acceleration",
        "corridor",
        "corridor_box",
    )
    stops = [f.columns.stop for f in POINT_FAMILIES]
    assert [f.columns.start for f in POINT_FAMILIES] == [0, *stops[:-1]]


def test_every_limit_is_a_field_of_the_limits_and_of_the_inverse_endpoint() -> None:
    for fam in REGISTRY:
        assert len({f.name for f in REGISTRY}) == len(REGISTRY)
        if fam.limit is not None:
            assert fam.limit in Limits.model_fields
    assert set(InverseLimits.model_fields) <= set(BY_LIMIT)


def test_rows_are_the_stated_formulas() -> None:
    robot = default_robot()
    rng = np.random.default_rng(3)
    z = rng.normal(size=(60, 7))
    values = limit_samples(robot, z)
    V, omega, T = z[:, 3], z[:, 4], z[:, 5:7]
    wl, wr = motor_speeds(V, omega, robot.gear_ratio, robot.wheel_radius, robot.half_track)
    want = np.column_stack([T, V, omega, wl, wr, T[:, 0] * wl, T[:, 1] * wr, V * omega])
    np.testing.assert_allclose(values, want, rtol=1e-12, atol=1e-12)
    t = np.linspace(0.0, 1.0, 60)
    rate = BY_LIMIT["motor_torque_rate"].magnitude(t, z, values)
    np.testing.assert_allclose(rate, np.abs(np.gradient(T, t, axis=0)).max(axis=1))
    power = BY_LIMIT["motor_power"].magnitude(t, z, values)
    np.testing.assert_allclose(power, np.maximum(np.abs(T[:, 0] * wl), np.abs(T[:, 1] * wr)))

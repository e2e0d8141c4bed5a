"""The published linear 6/4 case: speed loop at 100 rad/s after a 1.5 N m load step."""

from __future__ import annotations

import numpy as np
import pytest

from model.srm.harness import published_6_4_case, simulate_speed_loop, window_mean


def test_published_linear_6_4_case() -> None:
    motor, case = published_6_4_case()
    run = simulate_speed_loop(motor, case)
    t_from = case.duration - 0.1
    speed = window_mean(run, run.speed_mean, t_from)
    torque = window_mean(run, run.torque_mean, t_from)
    assert speed == pytest.approx(case.speed_reference, rel=1e-3)
    # steady state: load + friction = 1.5 + 0.001 * 100 = 1.6 N m; published 1.601 N m
    assert torque == pytest.approx(1.601, rel=0.02)
    peak = float(np.max(run.peak_current))
    assert peak == pytest.approx(7.1, rel=0.05)  # published "about 7.1-7.2 A"
    assert np.min(run.current_min) >= 0.0
    assert abs(run.energy_residual) < 0.01 * abs(run.bus_energy)

"""Integral action against a constant rolling resistance the plan did not know about.

The plant has C_rr = 0.03 (a force of 0.03 x 43 kg x g = 12.7 N against the motion, 0.063 N m
per motor, 10 % of the torque limit) with a near-Coulomb smooth sign (v_s = 1 mm/s); the plan
and the controller's model have none. Open loop the robot stops metres short. Closed loop:

- with the integral, the final error is at most 1 cm, and during the cruise the
  along-track error against the schedule is essentially zero;
- without it, the proportional part has to carry the friction: a steady along-track lag of
  F / K_a (about 3.2 mm with the default gains) and a larger final error.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.tracking.conftest import Planned
from tracking import ControllerOptions, PlantPerturbation, RunResult, track

ROLLING = PlantPerturbation(rolling_resistance=0.03, rolling_smoothing_speed=1e-3)
CASES = ("straight-10m", "square-4m")


def _cruise_lag(run: RunResult, tf: float) -> float:
    """Median along-track error against the schedule over the middle third of the plan [m]."""
    mid = (run.t > tf / 3) & (run.t < 2 * tf / 3)
    return float(np.median(run.controller_error[mid, 0]))


@pytest.mark.parametrize("name", CASES)
def test_integral_removes_rolling_resistance_error(name: str, planned: dict[str, Planned]) -> None:
    p = planned[name]
    tf = p.reference.duration
    runs = {
        integral: track(
            p.result,
            p.problem.robot,
            p.torque_limit,
            ROLLING,
            ControllerOptions(integral=integral),
        )
        for integral in (True, False)
    }
    with_i, without_i = runs[True].closed_loop, runs[False].closed_loop
    open_loop = runs[True].open_loop
    lag_i, lag_p = _cruise_lag(with_i, tf), _cruise_lag(without_i, tf)
    print(
        f"{name}: open loop final {open_loop.final_error:.2f} m; with integral final "
        f"{with_i.final_error * 1e3:.4f} mm, cruise lag {lag_i * 1e3:.3f} mm; without final "
        f"{without_i.final_error * 1e3:.4f} mm, cruise lag {lag_p * 1e3:.3f} mm"
    )
    assert open_loop.final_error > 1.0
    assert with_i.final_error <= 0.01
    assert abs(lag_i) <= 0.5e-3
    # without the integral the P part carries the friction: a steady lag, larger final error
    assert lag_p < -2e-3
    assert abs(lag_p) > 5 * abs(lag_i)
    assert without_i.final_error > with_i.final_error
    for run in (with_i, without_i):
        assert run.max_torque <= p.torque_limit * (1 + 1e-12)
        assert not run.diverged

"""Locked rotor voltage steps through the drive's own flux-linkage integrator and tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.srm.harness import locked_rotor_current
from model.srm.params import MotorParams
from model.srm.tables import magnetics_of


@pytest.mark.parametrize(
    ("where", "angle_deg", "L"), [("aligned", 45.0, 0.150), ("unaligned", 0.0, 0.020)]
)
def test_linear_step_response(
    motor_6_4: MotorParams, where: str, angle_deg: float, L: float
) -> None:
    """i(t) = (V/R)(1 - exp(-t R / L)) at the aligned and unaligned positions, to 1e-3."""
    R, V = motor_6_4.phase_resistance, 10.0
    assert float(magnetics_of(motor_6_4).inductance(math.radians(angle_deg))) == pytest.approx(L)  # type: ignore[attr-defined]
    tau = L / R
    t, i = locked_rotor_current(motor_6_4, math.radians(angle_deg), V, 5.0 * tau)
    exact = (V / R) * (1.0 - np.exp(-t * R / L))
    sel = t >= 1e-5
    rel = np.abs(i[sel] - exact[sel]) / exact[sel]
    assert np.max(rel) < 1e-3, (where, np.max(rel))


@pytest.mark.parametrize("angle_deg", [30.0, 15.0])
def test_saturating_final_current_and_initial_slope(motor: MotorParams, angle_deg: float) -> None:
    """Final current V/R; initial di/dt = V / L_inc(theta, 0) (aligned and mid-stroke)."""
    R, V = motor.phase_resistance, 1.0  # V/R = 18.2 A, well into saturation when aligned
    mod = magnetics_of(motor)
    th = math.radians(angle_deg)
    t, i = locked_rotor_current(motor, th, V, 2.0)
    assert i[-1] == pytest.approx(V / R, rel=1e-3)
    n = 10  # first 10 us: R i << V and L_inc(i) ~ L_inc(0)
    slope = i[n] / t[n]
    expected = V / float(mod.incremental_inductance(th, 0.0))
    assert slope == pytest.approx(expected, rel=2e-3)


@pytest.mark.parametrize(("angle_deg", "L"), [(45.0, 0.150), (0.0, 0.020)])
def test_flux_step_is_second_order(motor_6_4: MotorParams, angle_deg: float, L: float) -> None:
    """The flux-linkage step is the trapezoidal rule: halving h divides the error of the
    linear RL response by 4 (the explicit step psi += h (U - R i) divides it by 2).

    On the linear 6/4 motor the flux table is exact in psi at these angles (i = psi / L), so
    the error is the integrator's alone; steps of tau / 200 .. tau / 800 keep it far above
    the round-off.
    """
    R, V = motor_6_4.phase_resistance, 10.0
    tau = L / R
    errors = []
    for h in (tau / 200, tau / 400, tau / 800):
        t, i = locked_rotor_current(motor_6_4, math.radians(angle_deg), V, 2.0 * tau, step=h)
        exact = (V / R) * (1.0 - np.exp(-t * R / L))
        errors.append(float(np.max(np.abs(i - exact))) / (V / R))
    orders = [math.log2(errors[k] / errors[k + 1]) for k in range(2)]
    assert min(orders) > 1.9, (errors, orders)
    assert errors[0] < 3e-5, errors  # the explicit step: about 1e-3

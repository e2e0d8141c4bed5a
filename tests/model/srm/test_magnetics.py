"""Magnetic models: inversion, co-energy torque, torque integral, the factor 1/2 of eq. 12."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from model.srm.harness import constant_speed_run
from model.srm.magnetics import LinearModel, SaturatingModel
from model.srm.params import MotorParams
from model.srm.tables import magnetics_of


@pytest.fixture(params=["saturating", "trapezoidal", "fourier"])
def any_motor(
    request: pytest.FixtureRequest,
    motor: MotorParams,
    motor_6_4: MotorParams,
    motor_fourier: MotorParams,
) -> MotorParams:
    return {"saturating": motor, "trapezoidal": motor_6_4, "fourier": motor_fourier}[request.param]


def _interior_angles(m: MotorParams) -> np.ndarray:
    """Angles over one pitch that avoid the trapezoid's corners."""
    pitch = math.radians(m.pitch)
    th = np.linspace(0.02, 0.98, 37) * pitch
    return th


def test_current_inverts_flux(any_motor: MotorParams) -> None:
    mod = magnetics_of(any_motor)
    th, i = np.meshgrid(
        _interior_angles(any_motor), np.linspace(0.0, 1.5, 31) * any_motor.current_limit
    )
    back = mod.current(th, mod.flux(th, i))
    assert np.max(np.abs(back - i)) <= 1e-9 * any_motor.current_limit


def test_coenergy_derivative_is_the_torque(any_motor: MotorParams) -> None:
    """Central difference of W'(theta, i) in theta equals the closed-form torque to 1e-6."""
    mod = magnetics_of(any_motor)
    th = _interior_angles(any_motor)
    for i in (0.2, 0.5, 1.0, 1.4):
        cur = i * any_motor.current_limit
        d = 1e-6
        num = (mod.coenergy(th + d, cur) - mod.coenergy(th - d, cur)) / (2 * d)
        exact = mod.torque(th, cur)
        scale = np.max(np.abs(exact))
        ok = np.abs(exact) > 1e-3 * scale
        rel = np.abs(num[ok] - exact[ok]) / np.abs(exact[ok])
        assert np.max(rel) < 1e-6, (i, np.max(rel))


def test_coenergy_is_the_integral_of_flux(any_motor: MotorParams) -> None:
    mod = magnetics_of(any_motor)
    for th in _interior_angles(any_motor)[::6]:
        cur = 0.8 * any_motor.current_limit
        val, _ = quad(lambda j, th=th: float(mod.flux(th, j)), 0.0, cur, epsabs=0, epsrel=1e-12)
        assert float(mod.coenergy(th, cur)) == pytest.approx(val, rel=1e-9)


def test_torque_integral_over_the_stroke_is_the_coenergy_difference(any_motor: MotorParams) -> None:
    """int_unaligned^aligned T(theta, i) dtheta = W'(aligned, i) - W'(unaligned, i)."""
    mod = magnetics_of(any_motor)
    half = mod.half_pitch
    for frac in (0.3, 1.0):
        cur = frac * any_motor.current_limit
        val, _ = quad(
            lambda th, c=cur: float(mod.torque(th, c)), 0.0, half, epsabs=0, epsrel=1e-12, limit=200
        )
        diff = float(mod.coenergy(half, cur) - mod.coenergy(0.0, cur))
        assert val == pytest.approx(diff, rel=1e-9)
        assert diff > 0.0


def test_saturating_model_matches_the_brief(motor: MotorParams) -> None:
    mod = magnetics_of(motor)
    assert isinstance(mod, SaturatingModel)
    # aligned: psi = L_sat i + K1 (1 - e^{-K2 i}), whose asymptote L_sat i + K1 passes through
    # (I_m, psi_m); unaligned: psi = L_q i
    aligned = float(mod.flux(mod.half_pitch, mod.I_m))
    assert aligned == pytest.approx(mod.psi_m - mod.K1 * math.exp(-mod.K2 * mod.I_m), rel=1e-12)
    assert mod.L_sat * mod.I_m + mod.K1 == pytest.approx(mod.psi_m, rel=1e-12)
    assert float(mod.flux(0.0, 10.0)) == pytest.approx(mod.L_q * 10.0, rel=1e-12)
    assert float(mod.incremental_inductance(mod.half_pitch, 0.0)) == pytest.approx(
        mod.L_d, rel=1e-12
    )
    # peak static torque about 3 N m at I_m (the brief), unchanged by the turns rule
    th = np.linspace(0.0, mod.half_pitch, 2001)
    assert float(np.max(mod.torque(th, mod.I_m))) == pytest.approx(3.0, rel=0.02)


def test_factor_one_half_of_eq_12(motor_6_4: MotorParams) -> None:
    """At constant current and speed the mechanical power is (1/2) i^2 (dL/dtheta) omega.

    Power balance of eq. 11 at di/dt = 0: U = R i + i (dL/dtheta) omega, so the electrical
    power after copper loss is i^2 L' omega; the stored field energy (1/2) L i^2 grows at
    (1/2) i^2 L' omega, which leaves (1/2) i^2 L' omega as mechanical power, not the
    i^2 L' omega of the paper's printed eq. 12.
    """
    mod = magnetics_of(motor_6_4)
    assert isinstance(mod, LinearModel)
    th, i, w, R = math.radians(20.0), 5.0, 100.0, motor_6_4.phase_resistance
    dL = float(mod.inductance_dtheta(th))
    assert dL == pytest.approx(0.13 / math.radians(38.0), rel=1e-12)
    u = R * i + i * dL * w
    p_field = 0.5 * i**2 * dL * w
    p_mech = u * i - R * i**2 - p_field
    assert p_mech == pytest.approx(0.5 * i**2 * dL * w, rel=1e-12)
    assert float(mod.torque(th, i)) * w == pytest.approx(p_mech, rel=1e-12)
    printed = i**2 * dL * w  # paper's eq. 12 times omega
    assert printed / p_mech == pytest.approx(2.0, rel=1e-12)


def test_factor_one_half_in_the_simulated_drive(motor_6_4: MotorParams) -> None:
    """The switching simulation's electrical balance gives the co-energy torque, not twice it.

    Linear 6/4 at 20 rad/s and 1 N m: mechanical work from the electrical side, bus - copper
    - stored field energy, equals int T dtheta of the co-energy torque (1/2) i^2 dL/dtheta,
    and the mean torque equals the reference.
    """
    speed, ref, dur = 20.0, 1.0, 0.3
    run = constant_speed_run(motor_6_4, speed, ref, dur, output_period=0.1)
    from_electrical = run.bus_energy - run.copper_energy - run.field_energy_end
    assert from_electrical == pytest.approx(run.mechanical_work, rel=1e-3)
    angle = speed * dur
    mean_from_electrical = from_electrical / angle
    assert mean_from_electrical == pytest.approx(ref, rel=0.01)  # (1/2) i^2 L' reproduces T*
    assert abs(mean_from_electrical - 2.0 * ref) > 0.5 * ref  # the printed eq. 12 would not

"""The bounded L2 projection of torque profiles onto linear interpolation."""

import numpy as np
import pytest

from planners.references import bounded_projection, hat_loads


def _interp_integral(t: np.ndarray, c: np.ndarray) -> float:
    return float(np.sum((c[:-1] + c[1:]) / 2 * np.diff(t)))


def test_linear_function_is_reproduced_exactly() -> None:
    t = np.linspace(0.0, 1.0, 11)
    tf = np.linspace(0.0, 1.0, 100001)
    f = (0.3 + 2.0 * tf)[:, None]
    c = bounded_projection(t, hat_loads(t, tf, f)[:, 0], 10.0)
    # trapezoidal loads on the fine grid: error O((dt_fine / dt)^2)
    np.testing.assert_allclose(c, 0.3 + 2.0 * t, atol=1e-8)


def test_unbounded_projection_keeps_the_impulse_of_a_kink_between_samples() -> None:
    # a ramp whose kink (t = 0.537) is not on the 0.1 s grid
    t = np.linspace(0.0, 1.0, 11)
    tf = np.union1d(np.linspace(0.0, 1.0, 20001), [0.537])
    f = np.minimum(tf / 0.537, 1.0)
    c = bounded_projection(t, hat_loads(t, tf, f[:, None])[:, 0], 10.0)
    exact = 0.537 / 2 + (1.0 - 0.537)
    assert _interp_integral(t, c) == pytest.approx(exact, rel=1e-6)
    # point sampling loses part of it
    assert abs(_interp_integral(t, np.minimum(t / 0.537, 1.0)) - exact) > 1e-3


def test_bound_holds_and_is_active_where_the_profile_saturates() -> None:
    t = np.linspace(0.0, 2.0, 41)
    tf = np.linspace(0.0, 2.0, 40001)
    f = np.clip(3.0 * np.sin(2.3 * tf), -1.0, 1.0)  # saturated plateaus with kinks
    c = bounded_projection(t, hat_loads(t, tf, f[:, None])[:, 0], 1.0)
    assert np.max(np.abs(c)) <= 1.0
    unbounded = bounded_projection(t, hat_loads(t, tf, f[:, None])[:, 0], 1e9)
    assert np.max(np.abs(unbounded)) > 1.0 + 1e-3  # the plain projection overshoots
    assert np.isclose(np.abs(c), 1.0).sum() >= 4


def test_clipping_keeps_the_impulse() -> None:
    t = np.linspace(0.0, 2.0, 41)
    tf = np.linspace(0.0, 2.0, 40001)
    f = np.clip(3.0 * np.sin(2.3 * tf), -1.0, 1.0)
    loads = hat_loads(t, tf, f[:, None])[:, 0]
    c = bounded_projection(t, loads, 1.0)
    exact = float(np.sum((f[:-1] + f[1:]) / 2 * np.diff(tf)))
    assert _interp_integral(t, c) == pytest.approx(exact, abs=1e-9)


def test_a_bound_per_sample_holds_at_every_sample_and_keeps_the_impulse() -> None:
    # a profile riding a state-dependent limit b(t) = 1 / (0.5 + t) (the power limit's
    # P / |omega_m| shape: the allowed torque falls as the motor speeds up), entered at a kink
    t = np.linspace(0.0, 2.0, 41)
    tf = np.union1d(np.linspace(0.0, 2.0, 40001), [0.537])
    f = np.minimum(4.0 * tf, 1.0 / (0.5 + tf))
    loads = hat_loads(t, tf, f[:, None])[:, 0]
    bound = 1.0 / (0.5 + t)
    unbounded = bounded_projection(t, loads, 1e9)
    assert np.max(unbounded / bound) > 1.0 + 1e-4  # the plain projection overshoots it
    c = bounded_projection(t, loads, bound)
    assert np.all(np.abs(c) <= bound * (1.0 + 1e-12))
    # the clipped impulse goes to samples with room (before the kink), so the integral stays
    exact = float(np.sum((f[:-1] + f[1:]) / 2 * np.diff(tf)))
    assert _interp_integral(t, c) == pytest.approx(exact, abs=1e-9)
    # a single value is the same as that value at every sample
    np.testing.assert_array_equal(
        bounded_projection(t, loads, 0.9), bounded_projection(t, loads, np.full(t.size, 0.9))
    )

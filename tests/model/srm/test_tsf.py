"""Torque-sharing functions sum to one; an ideal current-fed drive makes exactly the reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.srm.params import MotorParams
from model.srm.tables import drive_tables, torque_sharing_of
from model.srm.tsf import ramp


@pytest.mark.parametrize("kind", ["cubic", "linear", "sinusoidal"])
def test_ramps(kind: str) -> None:
    x = np.linspace(0.0, 1.0, 1001)
    r = ramp(x, kind)  # type: ignore[arg-type]
    assert r[0] == 0.0 and r[-1] == pytest.approx(1.0, abs=1e-15)
    assert np.all(np.diff(r) >= -1e-15)
    assert np.allclose(r + ramp(1.0 - x, kind), 1.0, atol=1e-15)  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", ["cubic", "linear", "sinusoidal"])
@pytest.mark.parametrize("which", ["default", "6/4"])
def test_shares_sum_to_one_at_every_angle(
    motor: MotorParams, motor_6_4: MotorParams, kind: str, which: str
) -> None:
    m = (motor if which == "default" else motor_6_4).with_overrides(tsf_kind=kind)
    tsf = torque_sharing_of(m)
    theta = np.linspace(0.0, 2.0 * math.pi, 200_001)
    for sign in (1.0, -1.0):
        raw = tsf.raw_shares(theta, sign)
        eff = tsf.shares(theta, sign)
        assert np.max(np.abs(raw.sum(axis=-1) - 1.0)) < 1e-12
        assert np.max(np.abs(eff.sum(axis=-1) - 1.0)) < 1e-12
        assert np.all(raw >= 0.0) and np.all(eff >= 0.0)


def test_braking_shares_are_the_mirror_image(motor: MotorParams) -> None:
    tsf = torque_sharing_of(motor)
    th = np.linspace(0.0, tsf.pitch, 5001)
    assert np.allclose(tsf.share(th, -1.0), tsf.share(tsf.pitch - th, 1.0), atol=0.0)


@pytest.mark.parametrize("which", ["default", "6/4"])
def test_ideal_current_fed_drive_makes_exactly_the_reference(
    motor: MotorParams, motor_6_4: MotorParams, which: str
) -> None:
    """Phase currents equal to the TSF references give sum_k T_k = T* at every angle.

    Below the base speed a drive that tracks its references is this ideal drive; the
    references stay under the current limit up to the standstill envelope.
    """
    m = motor if which == "default" else motor_6_4
    tsf = torque_sharing_of(m)
    theta = np.linspace(0.0, 2.0 * math.pi, 4001)
    peak = drive_tables(m).peak_phase_torque
    for tq in np.array([0.01, 0.2, 0.5, 0.9]) * peak:
        for sign in (1.0, -1.0):
            ref = sign * tq
            cur = tsf.current_references(theta, ref)
            assert np.all(cur >= 0.0)
            assert np.max(cur) <= m.current_limit
            produced = tsf.ideal_torque(theta, ref, m.current_limit)
            assert np.max(np.abs(produced - ref)) <= 1e-9 * abs(ref)


def test_reference_table_reproduces_the_torque(motor: MotorParams) -> None:
    """The kernel's interpolated reference table is within 0.1 % of the closed form."""
    tab = drive_tables(motor)
    tsf = torque_sharing_of(motor)
    n = tab.current_reference.shape[0] - 2
    th_nodes = np.linspace(0.0, tab.pitch, n + 1)
    theta = np.linspace(0.0, tab.pitch, 3001)
    for tq in (0.3, 1.0, 2.0):
        u = math.sqrt(tq / tab.torque_scale) * (tab.current_reference.shape[1] - 1)
        k = int(u)
        col = tab.current_reference[: n + 1, k] + (
            tab.current_reference[: n + 1, k + 1] - tab.current_reference[: n + 1, k]
        ) * (u - k)
        ph = tsf.phase_angles(theta)
        cur = np.interp(ph, th_nodes, col)
        produced = np.sum(tsf.model.torque(ph, cur), axis=-1)
        assert np.max(np.abs(produced - tq)) < 1e-3 * tq

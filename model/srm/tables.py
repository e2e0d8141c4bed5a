"""Lookup tables the compiled drive kernel reads (built once per motor from the closed forms).

Flux tables (current and torque from the flux-linkage state):
    grid theta_j = j tau_r / N_theta (j = 0..N_theta), psi_k = k psi_max / N_psi (k = 0..N_psi),
    flux_current[j, k] = i(theta_j, psi_k)               [A]     (safeguarded Newton inversion)
    flux_torque[j, k] = T(theta_j, i(theta_j, psi_k))    [N m]   (closed-form co-energy torque)
    with psi_max = max_theta psi(theta, 1.5 I_max); beyond it the last cell is extrapolated
    linearly. Current and torque of a state (theta, psi) are read by bilinear interpolation
    (:func:`model.srm.drive.bilinear`). Shape (N_theta + 2, N_psi + 1): every table has one
    extra, periodic angle row (row N_theta + 1 = row 1) so the kernel needs no clamp.

Freewheel tables (the chopping-mode decision, evaluated at the reference current):
    grid theta_j as above, i_k = k 1.5 I_max / N_I,
    inverse_inductance[j, k] = 1 / L_inc(theta_j, i_k)                           [1/H]
    motional_current_rate[j, k] = dpsi/dtheta(theta_j, i_k) / L_inc(theta_j, i_k)  [A/rad]
    so that a freewheeling phase (U = 0) has di/dt = -(R i + omega dpsi/dtheta) / L_inc
    = -R i inverse_inductance - omega motional_current_rate.
    Shape (N_theta + 2, N_I + 1).

Reference table (phase current reference from the motor torque reference):
    current_reference[j, k] = min(I_max, i_T(theta_j, s(theta_j) T_k)),   T_k = T_scale (k / N_u)^2,
    with s the effective motoring share of :class:`model.srm.tsf.TorqueSharing` and i_T the
    current giving a phase torque (:meth:`MagneticModel.torque_current`). The torque axis is
    uniform in u = sqrt(T / T_scale), so the low-current part, where i ~ sqrt(T), is linear in
    u. Shape (N_theta + 2, N_u + 1). Braking references are read at the mirrored angle
    tau_r - theta (every magnetic model here is symmetric about the aligned position).
    T_scale = 2 max_theta T(theta, I_max); references above it are read at T_scale, where every
    phase with a full share is at the current limit.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from model.srm.magnetics import MagneticModel, magnetic_model
from model.srm.params import MotorParams
from model.srm.tsf import TorqueSharing

FloatArray = NDArray[np.float64]

N_THETA = 720  #: angle cells per rotor pitch
N_PSI = 512  #: flux-linkage cells
N_U = 256  #: cells of u = sqrt(T / T_scale)
N_I = 256  #: current cells of the freewheel table


@dataclass(frozen=True)
class DriveTables:
    """Tables and scalars of one motor for the kernel (angles rad, SI units)."""

    flux_current: FloatArray  #: (N_THETA+2, N_PSI+1): current i(theta, psi) [A]
    flux_torque: FloatArray  #: (N_THETA+2, N_PSI+1): torque T(theta, i(theta, psi)) [N m]
    current_reference: FloatArray  #: (N_THETA+2, N_U+1): phase current reference [A]
    inverse_inductance: FloatArray  #: (N_THETA+2, N_I+1): 1/L_inc(theta, i) [1/H]
    motional_current_rate: FloatArray  #: (N_THETA+2, N_I+1): (dpsi/dtheta)/L_inc [A/rad]
    current_scale: float  #: N_I / (1.5 I_max) [1/A]
    theta_scale: float  #: N_THETA / tau_r [1/rad]
    psi_scale: float  #: N_PSI / psi_max [1/Wb]
    psi_max: float  #: [Wb]
    torque_scale: float  #: T_scale [N m]
    pitch: float  #: tau_r [rad]
    stroke: float  #: eps [rad]
    peak_phase_torque: float  #: max_theta T(theta, I_max) [N m]


@cache
def magnetics_of(motor: MotorParams) -> MagneticModel:
    """The motor's :class:`MagneticModel` (cached per parameter set)."""
    return magnetic_model(motor.magnetics, motor.rotor_poles)


@cache
def torque_sharing_of(motor: MotorParams) -> TorqueSharing:
    """The motor's :class:`TorqueSharing` (cached per parameter set)."""
    return TorqueSharing(
        magnetics_of(motor), motor.phases, motor.turn_on_angle, motor.tsf_overlap, motor.tsf_kind
    )


@cache
def drive_tables(motor: MotorParams) -> DriveTables:
    """Build (once per motor) the flux and reference tables."""
    model = magnetics_of(motor)
    tsf = torque_sharing_of(motor)
    pitch = model.pitch
    theta = np.linspace(0.0, pitch, N_THETA + 1)
    i_top = 1.5 * motor.current_limit
    psi_max = float(np.max(model.flux(theta, i_top)))
    psi = np.linspace(0.0, psi_max, N_PSI + 1)
    th2, ps2 = np.meshgrid(theta, psi, indexing="ij")
    cur = model.current(th2, ps2)
    tq = model.torque(th2, cur)

    peak = float(np.max(model.torque(theta, motor.current_limit)))
    t_scale = 2.0 * peak
    u = np.linspace(0.0, 1.0, N_U + 1)
    share = tsf.phase_share(theta, 1.0)
    tphase = share[:, None] * (t_scale * u**2)[None, :]
    th_r = np.broadcast_to(theta[:, None], tphase.shape)
    iref = model.torque_current(th_r, tphase)
    iref = np.where(share[:, None] > 0.0, np.minimum(iref, motor.current_limit), 0.0)
    icur = np.linspace(0.0, i_top, N_I + 1)
    th3, i3 = np.meshgrid(theta, icur, indexing="ij")
    linc = model.incremental_inductance(th3, i3)
    return DriveTables(
        flux_current=_pad(cur),
        flux_torque=_pad(tq),
        current_reference=_pad(iref),
        inverse_inductance=_pad(1.0 / linc),
        motional_current_rate=_pad(model.flux_dtheta(th3, i3) / linc),
        current_scale=N_I / i_top,
        theta_scale=N_THETA / pitch,
        psi_scale=N_PSI / psi_max,
        psi_max=psi_max,
        torque_scale=t_scale,
        pitch=pitch,
        stroke=pitch / motor.phases,
        peak_phase_torque=peak,
    )


def _pad(a: FloatArray) -> FloatArray:
    """Append theta row N+1 = row 1 (periodic), so a lookup at x <= N needs no clamp."""
    return np.ascontiguousarray(np.concatenate([a, a[1:2]], axis=0))

"""Torque-sharing functions (TSF): how the motor torque reference is split among phases.

For phase k at phase angle theta_k (from its unaligned position, see :mod:`model.srm.params`),
with turn-on angle theta_on, overlap theta_ov and stroke eps = 2 pi / (m N_r), the motoring
share is

    f(theta) = 0                                  theta < theta_on
             = r((theta - theta_on) / theta_ov)    theta_on <= theta < theta_on + theta_ov
             = 1                                  theta_on + theta_ov <= theta < theta_on + eps
             = 1 - r((theta - theta_on - eps) / theta_ov)
                                                  theta_on + eps <= theta < theta_off
             = 0                                  theta >= theta_off = theta_on + eps + theta_ov

with the ramp r(x), x in [0, 1]:

    linear       r(x) = x
    cubic        r(x) = 3 x^2 - 2 x^3                 (zero slope at both ends)
    sinusoidal   r(x) = (1 - cos(pi x)) / 2

Because the falling ramp of phase k and the rising ramp of phase k+1 see the same x,
r(x) + (1 - r(x)) = 1: the shares of all phases sum to one at every rotor angle.
(theta_ov = 0 is the rectangular, one-phase-at-a-time limit.) Braking (negative torque) uses
the mirror image about the aligned position, f_brake(theta) = f(tau_r - theta), i.e. the
falling-inductance half of the pitch.

Phase torque references are T_k = s_k T with the *effective* shares

    s_k = f_k a_k / sum_j f_j a_j,     a_k = 1 if g(theta_k) sign(T) > kappa max|g| else 0,

where g is the magnetic model's torque factor (T_phase = g(theta) B(i)) and kappa = 0.02.
On profiles whose dL/dtheta vanishes on flats (the trapezoid) a ramp of the TSF may reach
into a flat where that phase cannot make torque; renormalising over the phases that can
keeps sum_k s_k = 1 (so sum_k T_k = T) and the current references finite.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from model.srm.magnetic_params import MagneticParams
from model.srm.magnetics import MagneticModel, magnetic_model

FloatArray = NDArray[np.float64]
TsfKind = Literal["cubic", "linear", "sinusoidal"]

#: a phase counts as able to make torque where |g| > CAPABILITY_FRACTION * max |g|
CAPABILITY_FRACTION = 0.02


def ramp(x: ArrayLike, kind: TsfKind) -> FloatArray:
    """The rising ramp r(x) on [0, 1] (clipped outside), r(0) = 0, r(1) = 1."""
    xx = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    if kind == "linear":
        return xx
    if kind == "cubic":
        return np.asarray(3.0 * xx**2 - 2.0 * xx**3, dtype=np.float64)
    if kind == "sinusoidal":
        return np.asarray(0.5 * (1.0 - np.cos(math.pi * xx)), dtype=np.float64)
    raise ValueError(f"unknown tsf_kind {kind!r}")


def raw_share(
    theta: ArrayLike, turn_on: float, overlap: float, stroke: float, pitch: float, kind: TsfKind
) -> FloatArray:
    """Motoring share f(theta) of one phase at phase angle theta [rad] (angles in rad)."""
    th = np.mod(np.asarray(theta, dtype=np.float64), pitch)
    a = th - turn_on
    if overlap > 0.0:
        rise = ramp(a / overlap, kind)
        fall = 1.0 - ramp((a - stroke) / overlap, kind)
        out = np.where(
            a < 0.0, 0.0, np.where(a < stroke, rise, np.where(a < stroke + overlap, fall, 0.0))
        )
    else:
        out = np.where((a >= 0.0) & (a < stroke), 1.0, 0.0)
    return np.asarray(out, dtype=np.float64)


class TorqueSharing:
    """The TSF of one motor: raw and capability-renormalised shares of every phase.

    Angles in rad. ``phase_angles(theta)`` maps a rotor angle to the phase angles
    theta_k = theta - k eps, shape (..., m).
    """

    def __init__(
        self,
        model: MagneticModel,
        phases: int,
        turn_on_deg: float,
        overlap_deg: float,
        kind: TsfKind,
    ) -> None:
        self.model = model
        self.phases = int(phases)
        self.pitch = model.pitch
        self.stroke = self.pitch / self.phases
        self.turn_on = math.radians(turn_on_deg)
        self.overlap = math.radians(overlap_deg)
        self.kind: TsfKind = kind
        grid = np.linspace(0.0, self.pitch, 4097)
        self._gmax = float(np.max(np.abs(model.torque_factor(grid))))

    def phase_angles(self, theta: ArrayLike) -> FloatArray:
        """theta_k = (theta - k eps) mod tau_r, shape (..., m) [rad]."""
        th = np.asarray(theta, dtype=np.float64)[..., None]
        k = np.arange(self.phases, dtype=np.float64)
        return np.asarray(np.mod(th - k * self.stroke, self.pitch), dtype=np.float64)

    def share(self, theta_phase: ArrayLike, sign: float = 1.0) -> FloatArray:
        """Raw share f of a phase at its phase angle; braking (sign < 0) mirrored."""
        th = np.asarray(theta_phase, dtype=np.float64)
        if sign < 0:
            th = self.pitch - th
        return raw_share(th, self.turn_on, self.overlap, self.stroke, self.pitch, self.kind)

    def capable(self, theta_phase: ArrayLike, sign: float = 1.0) -> FloatArray:
        """a = 1 where the phase can make torque of sign ``sign`` at its phase angle."""
        g = self.model.torque_factor(theta_phase) * (1.0 if sign >= 0 else -1.0)
        return np.asarray(g > CAPABILITY_FRACTION * self._gmax, dtype=np.float64)

    def raw_shares(self, theta: ArrayLike, sign: float = 1.0) -> FloatArray:
        """f_k(theta) for every phase at rotor angle theta, shape (..., m); sums to one."""
        return self.share(self.phase_angles(theta), sign)

    def shares(self, theta: ArrayLike, sign: float = 1.0) -> FloatArray:
        """Effective shares s_k = f_k a_k / sum_j f_j a_j, shape (..., m); sums to one."""
        ph = self.phase_angles(theta)
        w = self.share(ph, sign) * self.capable(ph, sign)
        tot = np.sum(w, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.asarray(np.where(tot > 0.0, w / tot, 0.0), dtype=np.float64)

    def phase_share(self, theta_phase: ArrayLike, sign: float = 1.0) -> FloatArray:
        """Effective share of *one* phase as a function of its own phase angle.

        The other phases sit at theta_phase + k eps (all phases are alike), so the share is a
        function of the phase's own angle only; this is what the reference table stores.
        """
        th = np.asarray(theta_phase, dtype=np.float64)
        return np.asarray(self.shares(th, sign)[..., 0], dtype=np.float64)

    def phase_torques(self, theta: ArrayLike, torque: ArrayLike) -> FloatArray:
        """T_k = s_k(theta, sign T) T, shape (..., m) [N m]."""
        tq = np.asarray(torque, dtype=np.float64)
        th = np.asarray(theta, dtype=np.float64)
        th, tq = np.broadcast_arrays(th, tq)
        pos = self.shares(th, 1.0)
        neg = self.shares(th, -1.0)
        return np.asarray(
            np.where(tq[..., None] >= 0.0, pos, neg) * tq[..., None], dtype=np.float64
        )

    def current_references(
        self, theta: ArrayLike, torque: ArrayLike, current_limit: float | None = None
    ) -> FloatArray:
        """Ideal phase current references i*_k = i_T(theta_k, s_k T), shape (..., m) [A].

        Closed-form inversion of the magnetic model (no table), clamped to ``current_limit``.
        """
        tk = self.phase_torques(theta, torque)
        ph = self.phase_angles(np.broadcast_arrays(np.asarray(theta), np.asarray(torque))[0])
        cur = self.model.torque_current(ph, tk)
        if current_limit is not None:
            cur = np.minimum(cur, current_limit)
        return np.asarray(np.where(tk == 0.0, 0.0, cur), dtype=np.float64)

    def ideal_torque(
        self, theta: ArrayLike, torque: ArrayLike, current_limit: float | None = None
    ) -> FloatArray:
        """Torque of an ideal current-fed drive (phase currents = references) [N m].

        sum_k T(theta_k, i*_k): equal to ``torque`` wherever no reference is clamped.
        """
        ph = self.phase_angles(np.broadcast_arrays(np.asarray(theta), np.asarray(torque))[0])
        cur = self.current_references(theta, torque, current_limit)
        return np.asarray(np.sum(self.model.torque(ph, cur), axis=-1), dtype=np.float64)


def coverage_gap_deg(
    magnetics: MagneticParams,
    phases: int,
    rotor_poles: int,
    turn_on_deg: float,
    overlap_deg: float,
    kind: TsfKind,
) -> float | None:
    """A rotor angle [deg] where no phase with a nonzero share can make torque, or None."""
    model = magnetic_model(magnetics, rotor_poles)
    tsf = TorqueSharing(model, phases, turn_on_deg, overlap_deg, kind)
    theta = np.linspace(0.0, tsf.stroke, 2001)
    for sign in (1.0, -1.0):
        ph = tsf.phase_angles(theta)
        w = np.sum(tsf.share(ph, sign) * tsf.capable(ph, sign), axis=-1)
        bad = np.nonzero(w <= 0.0)[0]
        if bad.size:
            return float(np.degrees(theta[bad[0]]))
    return None

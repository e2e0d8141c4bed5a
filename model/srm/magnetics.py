"""Magnetic models of one SRM phase behind one interface (closed forms, NumPy).

All functions take the *phase angle* theta [rad, mechanical], measured from the unaligned
position (any real value: it is reduced modulo the rotor pitch tau_r = 2 pi / N_r), and a
current i >= 0 [A] or a flux linkage psi >= 0 [Wb]; arrays broadcast. They return arrays of
the broadcast shape.

Quantities (per phase):

    psi(theta, i)                      flux linkage [Wb]
    i(theta, psi)                      its inverse in i (psi is strictly increasing in i)
    W'(theta, i) = int_0^i psi dj      co-energy [J]
    W_f(theta, i) = psi i - W'         stored field energy [J]
    T(theta, i) = dW'/dtheta |_i       phase torque [N m]         (corrected eq. 12)
    L_inc = dpsi/di |_theta            incremental inductance [H]
    dpsi/dtheta |_i                    back-EMF per unit speed [V s/rad]

so that the phase voltage is U = R i + dpsi/dt = R i + L_inc di/dt + (dpsi/dtheta) omega
(eq. 11 with the flux linkage as the state), and the power balance
U i = R i^2 + dW_f/dt + T omega holds exactly.

Every model here is *separable* in torque: T(theta, i) = g(theta) B(i) with g the angle
factor and B(i) >= 0 increasing in i over the operating range, so the current for a phase
torque is i = B^{-1}(T / g(theta)).

Linear magnetics (psi = L(theta) i):
    W' = L i^2 / 2,  T = (1/2) i^2 dL/dtheta  (g = dL/dtheta, B = i^2/2),  L_inc = L.

Generic saturating model (Le-Huy), with d = |theta - tau_r/2| the angle from aligned,
S = pi / N_r, f(d) = 2 d^3/S^3 - 3 d^2/S^2 + 1, K1 = psi_m - L_sat I_m,
K2 = (L_d - L_sat)/K1:

    psi  = L_q i + f(d) [ (L_sat - L_q) i + K1 (1 - e^{-K2 i}) ]
    W'   = L_q i^2/2 + f(d) [ (L_sat - L_q) i^2/2 + K1 (i - (1 - e^{-K2 i})/K2) ]
    T    = f'(theta) [ (L_sat - L_q) i^2/2 + K1 (i - (1 - e^{-K2 i})/K2) ]
    L_inc = L_q + f(d) [ (L_sat - L_q) + K1 K2 e^{-K2 i} ]

with f'(theta) = df/dtheta = sgn(tau_r/2 - theta) 6 d (S - d) / S^3 >= 0 on the rising half.
psi is strictly increasing and concave in i, so its slope falls from L_0 = L_q + f (L_d - L_q)
at i = 0 to L_min = (1 - f) L_q + f L_sat as i -> infinity and the root lies in
[psi / L_0, psi / L_min]. Newton's method started at the left end stays left of the root and
increases monotonically to it; an iterate leaving the bracket is replaced by bisection.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from model.srm.magnetic_params import (
    FourierProfile,
    LinearMagnetics,
    MagneticParams,
    SaturatingMagnetics,
    TrapezoidalProfile,
)

FloatArray = NDArray[np.float64]

_NEWTON_MAX_ITER = 100
_REL_TOL = 1e-13


def _arr(x: ArrayLike) -> FloatArray:
    return np.asarray(x, dtype=np.float64)


class MagneticModel(ABC):
    """Interface of a phase's magnetics (see the module docstring for the formulas)."""

    def __init__(self, rotor_poles: int) -> None:
        self.rotor_poles = int(rotor_poles)
        self.pitch = 2.0 * math.pi / self.rotor_poles  #: tau_r [rad]
        self.half_pitch = 0.5 * self.pitch  #: S = pi / N_r, unaligned -> aligned [rad]

    def reduce(self, theta: ArrayLike) -> FloatArray:
        """theta modulo tau_r, in [0, tau_r) [rad]."""
        return np.asarray(np.mod(_arr(theta), self.pitch), dtype=np.float64)

    # ---- the model ---------------------------------------------------------------------------
    @abstractmethod
    def flux(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        """psi(theta, i) [Wb]."""

    @abstractmethod
    def coenergy(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        """W'(theta, i) = int_0^i psi(theta, j) dj [J]."""

    @abstractmethod
    def torque_factor(self, theta: ArrayLike) -> FloatArray:
        """g(theta) of T = g(theta) B(i) [N m / B-unit]."""

    @abstractmethod
    def torque_shape(self, i: ArrayLike) -> FloatArray:
        """B(i) of T = g(theta) B(i)."""

    @abstractmethod
    def torque_shape_inverse(self, x: ArrayLike) -> FloatArray:
        """i >= 0 with B(i) = x, for x >= 0."""

    @abstractmethod
    def incremental_inductance(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        """L_inc = dpsi/di at constant theta [H]."""

    @abstractmethod
    def flux_dtheta(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        """dpsi/dtheta at constant i [Wb/rad]; times the speed it is the motional EMF."""

    @abstractmethod
    def current(self, theta: ArrayLike, psi: ArrayLike) -> FloatArray:
        """i(theta, psi) >= 0 [A], the inverse of :meth:`flux` in i (psi < 0 gives 0)."""

    # ---- derived -----------------------------------------------------------------------------
    def torque(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        """Phase torque T = dW'/dtheta at constant i = g(theta) B(i) [N m] (eq. 12)."""
        return np.asarray(self.torque_factor(theta) * self.torque_shape(i), dtype=np.float64)

    def field_energy(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        """Stored field energy W_f = psi i - W' [J]."""
        ii = _arr(i)
        return np.asarray(self.flux(theta, ii) * ii - self.coenergy(theta, ii), dtype=np.float64)

    def torque_current(self, theta: ArrayLike, torque: ArrayLike) -> FloatArray:
        """Current that makes the phase torque ``torque`` at ``theta`` [A].

        0 where torque == 0; +inf where the phase cannot make a torque of that sign there
        (g(theta) == 0 or of the opposite sign).
        """
        g = self.torque_factor(theta)
        tq = _arr(torque)
        g, tq = np.broadcast_arrays(g, tq)
        out = np.full(g.shape, np.inf)
        zero = tq == 0.0
        ok = ~zero & (g * tq > 0.0)
        out[zero] = 0.0
        out[ok] = self.torque_shape_inverse(tq[ok] / g[ok])
        return out


class LinearModel(MagneticModel):
    """psi = L(theta) i; subclasses give L and dL/dtheta."""

    @abstractmethod
    def inductance(self, theta: ArrayLike) -> FloatArray:
        """L(theta) [H]."""

    @abstractmethod
    def inductance_dtheta(self, theta: ArrayLike) -> FloatArray:
        """dL/dtheta [H/rad]."""

    def flux(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        return np.asarray(self.inductance(theta) * _arr(i), dtype=np.float64)

    def coenergy(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        return np.asarray(0.5 * self.inductance(theta) * _arr(i) ** 2, dtype=np.float64)

    def torque_factor(self, theta: ArrayLike) -> FloatArray:
        return self.inductance_dtheta(theta)

    def torque_shape(self, i: ArrayLike) -> FloatArray:
        return np.asarray(0.5 * _arr(i) ** 2, dtype=np.float64)

    def torque_shape_inverse(self, x: ArrayLike) -> FloatArray:
        return np.asarray(np.sqrt(2.0 * np.maximum(_arr(x), 0.0)), dtype=np.float64)

    def incremental_inductance(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        return np.asarray(self.inductance(theta) + 0.0 * _arr(i), dtype=np.float64)

    def flux_dtheta(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        return np.asarray(self.inductance_dtheta(theta) * _arr(i), dtype=np.float64)

    def current(self, theta: ArrayLike, psi: ArrayLike) -> FloatArray:
        return np.asarray(np.maximum(_arr(psi), 0.0) / self.inductance(theta), dtype=np.float64)


class TrapezoidalLinear(LinearModel):
    """Trapezoidal L(theta), see :class:`model.srm.params.TrapezoidalProfile`."""

    def __init__(self, rotor_poles: int, p: TrapezoidalProfile) -> None:
        super().__init__(rotor_poles)
        self.L_u = p.unaligned_inductance
        self.L_a = p.aligned_inductance
        self.w_r = math.radians(p.rise_width)
        self.w_a = math.radians(p.aligned_width)
        self.slope = (self.L_a - self.L_u) / self.w_r  #: |dL/dtheta| on the ramps [H/rad]

    def _d(self, theta: ArrayLike) -> tuple[FloatArray, FloatArray]:
        th = self.reduce(theta)
        return np.abs(th - self.half_pitch), np.sign(self.half_pitch - th)

    def inductance(self, theta: ArrayLike) -> FloatArray:
        d, _ = self._d(theta)
        x = np.clip((d - 0.5 * self.w_a) / self.w_r, 0.0, 1.0)
        return np.asarray(self.L_a - (self.L_a - self.L_u) * x, dtype=np.float64)

    def inductance_dtheta(self, theta: ArrayLike) -> FloatArray:
        """dL/dtheta; at a corner (within 1e-12 rad) the mean of the one-sided slopes."""
        d, s = self._d(theta)
        c0, c1 = 0.5 * self.w_a, 0.5 * self.w_a + self.w_r
        on_ramp = (d > c0) & (d < c1)
        corner = (np.abs(d - c0) <= 1e-12) | (np.abs(d - c1) <= 1e-12)
        val = np.where(on_ramp, s * self.slope, np.where(corner, 0.5 * s * self.slope, 0.0))
        return np.asarray(val, dtype=np.float64)


class FourierLinear(LinearModel):
    """L(theta) = sum_k c_k cos(k N_r (theta - tau_r/2)), see :class:`FourierProfile`."""

    def __init__(self, rotor_poles: int, p: FourierProfile) -> None:
        super().__init__(rotor_poles)
        self.c = np.asarray(p.coefficients, dtype=np.float64)
        self.k = np.arange(self.c.size, dtype=np.float64)

    def _x(self, theta: ArrayLike) -> FloatArray:
        return np.asarray(self.rotor_poles * (_arr(theta) - self.half_pitch), dtype=np.float64)

    def inductance(self, theta: ArrayLike) -> FloatArray:
        x = self._x(theta)[..., None]
        return np.asarray(np.sum(self.c * np.cos(self.k * x), axis=-1), dtype=np.float64)

    def inductance_dtheta(self, theta: ArrayLike) -> FloatArray:
        x = self._x(theta)[..., None]
        return np.asarray(
            -np.sum(self.c * self.k * self.rotor_poles * np.sin(self.k * x), axis=-1),
            dtype=np.float64,
        )


def _safeguarded_newton(
    residual: Callable[[FloatArray], FloatArray],
    slope: Callable[[FloatArray], FloatArray],
    i: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
) -> FloatArray:
    """The root of an increasing residual(i) in the bracket [lo, hi] (arrays of one shape),
    elementwise: Newton steps i <- i - residual / slope from i, the bracket narrowed to the
    iterate's side of the root at each step, an iterate leaving it (or not finite) replaced by
    the bracket's midpoint; stops when every step is below _REL_TOL max(1, |i|) or its bracket
    is empty, after _NEWTON_MAX_ITER steps at most."""
    for _ in range(_NEWTON_MAX_ITER):
        r = residual(i)
        lo = np.where(r <= 0.0, i, lo)
        hi = np.where(r > 0.0, i, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            nxt = i - r / slope(i)
        bad = (nxt < lo) | (nxt > hi) | ~np.isfinite(nxt)
        nxt = np.where(bad, 0.5 * (lo + hi), nxt)
        done = (np.abs(nxt - i) <= _REL_TOL * np.maximum(1.0, np.abs(nxt))) | (hi - lo <= 0.0)
        i = nxt
        if bool(np.all(done)):
            break
    return np.asarray(i, dtype=np.float64)


def _g_exp(x: FloatArray) -> FloatArray:
    """x - (1 - e^{-x}) = x + expm1(-x) >= 0, with a series for small x (no cancellation)."""
    small = np.abs(x) < 1e-4
    xs = np.where(small, x, 0.0)
    series = xs**2 / 2.0 - xs**3 / 6.0 + xs**4 / 24.0
    return np.asarray(np.where(small, series, x + np.expm1(-x)), dtype=np.float64)


class SaturatingModel(MagneticModel):
    """The generic saturating model, see the module docstring."""

    def __init__(self, rotor_poles: int, p: SaturatingMagnetics) -> None:
        super().__init__(rotor_poles)
        self.L_q = p.unaligned_inductance
        self.L_d = p.aligned_inductance
        self.L_sat = p.saturated_inductance
        self.I_m = p.max_current
        self.psi_m = p.max_flux_linkage
        self.K1 = p.K1
        self.K2 = p.K2

    def shape(self, theta: ArrayLike) -> FloatArray:
        """f(d) in [0, 1]: 1 aligned, 0 unaligned."""
        th = self.reduce(theta)
        d = np.abs(th - self.half_pitch) / self.half_pitch
        return np.asarray(2.0 * d**3 - 3.0 * d**2 + 1.0, dtype=np.float64)

    def torque_factor(self, theta: ArrayLike) -> FloatArray:
        """df/dtheta = sgn(S - theta) 6 d (S - d) / S^3 [1/rad]."""
        th = self.reduce(theta)
        S = self.half_pitch
        d = np.abs(th - S)
        return np.asarray(np.sign(S - th) * 6.0 * d * (S - d) / S**3, dtype=np.float64)

    def _sat(self, i: FloatArray) -> FloatArray:
        """(L_sat - L_q) i + K1 (1 - e^{-K2 i}): the f-weighted part of psi."""
        return np.asarray(
            (self.L_sat - self.L_q) * i - self.K1 * np.expm1(-self.K2 * i), dtype=np.float64
        )

    def flux(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        ii = _arr(i)
        return np.asarray(self.L_q * ii + self.shape(theta) * self._sat(ii), dtype=np.float64)

    def torque_shape(self, i: ArrayLike) -> FloatArray:
        ii = _arr(i)
        return np.asarray(
            0.5 * (self.L_sat - self.L_q) * ii**2 + self.K1 * _g_exp(self.K2 * ii) / self.K2,
            dtype=np.float64,
        )

    def coenergy(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        ii = _arr(i)
        return np.asarray(
            0.5 * self.L_q * ii**2 + self.shape(theta) * self.torque_shape(ii), dtype=np.float64
        )

    def incremental_inductance(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        ii = _arr(i)
        return np.asarray(
            self.L_q
            + self.shape(theta)
            * (self.L_sat - self.L_q + self.K1 * self.K2 * np.exp(-self.K2 * ii)),
            dtype=np.float64,
        )

    def flux_dtheta(self, theta: ArrayLike, i: ArrayLike) -> FloatArray:
        return np.asarray(self.torque_factor(theta) * self._sat(_arr(i)), dtype=np.float64)

    def current(self, theta: ArrayLike, psi: ArrayLike) -> FloatArray:
        """Safeguarded Newton from psi / L_0 (monotone for the concave psi(i)), see module."""
        f = self.shape(theta)
        ps = np.maximum(_arr(psi), 0.0)
        f, ps = np.broadcast_arrays(f, ps)
        f = np.array(f, dtype=np.float64)
        ps = np.array(ps, dtype=np.float64)
        slope_inf = (1.0 - f) * self.L_q + f * self.L_sat  # dpsi/di as i -> inf (a lower bound)
        slope_0 = self.L_q + f * (self.L_d - self.L_q)  # dpsi/di at i = 0 (an upper bound)
        lo = ps / slope_0  # psi(i) <= slope_0 i, so the root is >= psi / slope_0
        hi = ps / slope_inf
        # started left of the root, Newton increases monotonically to it
        return _safeguarded_newton(
            lambda i: self.L_q * i + f * self._sat(i) - ps,
            lambda i: (
                self.L_q + f * (self.L_sat - self.L_q + self.K1 * self.K2 * np.exp(-self.K2 * i))
            ),
            lo.copy(),
            lo,
            hi,
        )

    def torque_shape_inverse(self, x: ArrayLike) -> FloatArray:
        """B^{-1}(x): Newton on B(i) = x kept in a bracket, bisection when it leaves it."""
        xx = np.maximum(_arr(x), 0.0)
        # B(i) >= K1 (i - 1/K2) - (L_q - L_sat) i^2 / 2 grows ~K1 i; bracket by doubling
        hi = np.maximum(2.0 * xx / self.K1 + 2.0 / self.K2, 1e-6)
        for _ in range(200):
            short = self.torque_shape(hi) < xx
            if not bool(np.any(short)):
                break
            hi = np.where(short, 2.0 * hi, hi)
        i = _safeguarded_newton(
            lambda i: self.torque_shape(i) - xx,
            lambda i: (self.L_sat - self.L_q) * i - self.K1 * np.expm1(-self.K2 * i),
            0.5 * hi,
            np.zeros_like(xx),
            hi,
        )
        return np.asarray(np.where(xx == 0.0, 0.0, i), dtype=np.float64)


def magnetic_model(params: MagneticParams, rotor_poles: int) -> MagneticModel:
    """The :class:`MagneticModel` for validated magnetic parameters."""
    if isinstance(params, SaturatingMagnetics):
        return SaturatingModel(rotor_poles, params)
    assert isinstance(params, LinearMagnetics)
    prof = params.profile
    if isinstance(prof, TrapezoidalProfile):
        return TrapezoidalLinear(rotor_poles, prof)
    return FourierLinear(rotor_poles, prof)

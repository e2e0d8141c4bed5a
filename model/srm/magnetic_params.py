"""Validated magnetic parameters of one SRM phase: the inductance profiles of the linear model
and the generic saturating model (the closed forms are in :mod:`model.srm.magnetics`).

Frozen pydantic v2 models with ``extra="forbid"``, NaN and infinity rejected, as every model
of :mod:`model.srm.params` (which holds the motor, :class:`model.srm.params.MotorParams`).
Angles are in degrees (mechanical), inductances in H, currents in A, flux linkages in Wb.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]

#: the configuration of every SRM parameter model
PARAMS_CONFIG = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


def _above_unaligned(v: float, info: ValidationInfo) -> float:
    """aligned_inductance > unaligned_inductance (a field validator of both models)."""
    unaligned = info.data.get("unaligned_inductance")
    if unaligned is not None and v <= unaligned:
        raise ValueError(f"aligned_inductance ({v}) must exceed unaligned_inductance ({unaligned})")
    return v


class TrapezoidalProfile(BaseModel):
    """Piecewise-linear inductance L(theta), symmetric about the aligned position.

    Over one rotor pitch tau_r (phase angle from the unaligned position), with
    w_u = tau_r - 2 w_r - w_a the width of the unaligned flat and d = |theta - tau_r/2|:

        L = L_a                                   for d <= w_a / 2
        L = L_a - (L_a - L_u) (d - w_a/2) / w_r    for w_a/2 < d < w_a/2 + w_r
        L = L_u                                   otherwise

    so dL/dtheta = +-(L_a - L_u) / w_r on the ramps and 0 on the flats.
    """

    model_config = PARAMS_CONFIG

    shape: Literal["trapezoidal"] = Field(
        default="trapezoidal", description="trapezoidal: piecewise-linear L(theta)"
    )
    unaligned_inductance: Positive = Field(description="L_u, unaligned inductance [H]")
    aligned_inductance: Positive = Field(description="L_a, aligned inductance [H]")
    rise_width: Positive = Field(description="w_r, width of each inductance ramp [deg]")
    aligned_width: NonNegative = Field(description="w_a, width of the aligned flat top [deg]")

    _aligned_above_unaligned = field_validator("aligned_inductance")(_above_unaligned)


class FourierProfile(BaseModel):
    """Inductance as a cosine series about the aligned position.

    L(theta) = sum_k c_k cos(k N_r (theta - tau_r / 2)),  k = 0 .. K,
    dL/dtheta = -sum_k k N_r c_k sin(k N_r (theta - tau_r / 2)).

    With two terms, c_0 = (L_a + L_u)/2 and c_1 = (L_a - L_u)/2 give L_a aligned and L_u
    unaligned. L must stay positive at every angle.
    """

    model_config = PARAMS_CONFIG

    shape: Literal["fourier"] = Field(
        default="fourier", description="fourier: L(theta) as a cosine series"
    )
    coefficients: tuple[Finite, ...] = Field(
        description="c_0, c_1, ... of L(theta) = sum c_k cos(k N_r (theta - tau_r/2)) [H]"
    )

    @field_validator("coefficients")
    @classmethod
    def _positive_profile(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if len(v) < 2:
            raise ValueError("coefficients needs at least c_0 and c_1")
        if v[0] <= 0.0:
            raise ValueError("coefficients: c_0 (the mean inductance) must be positive")
        # L on a fine grid of the electrical angle x = N_r (theta - tau_r/2) in [0, pi]
        n = 2048
        low = min(
            sum(c * math.cos(k * math.pi * j / n) for k, c in enumerate(v)) for j in range(n + 1)
        )
        if low <= 0.0:
            raise ValueError(f"coefficients give a non-positive inductance (min {low:.3g} H)")
        if all(c == 0.0 for c in v[1:]):
            raise ValueError("coefficients: the profile must vary with angle (c_1.. all zero)")
        return v


class LinearMagnetics(BaseModel):
    """Linear magnetics psi = L(theta) i, with a trapezoidal or Fourier L(theta)."""

    model_config = PARAMS_CONFIG

    kind: Literal["linear"] = Field(
        default="linear", description="linear: psi = L(theta) i, no saturation"
    )
    profile: Annotated[TrapezoidalProfile | FourierProfile, Field(discriminator="shape")] = Field(
        description="inductance profile L(theta) of one phase"
    )


class SaturatingMagnetics(BaseModel):
    """The generic saturating SRM model (Le-Huy), see :mod:`model.srm.magnetics`.

    With d the angle from the aligned position, S = pi / N_r, f(d) = 2 d^3/S^3 - 3 d^2/S^2 + 1,
    K1 = psi_m - L_sat I_m, K2 = (L_d - L_sat) / K1:

        psi(theta, i) = L_q i + f(d) [ (L_sat - L_q) i + K1 (1 - exp(-K2 i)) ].
    """

    model_config = PARAMS_CONFIG

    kind: Literal["saturating"] = Field(
        default="saturating", description="saturating: the generic saturating model (Le-Huy)"
    )
    unaligned_inductance: Positive = Field(description="L_q, unaligned inductance [H]")
    aligned_inductance: Positive = Field(description="L_d, aligned unsaturated inductance [H]")
    saturated_inductance: Positive = Field(description="L_sat, aligned saturated inductance [H]")
    max_current: Positive = Field(description="I_m, current of the reference point [A]")
    max_flux_linkage: Positive = Field(description="psi_m, aligned flux linkage at I_m [Wb]")

    _aligned_above_unaligned = field_validator("aligned_inductance")(_above_unaligned)

    @field_validator("saturated_inductance")
    @classmethod
    def _lsat_below_ld(cls, v: float, info: ValidationInfo) -> float:
        ld = info.data.get("aligned_inductance")
        if ld is not None and v >= ld:
            raise ValueError(f"saturated_inductance ({v}) must be below aligned_inductance ({ld})")
        return v

    @field_validator("max_flux_linkage")
    @classmethod
    def _k1_positive(cls, v: float, info: ValidationInfo) -> float:
        lsat = info.data.get("saturated_inductance")
        im = info.data.get("max_current")
        ld = info.data.get("aligned_inductance")
        if lsat is not None and im is not None:
            if v <= lsat * im:
                raise ValueError(
                    f"max_flux_linkage ({v}) must exceed saturated_inductance * max_current "
                    f"({lsat * im}) so that K1 = psi_m - L_sat I_m > 0"
                )
            if ld is not None and v >= ld * im:
                raise ValueError(
                    f"max_flux_linkage ({v}) must be below aligned_inductance * max_current "
                    f"({ld * im}): the aligned curve psi(i) lies under its initial tangent"
                )
        return v

    @property
    def K1(self) -> float:
        """K1 = psi_m - L_sat I_m [Wb]."""
        return self.max_flux_linkage - self.saturated_inductance * self.max_current

    @property
    def K2(self) -> float:
        """K2 = (L_d - L_sat) / K1 [1/A]."""
        return (self.aligned_inductance - self.saturated_inductance) / self.K1


MagneticParams = Annotated[LinearMagnetics | SaturatingMagnetics, Field(discriminator="kind")]

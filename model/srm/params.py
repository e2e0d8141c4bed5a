"""Validated parameters of one switched reluctance motor (SRM) and its drive.

Every model is a frozen pydantic v2 model with ``extra="forbid"``; NaN and infinity are
rejected; a :class:`pydantic.ValidationError` names the offending field in its ``loc``
(cross-field checks are field validators, so their ``loc`` is the later field involved and
their message names every field that takes part).

Angle convention (used everywhere in :mod:`model.srm`): each phase has its own *phase angle*
theta_k, a mechanical angle in [0, tau_r) with tau_r = 2 pi / N_r the rotor pole pitch,
measured from the phase's **unaligned** position, so that the phase is aligned at
theta_k = tau_r / 2. Its inductance rises on (0, tau_r / 2) (motoring with positive speed)
and falls on (tau_r / 2, tau_r). Phase k (k = 0 .. m-1, in the excitation order for positive
rotation) has theta_k = theta - k eps (mod tau_r), with theta the rotor angle and
eps = 2 pi / (m N_r) the stroke angle. User-facing angles are in **degrees** (mechanical).

Torque sharing (see :mod:`model.srm.tsf`): phase k's motoring share rises from 0 at
``turn_on_angle`` over ``tsf_overlap`` degrees, stays 1 up to turn_on + eps, then falls to 0 at
``turn_off_angle`` = turn_on + eps + overlap. That identity is what makes the shares of all
phases sum to one, so ``turn_off_angle`` may be omitted (it is then derived) and, when given,
must satisfy it. Braking uses the window mirrored about the aligned position.

The rotor inertia is **not** a motor field: it is the robot's ``rotor_inertia``
(:class:`model.params.RobotParams`), already reflected into the robot's lumped inertia (eq. 6).
"""

from __future__ import annotations

import json
import math
from functools import cache
from importlib import resources
from typing import Any, Literal

from pydantic import BaseModel, Field, ValidationInfo, field_validator

from model.srm.magnetic_params import (
    PARAMS_CONFIG,
    LinearMagnetics,
    MagneticParams,
    NonNegative,
    Positive,
    SaturatingMagnetics,
    TrapezoidalProfile,
)
from model.srm.tsf import coverage_gap_deg

#: Tolerance [deg] of the identity turn_off = turn_on + stroke + overlap.
ANGLE_TOLERANCE_DEG = 1e-6


class MotorParams(BaseModel):
    """One SRM with its asymmetric half-bridge drive and torque-sharing current control.

    Derived (properties): ``stroke`` eps = 360 / (m N_r) [deg], ``pitch`` tau_r = 360 / N_r
    [deg], ``turn_off`` = turn_on + eps + overlap [deg].
    """

    model_config = PARAMS_CONFIG

    phases: int = Field(ge=2, le=12, description="m, number of phases [-]")
    stator_poles: int = Field(ge=4, le=96, description="N_s, stator poles [-]")
    rotor_poles: int = Field(ge=2, le=96, description="N_r, rotor poles [-]")
    phase_resistance: Positive = Field(description="R, resistance of one phase winding [ohm]")
    magnetics: MagneticParams = Field(description="magnetic model of one phase")
    bus_voltage: Positive = Field(description="V_dc, DC bus voltage of the half-bridges [V]")
    current_limit: Positive = Field(description="I_max, clamp of every phase reference [A]")
    hysteresis_band: Positive = Field(
        description="b, half-width of the hysteresis band: i is held in [i_ref - b, i_ref + b] [A]"
    )
    tsf_kind: Literal["cubic", "linear", "sinusoidal"] = Field(
        default="cubic", description="shape of the torque-sharing ramps"
    )
    tsf_overlap: NonNegative = Field(
        description="theta_ov, angle over which two phases share the torque [deg]"
    )
    turn_on_angle: NonNegative = Field(
        description="theta_on, phase angle where the phase's share starts rising [deg]"
    )
    turn_off_angle: float | None = Field(
        default=None,
        allow_inf_nan=False,
        validate_default=True,
        description="theta_off = theta_on + stroke + overlap, where the share is back to 0 [deg]",
    )
    chopping: Literal["soft", "hard"] = Field(
        default="soft",
        description="soft: +V_dc / 0 (0 / -V_dc when generating); hard: +V_dc / -V_dc",
    )
    friction: NonNegative = Field(
        default=0.0, description="B_m, viscous friction of the motor shaft [N m s/rad]"
    )

    @field_validator("stator_poles")
    @classmethod
    def _stator(cls, v: int, info: ValidationInfo) -> int:
        m = info.data.get("phases")
        if m is not None and v % (2 * m) != 0:
            raise ValueError(f"stator_poles ({v}) must be a multiple of 2 * phases ({2 * m})")
        return v

    @field_validator("rotor_poles")
    @classmethod
    def _geometry(cls, v: int, info: ValidationInfo) -> int:
        ns = info.data.get("stator_poles")
        m = info.data.get("phases")
        if ns is None or m is None:
            return v  # stator_poles or phases failed (and is named) already
        if v == ns:
            raise ValueError("rotor_poles must differ from stator_poles")
        if ns // math.gcd(ns, v) != m:
            raise ValueError(
                f"rotor_poles ({v}) with stator_poles ({ns}) does not give {m} phases: "
                f"stator_poles / gcd(stator_poles, rotor_poles) must equal phases"
            )
        return v

    @field_validator("magnetics")
    @classmethod
    def _profile_fits_pitch(cls, v: Any, info: ValidationInfo) -> Any:
        nr = info.data.get("rotor_poles")
        if nr is None:
            return v
        if isinstance(v, LinearMagnetics) and isinstance(v.profile, TrapezoidalProfile):
            pitch = 360.0 / nr
            used = 2.0 * v.profile.rise_width + v.profile.aligned_width
            if used > pitch + 1e-12:
                raise ValueError(
                    f"magnetics.profile: 2 * rise_width + aligned_width ({used} deg) exceeds "
                    f"the rotor pitch 360 / rotor_poles ({pitch} deg)"
                )
        return v

    @field_validator("current_limit")
    @classmethod
    def _torque_monotone(cls, v: float, info: ValidationInfo) -> float:
        mag = info.data.get("magnetics")
        if isinstance(mag, SaturatingMagnetics):
            # T = g(theta) B(i) with B'(i) = (L_sat - L_q) i + K1 (1 - exp(-K2 i)); B' is concave
            # with B'(0) = 0, so B' > 0 at 1.5 I_max means the torque grows with current on
            # the whole range [0, 1.5 I_max] the drive can reach.
            i = 1.5 * v
            slope = (mag.saturated_inductance - mag.unaligned_inductance) * i + mag.K1 * (
                1.0 - math.exp(-mag.K2 * i)
            )
            if slope <= 0.0:
                raise ValueError(
                    f"current_limit ({v} A): at 1.5 * current_limit the phase torque of this "
                    "saturating model no longer grows with current"
                )
        return v

    @field_validator("hysteresis_band")
    @classmethod
    def _band_small(cls, v: float, info: ValidationInfo) -> float:
        ilim = info.data.get("current_limit")
        if ilim is not None and v > 0.25 * ilim:
            raise ValueError(f"hysteresis_band ({v} A) must be at most current_limit / 4")
        return v

    @field_validator("tsf_overlap")
    @classmethod
    def _overlap_within_stroke(cls, v: float, info: ValidationInfo) -> float:
        m, nr = info.data.get("phases"), info.data.get("rotor_poles")
        if m is not None and nr is not None and "stator_poles" in info.data:
            stroke = 360.0 / (m * nr)
            if v > stroke + 1e-12:
                raise ValueError(f"tsf_overlap ({v} deg) must not exceed the stroke ({stroke} deg)")
        return v

    @field_validator("turn_off_angle")
    @classmethod
    def _commutation(cls, v: float | None, info: ValidationInfo) -> float:
        m, nr = info.data.get("phases"), info.data.get("rotor_poles")
        on, ov = info.data.get("turn_on_angle"), info.data.get("tsf_overlap")
        if m is None or nr is None or on is None or ov is None or "stator_poles" not in info.data:
            return float("nan") if v is None else v  # an earlier field already failed
        stroke = 360.0 / (m * nr)
        off = on + stroke + ov
        if v is not None and abs(v - off) > ANGLE_TOLERANCE_DEG:
            raise ValueError(
                f"turn_off_angle ({v} deg) must equal turn_on_angle + stroke + tsf_overlap "
                f"= {on} + {stroke:.6g} + {ov} = {off:.6g} deg for the torque-sharing "
                "functions to sum to one (omit it to derive it)"
            )
        half = 180.0 / nr
        if off > half + 1e-9:
            raise ValueError(
                f"turn_off_angle ({off:.6g} deg = turn_on_angle + stroke + tsf_overlap) must not "
                f"pass the aligned position ({half:.6g} deg): the motoring window lies in the "
                "rising-inductance half of the pitch"
            )
        mag = info.data.get("magnetics")
        if mag is not None:
            # every rotor angle needs a phase with a nonzero share that can make torque there
            gap = coverage_gap_deg(mag, m, nr, on, ov, info.data.get("tsf_kind", "cubic"))
            if gap is not None:
                raise ValueError(
                    f"turn_off_angle/turn_on_angle: at rotor angle {gap:.3f} deg no phase with a "
                    "nonzero torque share can produce torque (move turn_on_angle or tsf_overlap)"
                )
        return float(off)

    # ---- derived ---------------------------------------------------------------------------
    @property
    def stroke(self) -> float:
        """eps = 360 / (m N_r) [deg], the angle between successive phases."""
        return 360.0 / (self.phases * self.rotor_poles)

    @property
    def pitch(self) -> float:
        """tau_r = 360 / N_r [deg], the rotor pole pitch (one electrical period)."""
        return 360.0 / self.rotor_poles

    @property
    def turn_off(self) -> float:
        """theta_off [deg] (always set after validation)."""
        assert self.turn_off_angle is not None
        return self.turn_off_angle

    def with_overrides(self, **overrides: Any) -> MotorParams:
        """A validated copy with some fields replaced (``None`` values are ignored).

        ``turn_off_angle`` is re-derived unless it is itself overridden.
        """
        data = self.model_dump()
        data["turn_off_angle"] = None
        data.update({k: v for k, v in overrides.items() if v is not None})
        return MotorParams.model_validate(data)


@cache
def _profile_data(filename: str) -> dict[str, Any]:
    text = resources.files("model").joinpath(f"data/{filename}").read_text("utf-8")
    data: dict[str, Any] = json.loads(text)
    return data


def load_motor_profile(filename: str) -> MotorParams:
    """The ``"motor"`` entry of ``model/data/<filename>`` as validated :class:`MotorParams`."""
    return MotorParams.model_validate(_profile_data(filename)["motor"])


def default_motor() -> MotorParams:
    """4-phase 8/6 SRM on 48 V (``model/data/default_motor.json``, provenance in that file)."""
    return load_motor_profile("default_motor.json")


def motor_6_4_linear() -> MotorParams:
    """The published linear 6/4 test case (``model/data/srm_6_4_linear.json``)."""
    return load_motor_profile("srm_6_4_linear.json")

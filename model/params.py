"""Robot parameters (SI units) and the lumped quantities of eq. (6), (8) and corrected (10).

Field names are the ones the HTTP API exposes. Every field is validated on construction;
an invalid value raises :class:`pydantic.ValidationError` whose ``loc`` is the field name.

Symbols (paper -> field):
    m1 -> platform_mass [kg]            m_k  -> wheel_mass [kg]
    r  -> wheel_radius [m]              l    -> half_track [m]
    a  -> com_offset [m]                J1   -> platform_inertia [kg m^2]
    J_kz -> wheel_inertia_yaw [kg m^2]  J_ky -> wheel_inertia_spin [kg m^2]
    n  -> gear_ratio [-]                J_ry -> rotor_inertia [kg m^2]
    eta -> gear_efficiency [-]

Dissipation (the paper's Rayleigh term T_e of eq. 1), both zero by default:
    viscous_friction  b [N m s/rad]: torque -b * theta_dot on each wheel axle;
    rolling_resistance C_rr [-]: a force C_rr * m_total * g opposing the motion, shared
        equally by the two driven wheels, each half acting against its own wheel speed
        through a smooth sign tanh(r theta_dot / v_s), with v_s = rolling_smoothing_speed.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from model.lumped import Coefficients, coefficients, reduced_spin_inertia

GRAVITY = 9.80665  # m/s^2, standard gravity

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]

#: Order of the parameter vector ``p`` used by the CasADi expressions (see ``model.dynamics``).
PARAM_ORDER: tuple[str, ...] = (
    "platform_mass",
    "wheel_mass",
    "wheel_radius",
    "half_track",
    "com_offset",
    "platform_inertia",
    "wheel_inertia_yaw",
    "wheel_inertia_spin",
    "gear_ratio",
    "rotor_inertia",
    "gear_efficiency",
    "viscous_friction",
    "rolling_resistance",
    "rolling_smoothing_speed",
)


class RobotParams(BaseModel):
    """Physical parameters of the differential-drive robot, SI units.

    Derived quantities (properties):
        J_y = J_ky + n^2 J_ry                                   (6)
        m   = m1 + 2 m_k + 2 J_y / r^2                          (8)
        J   = J1 + 2 J_kz + (m - m1) l^2 + m1 a^2               (8)
        a45 = m1 a / m,  m4 = 1 / (m r),
        a54 = -m1 a / J, m5 = l / (J r)                         (10, corrected)
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    platform_mass: Positive = Field(description="m1, platform mass without the driven wheels [kg]")
    wheel_mass: Positive = Field(description="m_k, mass of one driven wheel [kg]")
    wheel_radius: Positive = Field(description="r, driven wheel radius [m]")
    half_track: Positive = Field(description="l, half the distance between the driven wheels [m]")
    com_offset: float = Field(
        allow_inf_nan=False,
        ge=-10.0,
        le=10.0,
        description="a, distance from the axle midpoint Q forward to the platform CoM [m]",
    )
    platform_inertia: NonNegative = Field(
        description="J1, platform yaw inertia about its own centre of mass [kg m^2]"
    )
    wheel_inertia_yaw: NonNegative = Field(
        description="J_kz, one wheel's inertia about a vertical diameter [kg m^2]"
    )
    wheel_inertia_spin: NonNegative = Field(
        description="J_ky, one wheel's inertia about its axle [kg m^2]"
    )
    gear_ratio: Positive = Field(description="n, motor speed / wheel speed [-]")
    rotor_inertia: NonNegative = Field(
        description="J_ry, one motor rotor's inertia about its axis [kg m^2]"
    )
    gear_efficiency: float = Field(
        default=1.0,
        gt=0.0,
        le=1.0,
        allow_inf_nan=False,
        description="eta, wheel torque = eta * n * motor torque [-], in (0, 1]",
    )
    viscous_friction: NonNegative = Field(
        default=0.0, description="b, viscous friction on each wheel axle [N m s/rad]"
    )
    rolling_resistance: NonNegative = Field(
        default=0.0, description="C_rr, rolling resistance coefficient of the whole robot [-]"
    )
    rolling_smoothing_speed: Positive = Field(
        default=0.01,
        description="v_s, speed scale of the smooth sign tanh(v / v_s) in rolling resistance [m/s]",
    )

    # ---- eq. (6), (8), (10): formulas live in model.lumped ------------------------------
    @property
    def coefficients(self) -> Coefficients:
        """m, J, a45, m4, a54, m5 of eq. (8) and corrected (10), see :mod:`model.lumped`."""
        return coefficients(
            self.platform_mass,
            self.wheel_mass,
            self.wheel_radius,
            self.half_track,
            self.com_offset,
            self.platform_inertia,
            self.wheel_inertia_yaw,
            self.wheel_inertia_spin,
            self.gear_ratio,
            self.rotor_inertia,
        )

    @property
    def J_y(self) -> float:
        """Reduced spin inertia of one wheel with its rotor, J_ky + n^2 J_ry [kg m^2] (6)."""
        return float(
            reduced_spin_inertia(self.wheel_inertia_spin, self.gear_ratio, self.rotor_inertia)
        )

    @property
    def m(self) -> float:
        """Lumped translational mass m1 + 2 m_k + 2 J_y / r^2 [kg] (8)."""
        return float(self.coefficients.m)

    @property
    def J(self) -> float:
        """Lumped yaw inertia J1 + 2 J_kz + (m - m1) l^2 + m1 a^2 [kg m^2] (8)."""
        return float(self.coefficients.J)

    @property
    def a45(self) -> float:
        """m1 a / m [m] (10)."""
        return float(self.coefficients.a45)

    @property
    def m4(self) -> float:
        """1 / (m r) [1/(kg m)] (10)."""
        return float(self.coefficients.m4)

    @property
    def a54(self) -> float:
        """-m1 a / J [1/m] (10)."""
        return float(self.coefficients.a54)

    @property
    def m5(self) -> float:
        """l / (J r) [1/(kg m^2)] (10, corrected from the printed 1/(J r))."""
        return float(self.coefficients.m5)

    @property
    def total_mass(self) -> float:
        """Physical mass m1 + 2 m_k [kg] (weight for rolling resistance)."""
        return self.platform_mass + 2.0 * self.wheel_mass

    def vector(self) -> np.ndarray:
        """Parameter vector in :data:`PARAM_ORDER`, shape (len(PARAM_ORDER),)."""
        return np.array([float(getattr(self, k)) for k in PARAM_ORDER], dtype=float)

    def with_overrides(self, **overrides: Any) -> RobotParams:
        """A validated copy with some fields replaced (``None`` values are ignored)."""
        data = self.model_dump()
        data.update({k: v for k, v in overrides.items() if v is not None})
        return RobotParams.model_validate(data)


@cache
def _default_robot_data() -> dict[str, Any]:
    text = resources.files("model").joinpath("data/default_robot.json").read_text("utf-8")
    data: dict[str, Any] = json.loads(text)
    return data


def default_robot() -> RobotParams:
    """The default ~55 kg indoor AMR profile of ``model/data/default_robot.json``."""
    return RobotParams.model_validate(_default_robot_data()["robot"])

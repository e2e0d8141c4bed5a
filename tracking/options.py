"""Validated options of the tracking controller and of the simulated plant (SI units).

Field names are the ones an HTTP API would expose (``controller`` and ``plant`` objects of a
track request); every value is checked on construction and an invalid one raises
:class:`pydantic.ValidationError` whose ``loc`` is the field name.
"""

from __future__ import annotations

from typing import Annotated, Literal, Self

from pydantic import BaseModel, ConfigDict, Field, model_validator

from model.params import RobotParams

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Scale = Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)]
#: an error bound of Bryson's rule (:class:`Weights`) in its state's unit
ErrorBound = Annotated[float, Field(ge=1e-5, le=10.0, allow_inf_nan=False)]


class Weights(BaseModel):
    """LQR weights written as Bryson's rule: the error each state may reach for the cost of
    the control that may be spent on it.

    The stage cost of the error e = (e_a, e_c, e_psi, e_V, e_omega, z_a, z_c) and the feedback
    torque u (motor side, left and right) is

        l(e, u) = sum_i (e_i / e_i,max)^2 + sum_j (u_j / (u_share T_max))^2,

    i.e. Q = diag(1 / e_max^2) (in the path frame: along-track e_a and cross-track e_c) and
    R = I / (u_share T_max)^2. The terminal weight adds ``terminal_scale`` x Q on the position
    errors at the end of the plan.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    along_track: ErrorBound = Field(default=0.01, description="e_a,max [m]")
    cross_track: ErrorBound = Field(default=0.006, description="e_c,max [m]")
    heading: ErrorBound = Field(default=0.01, description="e_psi,max [rad]")
    speed: ErrorBound = Field(default=0.1, description="e_V,max [m/s]")
    yaw_rate: ErrorBound = Field(default=0.1, description="e_omega,max [rad/s]")
    along_track_integral: ErrorBound = Field(
        default=0.01, description="z_a,max, integral of e_a [m s]"
    )
    cross_track_integral: ErrorBound = Field(
        default=0.01, description="z_c,max, integral of e_c [m s]"
    )
    torque_share: Annotated[float, Field(ge=1e-3, le=10.0, allow_inf_nan=False)] = Field(
        default=0.5, description="u_share: feedback torque budget as a share of T_max [-]"
    )
    terminal_scale: Annotated[float, Field(ge=0.0, le=1e3, allow_inf_nan=False)] = Field(
        default=10.0, description="terminal weight on the position errors, x Q [-]"
    )


class ControllerSettings(BaseModel):
    """The controller options a service client sets (:class:`ControllerOptions` has them
    all, with their law)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    rate: Annotated[float, Field(ge=10.0, le=1000.0, allow_inf_nan=False)] = Field(
        default=100.0, description="controller rate f_c [Hz]"
    )
    integral: bool = Field(default=True, description="integral action on e_a and e_c")
    anti_windup: Literal["conditional", "back_calculation", "none"] = "conditional"
    governor: bool = Field(
        default=True, description="re-time the reference; false: time-indexed (tau = t)"
    )
    adapt: bool = Field(default=True, description="estimate the plant's torque gain online")
    steering_priority: bool = True


class ControllerOptions(ControllerSettings):
    """Options of :class:`tracking.controller.TrackingController` and of :func:`tracking.gains`.

    Law (see :mod:`tracking.controller` and ``docs/tracking.md``):

    - rate: controller sampling rate f_c [Hz]; the feedback is held (zero-order hold) over
      each period h = 1 / f_c, the feed-forward reaches the torque loop as the plan's linear
      interpolation, re-timed.
    - weights: the LQR weights (:class:`Weights`).
    - integral: integral action on the along-track (against the schedule) and cross-track
      errors, states z_a, z_c.
    - anti_windup: ``conditional`` freezes the integrators in a period whose command
      saturates; ``back_calculation`` bleeds them at rate k_aw = ``back_calculation_gain``
      towards the saturated command; ``none`` lets them wind up (for comparisons).
    - reset_on_hold: clear z_a when the reference reaches the goal: the integral has been
      compensating kinetic friction, which vanishes at rest.
    - steering_priority: when the command exceeds the limit, the differential (steering) part
      is kept first, the common (speed) part clipped, except for a reserve of
      ``saturation_reserve`` x T_max for the speed loop's own correction.

    Time governor (``governor``; off: tau = t, the reference is time-indexed):

    - governor_gain k_g [1/s], governor_length L [m], governor_max_rate [-],
      governor_speed_band (v_lo, v_hi) [m/s]: the path parameter's rate law (generalised
      projection of the robot on the path with the metric |dp|^2 + L^2 dpsi^2).
    - schedule_error_cap [m], schedule_lead [s]: the along-track error against the schedule
      tau_s is bounded by the cap, tau_s stays within the lead of tau.
    - adapt: estimate the plant's torque gain and gyroscopic coefficients online
      (:mod:`tracking.estimator`, forgetting time ``estimator_forget_time`` [s]) and use them
      in the feed-forward and the speed scale.
    - governor_margin_gain g_m [-], governor_reserve r [-], governor_lookahead H [s],
      governor_scale_time T_s [s], governor_scale_rate [1/s]: the speed scale sigma (torque
      headroom, look-ahead, lag and rate bound).
    """

    weights: Weights = Field(default_factory=Weights)
    back_calculation_gain: Annotated[float, Field(ge=0.0, le=1e3, allow_inf_nan=False)] = Field(
        default=20.0, description="k_aw of back-calculation [1/s]"
    )
    reset_on_hold: bool = True
    saturation_reserve: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] = Field(
        default=0.3, description="share of T_max kept for the speed loop's correction [-]"
    )
    governor_gain: Annotated[float, Field(ge=0.0, le=1000.0, allow_inf_nan=False)] = Field(
        default=3.0, description="k_g [1/s]"
    )
    governor_length: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] = Field(
        default=0.25, description="L: length that weighs heading against position [m]"
    )
    governor_max_rate: Annotated[float, Field(ge=1.0, le=5.0, allow_inf_nan=False)] = Field(
        default=1.5, description="largest d tau / dt [-]"
    )
    governor_speed_band: tuple[Positive, Positive] = Field(
        default=(0.05, 0.15), description="(v_lo, v_hi) [m/s]"
    )
    schedule_error_cap: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] = Field(
        default=0.01, description="bound on the along-track error against the schedule [m]"
    )
    schedule_lead: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)] = Field(
        default=1.0, description="largest |tau_s - tau| [s]"
    )
    estimator_forget_time: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False)] = Field(
        default=3.0, description="T_forget of the estimator [s]"
    )
    governor_margin_gain: Annotated[float, Field(ge=0.0, le=5.0, allow_inf_nan=False)] = Field(
        default=1.0, description="g_m: feedback torque share per unit of model error [-]"
    )
    governor_reserve: Annotated[float, Field(ge=0.0, le=0.5, allow_inf_nan=False)] = Field(
        default=0.01,
        description="r: share of T_max the speed scale keeps for the feedback whenever the "
        "plant is seen to differ from the model [-]",
    )
    governor_lookahead: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)] = Field(
        default=1.0, description="H: look-ahead of the speed-scale target, plan time [s]"
    )
    governor_scale_time: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] = Field(
        default=0.2, description="T_s: time constant of the speed scale [s]"
    )
    governor_scale_rate: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] = Field(
        default=0.5, description="largest |d sigma / dt| [1/s]"
    )

    @model_validator(mode="after")
    def _band(self) -> Self:
        lo, hi = self.governor_speed_band
        if not lo < hi:
            raise ValueError("governor_speed_band must be (v_lo, v_hi) with v_lo < v_hi")
        return self


class PlantPerturbation(BaseModel):
    """How the simulated robot differs from the planning model (identity by default).

    Applied to the planning robot's parameters: m1 <- platform_mass_scale m1,
    J1 <- platform_inertia_scale J1, r <- wheel_radius_scale r, l <- half_track_scale l,
    a <- a + com_offset_shift, C_rr <- rolling_resistance (absolute, replaces the model's),
    v_s <- rolling_smoothing_speed when given, b <- viscous_friction when given.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    platform_mass_scale: Scale = Field(default=1.0, description="m1 factor [-]")
    platform_inertia_scale: Scale = Field(default=1.0, description="J1 factor [-]")
    wheel_radius_scale: Annotated[float, Field(ge=0.5, le=2.0, allow_inf_nan=False)] = Field(
        default=1.0, description="r factor [-]"
    )
    half_track_scale: Annotated[float, Field(ge=0.5, le=2.0, allow_inf_nan=False)] = Field(
        default=1.0, description="l factor [-]"
    )
    com_offset_shift: Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False)] = Field(
        default=0.0, description="added to a [m]"
    )
    rolling_resistance: Annotated[float | None, Field(ge=0.0, le=0.5, allow_inf_nan=False)] = Field(
        default=None, description="C_rr of the plant [-]; default: the planning model's"
    )
    rolling_smoothing_speed: Annotated[
        float | None, Field(ge=1e-3, le=1.0, allow_inf_nan=False)
    ] = Field(default=None, description="v_s of the plant [m/s]; default: the planning model's")
    viscous_friction: Annotated[float | None, Field(ge=0.0, le=100.0, allow_inf_nan=False)] = Field(
        default=None, description="b of the plant [N m s/rad]; default: the planning model's"
    )

    def apply(self, robot: RobotParams) -> RobotParams:
        """The plant's parameters: ``robot`` with this perturbation applied (validated)."""
        return robot.with_overrides(
            platform_mass=robot.platform_mass * self.platform_mass_scale,
            platform_inertia=robot.platform_inertia * self.platform_inertia_scale,
            wheel_radius=robot.wheel_radius * self.wheel_radius_scale,
            half_track=robot.half_track * self.half_track_scale,
            com_offset=robot.com_offset + self.com_offset_shift,
            rolling_resistance=self.rolling_resistance,
            rolling_smoothing_speed=self.rolling_smoothing_speed,
            viscous_friction=self.viscous_friction,
        )


class SimulationSettings(BaseModel):
    """The closed-loop simulation options a service client sets (:class:`SimulationOptions`
    has them all)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    plant_step: Annotated[float, Field(ge=1e-4, le=0.01, allow_inf_nan=False)] = Field(
        default=1e-3, description="RK4 step [s]"
    )
    settle_time: Annotated[float, Field(ge=0.0, le=30.0, allow_inf_nan=False)] = Field(
        default=2.0,
        description="run past the (re-timed) end of the plan; the final error is then [s]",
    )
    position_noise: Annotated[float, Field(ge=0.0, le=0.1, allow_inf_nan=False)] = Field(
        default=0.0, description="std on x, y [m]"
    )
    measurement_delay: Annotated[float, Field(ge=0.0, le=0.2, allow_inf_nan=False)] = Field(
        default=0.0, description="[s]"
    )
    seed: Annotated[int, Field(ge=0, le=2**31 - 1)] = Field(
        default=0, description="noise generator seed"
    )
    torque_loop: Literal["ideal", "srm"] = Field(
        default="ideal",
        description="ideal: the motors deliver the saturated command; srm: the switching-level "
        "SRM drives (the plan_request's motor, else the default motor; 2 us step) are "
        "co-simulated period by period and deliver their mean torque, about 0.2-0.3 s of "
        "computation per simulated second; the closed loop may then simulate at most the "
        "server's currents_max_duration (413 beyond)",
    )


class SimulationOptions(SimulationSettings):
    """Options of the closed-loop simulation (:func:`tracking.simulate.closed_loop`).

    plant_step: fixed RK4 step of the plant h_p [s] (rounded so that a whole number of steps
    fills each controller period); settle_time: how long the simulation runs past the end of
    the plan (closed loop: after the re-timed reference reaches t_f, its arrival; open loop:
    after t_f), the final error is measured then [s]; max_delay: the closed-loop run stops at
    (1 + max_delay) t_f + settle_time at the latest [-]; position_noise: standard deviation of
    white Gaussian noise on the measured x and y [m] (seeded by ``seed``); measurement_delay:
    the controller sees the state this long ago [s] (rounded to plant steps);
    torque_loop: ``ideal`` (the motor delivers the saturated command) or ``srm`` (the
    switching-level drives of :mod:`model.srm`, 2 us step, co-simulated period by period:
    :class:`tracking.srm_loop.SrmTorqueLoop`); divergence_distance: the closed-loop run stops
    (and is flagged ``diverged``) when the position error exceeds it [m].
    """

    max_delay: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)] = 1.0
    divergence_distance: Annotated[float, Field(gt=0.0, le=1e3, allow_inf_nan=False)] = Field(
        default=5.0, description="stop the run when the position error exceeds this [m]"
    )

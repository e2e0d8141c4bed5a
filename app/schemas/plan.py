"""``POST /v1/plan`` (and ``POST /plan``): request and response models."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from app.schemas.common import (
    DiagnosisOut,
    Floats,
    Pair,
    PairColumns,
    RequestModel,
    ResponseModel,
)
from app.schemas.gains import GainsOptions, PlanGains
from app.schemas.robot import MotorOverride, ProfileName, RobotOverride
from planners.problem import MAX_WAYPOINTS, LimitOptions, Route, Waypoint

DEFAULT_CURRENTS_PERIOD = 0.01  #: default output bucket of the phase currents [s]
DEFAULT_CURRENTS_BUCKETS = 4000  #: default cap on buckets per phase


class WaypointIn(Waypoint, RequestModel):
    """A point the path passes, in order (SI units)."""


class LimitsIn(LimitOptions, RequestModel):
    """Limits per motor (motor side of the gear) and of the platform; only motor_torque is
    required (here or in the profile's limits), a limit left out is not imposed, and
    motor_torque_rate defaults to motor_torque / 0.05 s. With a ``profile``, the fields
    given here replace the profile's default limits one by one (an explicit null removes the
    profile's limit)."""


class CurrentsOptions(RequestModel):
    """Options of the SRM phase-current simulation along the plan."""

    output_period: float = Field(
        default=DEFAULT_CURRENTS_PERIOD,
        ge=1e-5,
        le=10.0,
        allow_inf_nan=False,
        description="length of one output bucket [s]; each bucket reports the mean phase "
        "current (and with envelope the min/max, so no peak is lost)",
    )
    max_buckets: int = Field(
        default=DEFAULT_CURRENTS_BUCKETS,
        ge=1,
        le=2_000_000,
        description="size cap: when duration / output_period exceeds it the period is "
        "lengthened to duration / max_buckets (and capped by the server's own limit)",
    )
    envelope: bool = Field(
        default=False,
        description="also return the per-bucket min and max phase current and EM torque",
    )


class PlanRequest(Route, RequestModel):
    """A planning request; the files of ``examples/scenarios/`` (``request``) are valid bodies."""

    # the planner's Route with the API's waypoints and limits, the robot and motor
    # overrides, a profile and the options of the answer

    # narrowed to the API's (strict) waypoint model
    waypoints: Annotated[  # type: ignore[assignment]
        list[WaypointIn], Field(min_length=2, max_length=MAX_WAYPOINTS, description="in order")
    ]
    limits: LimitsIn = Field(
        default_factory=LimitsIn,
        description="the limits; with a profile, its default limits field by field",
    )
    robot: RobotOverride | None = Field(
        default=None, description="partial override of the default robot (GET /v1/robot)"
    )
    motor: MotorOverride | None = Field(
        default=None,
        description="partial override of the default SRM motor (GET /v1/robot, or the "
        "profile's): the phase currents, the torque-speed envelope and "
        "limits.motor_envelope use it",
    )
    profile: ProfileName | None = Field(
        default=None,
        description="a named robot and motor profile with default limits (GET /v1/profiles); "
        "the request's robot, motor and limits fields replace the profile's one by one",
    )
    currents: bool | CurrentsOptions = Field(
        default=True,
        description="SRM phase currents along the plan: true (default options), false to "
        "skip the simulation, or options",
    )
    time_limit: float | None = Field(
        default=None,
        ge=1e-3,
        le=3600.0,
        allow_inf_nan=False,
        description="solver wall-time limit [s]; default and cap are server settings",
    )
    gains: GainsOptions | None = Field(
        default=None,
        description="also return the feedback gains along the plan for an on-board tracking "
        "controller: {} for the default controller, or {controller: {...}} with the options "
        "of POST /v1/track; absent or null: no gains",
    )


class TrajectoryOut(ResponseModel):
    """The plan sampled every ``sample_period``; every column aligned with ``t``."""

    t: Floats = Field(description="[s], from 0; the last sample is exactly at the end")
    x: Floats = Field(description="[m]")
    y: Floats = Field(description="[m]")
    heading: Floats = Field(description="[rad], counter-clockwise from +x, unwrapped")
    v: Floats = Field(description="forward speed [m/s]")
    omega: Floats = Field(description="yaw rate [rad/s]")
    acceleration: Floats = Field(description="dv/dt [m/s^2]")
    angular_acceleration: Floats = Field(description="d omega/dt [rad/s^2]")
    wheel_speed_left: Floats = Field(description="[rad/s]")
    wheel_speed_right: Floats = Field(description="[rad/s]")
    motor_speed_left: Floats = Field(description="gear ratio x wheel speed [rad/s]")
    motor_speed_right: Floats = Field(description="gear ratio x wheel speed [rad/s]")


class TorquesOut(ResponseModel):
    """Motor-side torque references [N m] from the inverse dynamics (eq. 15) at ``t`` [s],
    to be followed with linear interpolation."""

    t: Floats
    left: Floats
    right: Floats


class PhaseColumns(ResponseModel):
    """Per motor, one column per phase (phase 1 first), each aligned with ``t``."""

    left: Annotated[list[Floats], Field(max_length=12)]
    right: Annotated[list[Floats], Field(max_length=12)]


class PhaseValues(ResponseModel):
    """Per motor, one value per phase (phase 1 first)."""

    left: Annotated[list[float], Field(max_length=12)]
    right: Annotated[list[float], Field(max_length=12)]


class Interval(ResponseModel):
    """A time interval [s]."""

    start: float
    end: float


class IntervalPairs(ResponseModel):
    """Per motor, the time intervals where the drive could not follow its reference."""

    left: list[Interval]
    right: list[Interval]


class EnergyOut(ResponseModel):
    """Energies over the run, per motor [J]."""

    copper: Pair = Field(description="copper (resistive) loss integral [J]")
    bus: Pair = Field(description="net energy drawn from the DC bus (negative: regenerated) [J]")
    mechanical: Pair = Field(description="integral of EM torque x motor speed [J]")


class CurrentsOut(ResponseModel):
    """Simulated SRM phase currents of both wheel drives along the torque references.

    The switching-level simulation runs at ``step``; outputs are per bucket of
    ``output_period`` seconds starting at ``t``.
    """

    motor: str = Field(description="motor profile name")
    phases: int
    output_period: float = Field(description="bucket length in force [s]")
    step: float = Field(description="simulation step [s]")
    t: Floats = Field(description="bucket start times [s]")
    left: Annotated[list[Floats], Field(max_length=12)] = Field(
        description="mean phase current per bucket, one column per phase [A]"
    )
    right: Annotated[list[Floats], Field(max_length=12)] = Field(
        description="mean phase current per bucket, one column per phase [A]"
    )
    peak: PhaseValues = Field(description="peak phase current over the run [A]")
    rms: PhaseValues = Field(description="RMS phase current over the run [A]")
    torque_ripple: PairColumns = Field(description="max - min EM torque per bucket [N m]")
    torque_ripple_max: Pair = Field(description="largest per-bucket torque ripple [N m]")
    torque_error_rms: Pair = Field(description="RMS of EM torque - reference [N m]")
    energy: EnergyOut
    untracked: IntervalPairs = Field(
        description="intervals where the produced torque missed its reference at a drive limit"
    )
    current_min: PhaseColumns | None = Field(default=None, description="envelope: min [A]")
    current_max: PhaseColumns | None = Field(default=None, description="envelope: max [A]")
    torque_mean: PairColumns | None = Field(default=None, description="envelope: [N m]")
    torque_min: PairColumns | None = Field(default=None, description="envelope: [N m]")
    torque_max: PairColumns | None = Field(default=None, description="envelope: [N m]")


class VerificationOut(ResponseModel):
    """Checks of the returned plan (see docs/planner.md)."""

    limit_ratios: dict[str, float] = Field(
        description="per limit given: max |value| / limit over the returned samples"
    )
    dense_limit_ratios: dict[str, float] = Field(
        description="the same on a dense grid of the collocation polynomials"
    )
    resim_final_error: float = Field(
        description="open-loop re-simulation of the torques: distance to the goal [m]"
    )
    resim_max_waypoint_error: float = Field(
        description="the largest such distance at the waypoint times [m]"
    )
    max_heading_error: float = Field(description="at waypoints with a heading [rad]")
    max_stop_speed: float = Field(description="at stop waypoints, max(|v|, |omega|)")


class SolverOut(ResponseModel):
    """Solver name, status, iterations and wall times."""

    name: str
    return_status: str = Field(description="the solver's own status (IPOPT)")
    iterations: int
    build_seconds: float = Field(description="building the NLP (0 when cached) [s]")
    solve_seconds: float = Field(description="in the solver [s]")
    cached: bool = Field(description="every NLP used was already built")
    solves: int
    refinements: int = Field(description="mesh refinement rounds")
    time_limit: float = Field(description="wall-time limit in force [s]")


class TimingOut(ResponseModel):
    """Where the worker spent its time [s]."""

    plan_seconds: float = Field(description="plan(): mesh, solves, checks, sampling [s]")
    currents_seconds: float = Field(description="SRM simulation [s]")
    gains_seconds: float = Field(description="feedback gains (0 when not asked) [s]")


class PlanResponse(ResponseModel):
    """A plan the robot can drive: every limit holds at every returned sample."""

    status: Literal["optimal", "acceptable"]
    message: str
    duration: float = Field(description="[s]")
    waypoint_times: Floats = Field(description="arrival time at each waypoint [s]")
    objective_value: float | None = Field(
        description="the objective proper: the duration [s] for minimum time; with a fixed "
        "duration, integral of (T_L^2 + T_R^2) dt / motor_torque^2 [s]"
    )
    trajectory: TrajectoryOut
    torques: TorquesOut
    currents: CurrentsOut | None = Field(
        description="null when the request asked for none or the simulation was skipped "
        "(see warnings)"
    )
    verification: VerificationOut
    solver: SolverOut
    mesh: list[int] = Field(description="collocation intervals per segment")
    gains: PlanGains | None = Field(
        description="the feedback gains and their control law; null unless the request "
        "asked for gains"
    )
    timing: TimingOut
    warnings: list[str]


__all__ = ["DiagnosisOut", "PlanRequest", "PlanResponse"]

"""``POST /v1/track``: closed-loop tracking of a plan on a plant that is not the model.

In: a ``plan_request`` (the body of ``POST /v1/plan``, planned first) or a ``plan`` (the body
of a ``POST /v1/plan`` response, with the planning ``robot`` and ``motor_torque``), a ``plant``
perturbation, ``controller`` and ``simulation`` options. Out: ``closed_loop`` and
``open_loop`` runs on the same plant, and the feedback gains on request. See
``docs/tracking.md``.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from app.schemas.common import (
    MAX_ARRAY,
    Floats,
    PairColumns,
    RequestModel,
    ResponseModel,
    StateColumns,
    check_torque_samples,
    strictly_increasing,
)
from app.schemas.gains import ControllerIn
from app.schemas.plan import PlanRequest, PlanResponse
from app.schemas.robot import RobotOverride
from tracking.options import PlantPerturbation, SimulationSettings

_Column = Annotated[
    list[Annotated[float, Field(ge=-1e6, le=1e6, allow_inf_nan=False)]],
    Field(min_length=2, max_length=MAX_ARRAY),
]


class _PlanPart(BaseModel):
    """Part of a plan response: fields other than the ones listed are ignored, so that a
    ``POST /v1/plan`` response can be sent back as it is."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False, frozen=True, strict=True)


class PlanTrajectoryIn(_PlanPart):
    """The plan's samples (``trajectory`` of a plan response); every column aligned with t."""

    t: _Column = Field(description="strictly increasing from 0 [s]")
    x: _Column = Field(description="[m]")
    y: _Column = Field(description="[m]")
    heading: _Column = Field(description="[rad]")
    v: _Column = Field(description="[m/s]")
    omega: _Column = Field(description="[rad/s]")
    acceleration: _Column = Field(description="[m/s^2]")
    angular_acceleration: _Column = Field(description="[rad/s^2]")

    @model_validator(mode="after")
    def _check(self) -> PlanTrajectoryIn:
        n = len(self.t)
        names = ("x", "y", "heading", "v", "omega", "acceleration", "angular_acceleration")
        if any(len(getattr(self, k)) != n for k in names):
            raise ValueError("every trajectory column must have the length of t")
        if self.t[0] != 0.0 or not strictly_increasing(self.t):
            raise ValueError("trajectory.t must start at 0 and be strictly increasing")
        return self


class PlanTorquesIn(_PlanPart):
    """The plan's motor torque references (``torques`` of a plan response) [N m]."""

    t: _Column = Field(description="strictly increasing [s]")
    left: _Column = Field(description="[N m]")
    right: _Column = Field(description="[N m]")

    @model_validator(mode="after")
    def _check(self) -> PlanTorquesIn:
        check_torque_samples(self.t, self.left, self.right, prefix="torques.")
        return self


class PlanIn(_PlanPart):
    """A plan to track: the ``trajectory`` and ``torques`` of a ``POST /v1/plan`` response
    (other fields ignored)."""

    trajectory: PlanTrajectoryIn
    torques: PlanTorquesIn


class PlantIn(PlantPerturbation, RequestModel):
    """How the simulated robot differs from the planning model; identity by default."""


class SimulationIn(SimulationSettings, RequestModel):
    """Closed-loop simulation options, the torque loop among them: ``ideal`` (the motor
    delivers the saturated command) or ``srm`` (the switching-level SRM drives in the loop)."""


class TrackRequest(RequestModel):
    """A plan (or a planning request) and the plant, controller and simulation to run it on."""

    plan_request: PlanRequest | None = Field(
        default=None, description="the body of POST /v1/plan: planned first, then tracked"
    )
    plan: PlanIn | None = Field(
        default=None, description="a POST /v1/plan response (trajectory and torques are used)"
    )
    robot: RobotOverride | None = Field(
        default=None,
        description="with plan: the planning robot (partial override of the default); with "
        "plan_request its own robot is used",
    )
    motor_torque: float | None = Field(
        default=None,
        ge=1e-4,
        le=1e3,
        allow_inf_nan=False,
        description="with plan: the plan's motor torque limit T_max [N m] (required)",
    )
    plant: PlantIn = Field(default_factory=PlantIn)
    controller: ControllerIn = Field(default_factory=ControllerIn)
    simulation: SimulationIn = Field(default_factory=SimulationIn)
    gains: bool = Field(default=False, description="also return the feedback gains")
    replan_at: float | None = Field(
        default=None,
        ge=0.0,
        le=1e6,
        allow_inf_nan=False,
        description="also replan the rest of the plan_request's route from the closed-loop "
        "(tracked) state at this time of the run [s]: the answer's replan holds that "
        "state, the POST /v1/plan body that plans from it, and its plan",
    )

    @model_validator(mode="after")
    def _one_source(self) -> TrackRequest:
        if (self.plan_request is None) == (self.plan is None):
            raise ValueError("give exactly one of plan_request and plan")
        if self.plan is not None and self.motor_torque is None:
            raise ValueError("a plan needs its motor_torque limit")
        if self.plan_request is not None and (
            self.robot is not None or self.motor_torque is not None
        ):
            raise ValueError("with plan_request, robot and motor_torque come from it")
        if self.replan_at is not None and self.plan_request is None:
            raise ValueError("replan_at needs a plan_request (its route is replanned)")
        return self


class RunOut(StateColumns):
    """One run on the plant; columns aligned with ``t`` (the controller's grid)."""

    torque: PairColumns = Field(description="applied motor torques [N m]")
    cross_track_error: Floats = Field(
        description="signed distance to the planned path, + to the left [m]"
    )
    along_track_error: Floats = Field(
        description="arc length of the projection minus the plan's at the same time [m]"
    )
    heading_error: Floats = Field(description="[rad]")
    speed_scale: Floats = Field(description="the governor's sigma (1: the plan's timing) [-]")
    final_error: float = Field(description="distance from the goal at the end of the run [m]")
    max_cross_track_error: float = Field(description="[m]")
    rms_cross_track_error: float = Field(description="[m]")
    saturation_share: float = Field(description="share of time with a motor at its limit [-]")
    clipped_share: float = Field(description="share of periods whose command was clipped [-]")
    max_torque: float = Field(description="largest |T| applied [N m]")
    arrival_time: float | None = Field(
        description="when the (re-timed) reference reached the plan's end [s]"
    )
    final_heading_error: float = Field(description="[rad]")
    final_speed: float = Field(description="[m/s]")
    diverged: bool = Field(description="stopped early: the position error exceeded 5 m")


class GainsOut(ResponseModel):
    """Feedback gains u = -K(tau) e along the plan, for an on-board controller."""

    t: Floats = Field(description="plan times tau_k of the controller grid [s]")
    period: float = Field(description="controller period [s]")
    torque_limit: float = Field(description="T_max [N m]")
    state_names: list[str] = Field(description="the error state e, in column order")
    left: Annotated[list[Floats], Field(max_length=7)] = Field(
        description="left motor: one column per state, aligned with t [N m per unit]"
    )
    right: Annotated[list[Floats], Field(max_length=7)] = Field(
        description="right motor: one column per state, aligned with t [N m per unit]"
    )
    holding_left: Annotated[list[float], Field(max_length=7)] = Field(
        description="left row of the gain once tau >= t_f"
    )
    holding_right: Annotated[list[float], Field(max_length=7)] = Field(
        description="right row of the gain once tau >= t_f"
    )


class TrackTimingOut(ResponseModel):
    """Where the worker spent its time [s]."""

    plan_seconds: float = Field(description="planning (0 when a plan was given) [s]")
    gains_seconds: float = Field(description="linearisation and Riccati recursion [s]")
    closed_loop_seconds: float = Field(description="[s]")
    open_loop_seconds: float = Field(description="[s]")
    replan_seconds: float = Field(default=0.0, description="replan_at's plan (0 if none) [s]")


class TrackedStateOut(ResponseModel):
    """The closed-loop robot's state at one time of the run (SI units)."""

    t: float = Field(description="run time [s]")
    plan_time: float = Field(description="the reference plan time tau there [s]")
    x: float = Field(description="[m]")
    y: float = Field(description="[m]")
    heading: float = Field(description="[rad]")
    v: float = Field(description="[m/s]")
    omega: float = Field(description="[rad/s]")
    torque_left: float = Field(description="applied motor torque [N m]")
    torque_right: float = Field(description="applied motor torque [N m]")


class ReplanOut(ResponseModel):
    """The rest of the route replanned from the tracked state (``replan_at``)."""

    state: TrackedStateOut
    request: dict[str, Any] = Field(
        description="the POST /v1/plan body that replans from the state (its first waypoint "
        "the tracked position and heading, the waypoints not yet reached, start = the "
        "tracked speeds and torques, currents false)"
    )
    plan: PlanResponse | None = Field(description="its plan; null when there is none")
    problem: dict[str, Any] | None = Field(
        description="when there is no plan: the problem document POST /v1/plan answers for "
        "the request (a validation error naming the start field, or infeasible with its "
        "diagnosis)"
    )


class TrackResponse(ResponseModel):
    """Closed and open loop of the plan on the same plant."""

    plan_duration: float = Field(description="t_f of the plan [s]")
    torque_limit: float = Field(description="T_max the torques are saturated at [N m]")
    plant: dict[str, float] = Field(description="the simulated robot's parameters (SI units)")
    closed_loop: RunOut
    open_loop: RunOut
    gains: GainsOut | None = Field(description="null unless the request asked for gains")
    timing: TrackTimingOut
    replan: ReplanOut | None = Field(
        default=None, description="null unless the request asked for replan_at"
    )
    warnings: list[str]


__all__ = ["TrackRequest", "TrackResponse"]

"""The planning problem: waypoints, limits, objective and options (SI units).

These are validated pydantic models with the field names of the HTTP API, so the files of
``examples/scenarios/`` (their ``request`` part) validate as they are.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Annotated, Any, Literal, Self

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from model.dynamics import FloatArray
from model.params import RobotParams, default_robot
from model.srm import MotorParams, default_motor
from planners.constraints import POINT_FAMILIES, limit_samples

MAX_WAYPOINTS = 200
MIN_WAYPOINT_SPACING = 0.01  # m: consecutive waypoints closer than this are rejected
DEFAULT_TORQUE_RAMP_TIME = 0.05  # s: default rate limit ramps 0 -> motor_torque in 50 ms
#: a start state may exceed a limit by this fraction (a state read off a plan's samples,
#: which hold the limits to the planner's dense tolerance)
START_TOLERANCE = 1e-3
#: a start speed above -this [m/s] is not reversing (a robot tracked to a stop)
REVERSE_TOLERANCE = 1e-3


class Objective(StrEnum):
    """The values of :attr:`Route.objective`. ``time``: minimise the duration. ``energy``:
    minimise the copper-loss proxy integral (T_L^2 + T_R^2) dt over a given ``duration``."""

    time = "time"
    energy = "energy"


class Waypoint(BaseModel):
    """A point the path passes, in order (SI units). ``heading`` [rad] if given is met
    exactly there; ``stop`` means the robot is at rest there (V = 0, omega = 0)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    x: Annotated[float, Field(allow_inf_nan=False, ge=-1e4, le=1e4, description="[m]")]
    y: Annotated[float, Field(allow_inf_nan=False, ge=-1e4, le=1e4, description="[m]")]
    heading: float | None = Field(
        default=None,
        ge=-100.0,
        le=100.0,
        allow_inf_nan=False,
        description="heading met exactly here [rad], counter-clockwise from +x",
    )
    stop: bool = Field(default=False, description="the robot is at rest here (v = 0, omega = 0)")


class StartState(BaseModel):
    """The robot's state at the first waypoint when the plan begins (SI units): forward
    speed V, yaw rate omega and the two motor torques (motor side of the gear). The plan's
    first sample is exactly this state at the first waypoint's position and heading, so an
    on-board controller switches to it without a jump. All zero: at rest (the default)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    v: Annotated[
        float, Field(allow_inf_nan=False, ge=-100.0, le=100.0, description="forward speed [m/s]")
    ] = 0.0
    omega: Annotated[
        float,
        Field(allow_inf_nan=False, ge=-100.0, le=100.0, description="yaw rate [rad/s], CCW"),
    ] = 0.0
    torque_left: Annotated[
        float, Field(allow_inf_nan=False, ge=-1e3, le=1e3, description="left motor [N m]")
    ] = 0.0
    torque_right: Annotated[
        float, Field(allow_inf_nan=False, ge=-1e3, le=1e3, description="right motor [N m]")
    ] = 0.0

    @property
    def moving(self) -> bool:
        """Whether V or omega is not zero."""
        return self.v != 0.0 or self.omega != 0.0

    @property
    def at_rest(self) -> bool:
        """Whether every field is zero (the default start)."""
        return not self.moving and self.torque_left == 0.0 and self.torque_right == 0.0


class Lane(BaseModel):
    """An asymmetric corridor about one directed segment W_k -> W_k+1 (unit direction e):
    the robot's reference point P stays within ``left`` metres to the left of the segment's
    line and ``right`` metres to its right, -right <= e x (P - W_k) <= left, and within
    max(left, right) beyond either end along it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    left: Annotated[
        float, Field(ge=1e-3, le=100.0, allow_inf_nan=False, description="[m] to the left")
    ]
    right: Annotated[
        float, Field(ge=1e-3, le=100.0, allow_inf_nan=False, description="[m] to the right")
    ]


#: a corridor half-width [m] (a millimetre at least)
HalfWidth = Annotated[float, Field(ge=1e-3, le=100.0, allow_inf_nan=False, description="[m]")]
#: one segment's corridor: a half-width [m], a :class:`Lane`, or None (no corridor there)
CorridorEntry = HalfWidth | Lane | None


def _field_error(
    loc: tuple[str | int, ...], kind: str, message: str, value: Any
) -> ValidationError:
    """A validation error of one field at ``loc`` (named in the answer, e.g. ``start.v``)."""
    detail = InitErrorDetails(type=PydanticCustomError(kind, message), loc=loc, input=value)
    return ValidationError.from_exception_data("PlanProblem", [detail])


class LimitBounds(BaseModel):
    """The numeric limits, per motor (motor side of the gear) and of the platform, SI units;
    a limit left out (None) is not imposed:

    motor_torque         |T_i| <= T_max                          [N m]
    motor_torque_rate    |dT_i/dt| <= R                          [N m/s]
    motor_speed          |n (V -+ l omega) / r| <= W             [rad/s]
    motor_power          |T_i omega_m,i| <= P                    [W]
    speed                |V| <= v_max (V >= 0 unless reversing)  [m/s]
    angular_speed        |omega| <= omega_max                    [rad/s]
    lateral_acceleration |V omega| <= a_lat                      [m/s^2]

    The one declaration of each limit field: the planner's :class:`Limits`, the plan
    request's limits and the inverse-dynamics endpoint's limits all inherit it.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    motor_torque: float | None = Field(
        default=None,
        ge=1e-4,
        le=1e3,
        allow_inf_nan=False,
        description="|T_i| <= motor_torque [N m]",
    )
    motor_torque_rate: float | None = Field(
        default=None,
        ge=1e-3,
        le=1e7,
        allow_inf_nan=False,
        description="|dT_i/dt| limit [N m/s]",
    )
    motor_speed: float | None = Field(
        default=None, ge=1e-3, le=1e5, allow_inf_nan=False, description="motor speed [rad/s]"
    )
    motor_power: float | None = Field(
        default=None,
        ge=1e-3,
        le=1e6,
        allow_inf_nan=False,
        description="|T_i omega_m,i| limit [W]",
    )
    speed: float | None = Field(
        default=None, ge=1e-3, le=100.0, allow_inf_nan=False, description="|v| limit [m/s]"
    )
    angular_speed: float | None = Field(
        default=None, ge=1e-3, le=100.0, allow_inf_nan=False, description="|omega| limit [rad/s]"
    )
    lateral_acceleration: float | None = Field(
        default=None,
        ge=1e-3,
        le=100.0,
        allow_inf_nan=False,
        description="|v omega| limit [m/s^2]",
    )


class LimitOptions(LimitBounds):
    """:class:`LimitBounds` and the option that derives limits from the motor."""

    motor_envelope: bool = Field(
        default=False,
        description="also keep each motor inside its SRM torque-speed envelope at the bus "
        "voltage (tightens motor_torque, motor_power and motor_speed)",
    )


class Limits(LimitOptions):
    """The limits a plan holds (:class:`LimitBounds`); ``motor_torque`` is required here, and
    the torque rate defaults to motor_torque / 0.05 s (:attr:`torque_rate`)."""

    motor_torque: float = Field(
        ge=1e-4, le=1e3, allow_inf_nan=False, description="|T_i| <= motor_torque [N m], required"
    )

    @property
    def torque_rate(self) -> float:
        """The torque slew limit in force [N m/s] (the default when not given)."""
        if self.motor_torque_rate is not None:
            return self.motor_torque_rate
        return self.motor_torque / DEFAULT_TORQUE_RAMP_TIME


class Route(BaseModel):
    """What a plan request and the planner's problem share: the waypoints, the objective,
    a fixed duration, reversing, the lanes, the start state and the output period (SI
    units), with the check that needs only these (energy needs a duration)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    waypoints: Annotated[
        list[Waypoint], Field(min_length=2, max_length=MAX_WAYPOINTS, description="in order")
    ]
    objective: Literal["time", "energy"] = Field(
        default="time",
        description="time: minimise the duration; energy: minimise the integral of "
        "T_L^2 + T_R^2 over the given duration",
    )
    duration: float | None = Field(
        default=None,
        ge=1e-2,
        le=3600.0,
        allow_inf_nan=False,
        description="fixed duration [s] (required by objective energy)",
    )
    allow_reverse: bool = Field(default=False, description="allow v < 0")
    corridor: HalfWidth | Annotated[list[CorridorEntry], Field(max_length=MAX_WAYPOINTS)] | None = (
        Field(
            default=None,
            description="the lanes the robot's reference point stays in: a half-width about "
            "every straight segment [m], or a list with one entry per segment, each a "
            "half-width [m], {left, right} (metres to each side of the directed segment) or "
            "null (no corridor on that segment)",
        )
    )
    start: StartState | None = Field(
        default=None,
        description="the robot's state at the first waypoint (default: at rest), e.g. read "
        "off a plan being driven or from the robot, to replan without a jump; with v or "
        "omega not zero the first waypoint's heading is required",
    )
    sample_period: float = Field(
        default=0.01, ge=1e-3, le=1.0, allow_inf_nan=False, description="output period [s]"
    )

    @model_validator(mode="after")
    def _energy_needs_duration(self) -> Self:
        if self.objective == Objective.energy and self.duration is None:
            raise _field_error(
                ("duration",),
                "duration_required",
                "objective 'energy' needs a 'duration'",
                None,
            )
        return self


class PlanProblem(Route):
    """A planning request as the planner sees it: the :class:`Route`, the resolved
    :class:`Limits`, the whole robot and motor."""

    limits: Limits
    robot: RobotParams = Field(default_factory=default_robot)
    motor: MotorParams = Field(default_factory=default_motor)

    @model_validator(mode="after")
    def _check(self) -> Self:
        for k in range(len(self.waypoints) - 1):
            a, b = self.waypoints[k], self.waypoints[k + 1]
            if math.hypot(b.x - a.x, b.y - a.y) < MIN_WAYPOINT_SPACING:
                raise _field_error(
                    ("waypoints", k + 1),
                    "waypoint_spacing",
                    f"waypoints {k} and {k + 1} are closer than {MIN_WAYPOINT_SPACING} m",
                    {"x": b.x, "y": b.y},
                )
        if isinstance(self.corridor, list) and len(self.corridor) != len(self.waypoints) - 1:
            raise _field_error(
                ("corridor",),
                "corridor_length",
                f"a corridor list needs one entry per segment: {len(self.waypoints) - 1} "
                f"entries for {len(self.waypoints)} waypoints, not {len(self.corridor)}",
                self.corridor,
            )
        if self.start is not None:
            self._check_start(self.start)
        return self

    def _check_start(self, start: StartState) -> None:
        """The start state against the first waypoint and the limits (module docstring)."""
        first = self.waypoints[0]
        if start.moving and first.heading is None:
            raise _field_error(
                ("waypoints", 0, "heading"),
                "heading_required",
                "a start state with v or omega not zero needs the first waypoint's heading",
                None,
            )
        if start.moving and first.stop:
            name = "v" if start.v != 0.0 else "omega"
            raise _field_error(
                ("start", name),
                "start_not_at_rest",
                "the first waypoint is a stop but the start state is moving",
                getattr(start, name),
            )
        if start.v < -REVERSE_TOLERANCE and not self.allow_reverse:
            raise _field_error(
                ("start", "v"),
                "start_reverse",
                f"start.v = {start.v:.6g} m/s is negative but allow_reverse is false",
                start.v,
            )
        for name, value, bound, limit in self._start_values(start):
            if bound is not None and abs(value) > bound * (1.0 + START_TOLERANCE):
                raise _field_error(
                    ("start", name),
                    "start_outside_limits",
                    f"the start state's {limit} {abs(value):.6g} exceeds "
                    f"limits.{limit} = {bound:.6g}",
                    getattr(start, name),
                )

    def _start_values(self, start: StartState) -> list[tuple[str, float, float | None, str]]:
        """(start field, value, bound, limit name) of every limit a start state must hold:
        the rows of the point families of :mod:`planners.constraints` (the NLP's own
        definition) at the start state, each named by the start field that drives it."""
        w = self.waypoints[0]
        z = np.array(
            [[w.x, w.y, w.heading or 0.0, start.v, start.omega,
              start.torque_left, start.torque_right]]
        )  # fmt: skip
        row = limit_samples(self.robot, z)[0]
        return [
            (driver, float(row[r]), fam.bound(self.limits), str(fam.limit))
            for fam in POINT_FAMILIES
            for r, driver in zip(
                range(fam.columns.start, fam.columns.stop),
                fam.start_fields(start, self.robot),
                strict=True,
            )
        ]

    def start_vector(self) -> FloatArray | None:
        """The start state as a collocation state (x, y, psi, V, omega, T_L, T_R) (7,) at
        the first waypoint (psi: its heading, 0 if none), or None when the plan starts at
        rest."""
        s = self.start
        if s is None or s.at_rest:
            return None
        w = self.waypoints[0]
        psi = w.heading if w.heading is not None else 0.0
        return np.array([w.x, w.y, psi, s.v, s.omega, s.torque_left, s.torque_right])

    def lanes(self) -> FloatArray | None:
        """The corridor per segment as (left, right) half-widths [m], shape (S, 2), inf on a
        segment without one; None when no segment has a corridor."""
        c = self.corridor
        if c is None:
            return None
        S = len(self.waypoints) - 1
        if not isinstance(c, list):
            return np.full((S, 2), float(c))
        out = np.full((S, 2), np.inf)
        for k, entry in enumerate(c):
            if isinstance(entry, Lane):
                out[k] = (entry.left, entry.right)
            elif entry is not None:
                out[k] = float(entry)
        return None if np.all(np.isinf(out)) else out

    def restricted(self, first: int, last: int) -> PlanProblem:
        """This problem on waypoints ``first .. last`` (no new validation: its parts are
        those of a validated problem); the start state only when ``first`` is 0, the
        corridor list sliced to the span's segments."""
        if first == 0 and last == len(self.waypoints) - 1:
            return self
        update: dict[str, Any] = {"waypoints": list(self.waypoints[first : last + 1])}
        if isinstance(self.corridor, list):
            update["corridor"] = list(self.corridor[first:last])
        if first > 0:
            update["start"] = None
        return self.model_copy(update=update)

    def turned(self, angle: float) -> PlanProblem:
        """This problem turned by ``angle`` [rad] about the origin (no new validation): each
        waypoint's position rotated, its heading (if given) increased by ``angle``. The
        lanes (left, right of each directed segment), limits and start state (its speeds
        and torques; its position and heading are the first waypoint's) do not change: the
        robot's dynamics do not depend on where the x axis points."""
        c, s = math.cos(angle), math.sin(angle)
        waypoints = [
            w.model_copy(
                update={
                    "x": c * w.x - s * w.y,
                    "y": s * w.x + c * w.y,
                    "heading": None if w.heading is None else w.heading + angle,
                }
            )
            for w in self.waypoints
        ]
        return self.model_copy(update={"waypoints": waypoints})

    def resolved(self) -> PlanProblem:
        """This problem with ``limits.motor_envelope`` applied to the numeric limits."""
        if not self.limits.motor_envelope:
            return self
        from planners.envelope import envelope_limits

        env = envelope_limits(self.motor)
        lim = self.limits

        def tighter(mine: float | None, theirs: float) -> float:
            return theirs if mine is None else min(mine, theirs)

        new = lim.model_copy(
            update={
                "motor_torque": tighter(lim.motor_torque, env.motor_torque),
                "motor_power": tighter(lim.motor_power, env.motor_power),
                "motor_speed": tighter(lim.motor_speed, env.motor_speed),
            }
        )
        return self.model_copy(update={"limits": new})

    @classmethod
    def from_request(cls, body: dict[str, Any], robot: RobotParams | None = None) -> PlanProblem:
        """From a request body (scenario ``request``); ``robot`` there is a partial override."""
        data = dict(body)
        base = robot or default_robot()
        overrides = data.pop("robot", None) or {}
        for key in ("currents", "gains"):
            data.pop(key, None)
        return cls.model_validate({**data, "robot": base.with_overrides(**overrides)})

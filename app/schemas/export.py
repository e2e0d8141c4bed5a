"""``POST /v1/plan/export/vda5050`` and ``POST /v1/plan/export/ros2``: the plan request plus
what each format needs, and the answers (docs/exports.md)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import Field

from app.schemas.common import RequestModel, ResponseModel
from app.schemas.plan import PlanRequest, PlanResponse

#: the VDA 5050 version the order is written in (its JSON schema, "2.0.0")
VDA5050_VERSION = "2.0.0"
DEFAULT_NURBS_TOLERANCE = 0.005  #: [m]
DEFAULT_MAX_CONTROL_POINTS = 100
MAX_CONTROL_POINTS = 1000

Identifier = Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[\x21-\x7e]+$")]
UInt32 = Annotated[int, Field(ge=0, le=2**32 - 1)]


class ExportRequest(PlanRequest):
    """A plan request answered in another format: no phase currents and no gains (the
    formats carry neither)."""

    currents: Literal[False] = Field(
        default=False, description="exports carry no phase currents: false or absent"
    )
    gains: None = Field(default=None, description="exports carry no feedback gains: null or absent")
    include_plan: bool = Field(
        default=False, description="also return the plan itself (the answer of POST /v1/plan)"
    )


class Vda5050ExportRequest(ExportRequest):
    """The plan as a VDA 5050 ``order``: one node per waypoint, one edge per segment."""

    order_id: Identifier = Field(description="orderId of the order")
    order_update_id: UInt32 = Field(description="orderUpdateId of the order")
    map_id: Identifier = Field(description="mapId of every nodePosition")
    header_id: UInt32 = Field(default=0, description="headerId of the message")
    manufacturer: str = Field(default="", max_length=128, description="the AGV's manufacturer")
    serial_number: str = Field(default="", max_length=128, description="the AGV's serial number")
    timestamp: datetime | None = Field(
        default=None,
        strict=False,  # an ISO 8601 string in the JSON body
        description="the message's timestamp (ISO 8601, e.g. 2026-12-17T09:30:00Z); default: "
        "now, UTC",
    )
    nurbs_tolerance: float = Field(
        default=DEFAULT_NURBS_TOLERANCE,
        ge=1e-4,
        le=1.0,
        allow_inf_nan=False,
        description="largest distance [m] between an edge's NURBS and the planned path",
    )
    max_control_points: int = Field(
        default=DEFAULT_MAX_CONTROL_POINTS,
        ge=4,
        le=MAX_CONTROL_POINTS,
        description="most control points per edge (a factsheet's trajectory array limit); "
        "a cubic with its end tangents needs 4",
    )


class RosTime(RequestModel):
    """``builtin_interfaces/Time``."""

    sec: int = Field(default=0, ge=0, le=2**31 - 1)
    nanosec: int = Field(default=0, ge=0, le=999_999_999)


class Ros2ExportRequest(ExportRequest):
    """The plan as ROS 2 messages: ``nav_msgs/Path`` and ``trajectory_msgs/JointTrajectory``."""

    frame_id: str = Field(default="map", min_length=1, max_length=128, description="header frame")
    start_time: RosTime = Field(
        default_factory=RosTime, description="stamp of the plan's t = 0 (ROS time)"
    )
    joint_names: Annotated[list[Identifier], Field(min_length=2, max_length=2)] = Field(
        default=["left_wheel_joint", "right_wheel_joint"],
        description="the left and the right wheel joint",
    )


class PlanSummary(ResponseModel):
    """The plan the export was made of."""

    status: Literal["optimal", "acceptable"]
    message: str
    duration: float = Field(description="[s]")
    waypoint_times: list[float] = Field(description="arrival time at each waypoint [s]")


class EdgeFitOut(ResponseModel):
    """How closely one edge's NURBS follows the planned path."""

    edge_id: str
    control_points: int
    deviation: float = Field(description="largest distance to the planned path [m]")
    within_tolerance: bool
    length: float = Field(description="planned path length on the edge [m]")


class FitOut(ResponseModel):
    """The NURBS fit over all edges."""

    tolerance: float = Field(description="asked [m]")
    max_deviation: float = Field(description="achieved, the largest over the edges [m]")
    within_tolerance: bool
    edges: list[EdgeFitOut]


class Vda5050ExportResponse(ResponseModel):
    """A VDA 5050 2.0 order (``order``, valid against the standard's JSON schema) with the
    NURBS fit's report."""

    order: dict[str, Any] = Field(description="the VDA 5050 order message")
    fit: FitOut
    plan: PlanSummary
    plan_full: PlanResponse | None = Field(default=None, description="with include_plan")
    warnings: list[str]


class Ros2ExportResponse(ResponseModel):
    """ROS 2 messages in their JSON form (the field names of the .msg definitions)."""

    path: dict[str, Any] = Field(description="nav_msgs/msg/Path")
    joint_trajectory: dict[str, Any] = Field(description="trajectory_msgs/msg/JointTrajectory")
    plan: PlanSummary
    plan_full: PlanResponse | None = Field(default=None, description="with include_plan")
    warnings: list[str]

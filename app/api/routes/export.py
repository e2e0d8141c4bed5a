"""``POST /v1/plan/export/vda5050`` and ``POST /v1/plan/export/ros2``: the plan of
``POST /v1/plan`` in the formats fleets and robots read (docs/exports.md)."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.responses import Response

from app.api.deps import ProfilesDep, RuntimeDep
from app.api.responses import worker_operation
from app.schemas.export import (
    ExportRequest,
    Ros2ExportRequest,
    Ros2ExportResponse,
    Vda5050ExportRequest,
    Vda5050ExportResponse,
)
from app.services.dispatch import run_in_pool
from app.services.exports import build_export_task

router = APIRouter(tags=["export"])


async def _export(body: ExportRequest, rt: RuntimeDep, profiles: ProfilesDep) -> Response:
    settings = rt.settings
    task = build_export_task(body, settings.max_plan_intervals, settings.max_samples, profiles)
    limit = rt.settings.capped_time_limit(body.time_limit)
    return await run_in_pool(rt.pool, rt.settings, "export", task, limit, currents=False)


@router.post(
    "/v1/plan/export/vda5050",
    operation_id="export_vda5050",
    **worker_operation(Vda5050ExportResponse, "the order"),
    summary="Plan, as a VDA 5050 order with NURBS edge trajectories",
    description=(
        "The plan of POST /v1/plan as a VDA 5050 2.0 order: a node per waypoint, an edge per "
        "segment with the planned path as a cubic NURBS within nurbs_tolerance (or the "
        "deviation reached with max_control_points, reported), maxSpeed, maxRotationSpeed "
        "and length from the plan."
    ),
)
async def export_vda5050(
    body: Vda5050ExportRequest, rt: RuntimeDep, profiles: ProfilesDep
) -> Response:
    """VDA 5050 order."""
    return await _export(body, rt, profiles)


@router.post(
    "/v1/plan/export/ros2",
    operation_id="export_ros2",
    **worker_operation(Ros2ExportResponse, "the messages"),
    summary="Plan, as ROS 2 nav_msgs/Path and trajectory_msgs/JointTrajectory",
    description=(
        "The plan of POST /v1/plan as ROS 2 messages in JSON (the .msg field names): a "
        "nav_msgs/Path of the sampled poses and a trajectory_msgs/JointTrajectory of the two "
        "wheel joints (angles, speeds, and the motor torque references as efforts)."
    ),
)
async def export_ros2(body: Ros2ExportRequest, rt: RuntimeDep, profiles: ProfilesDep) -> Response:
    """ROS 2 messages."""
    return await _export(body, rt, profiles)

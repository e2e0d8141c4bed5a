"""``GET /v1/robot``: the default robot and motor profiles."""

from __future__ import annotations

from fastapi import APIRouter

from app.schemas.robot import RobotInfo
from app.services.robot import robot_info

router = APIRouter(tags=["model"])


@router.get("/v1/robot", operation_id="get_robot", response_model=RobotInfo)
async def get_robot() -> RobotInfo:
    """The default robot and motor profile with units and descriptions (the field names of
    ``model/``, the names a request's ``robot`` override uses)."""
    return RobotInfo.model_validate(robot_info())

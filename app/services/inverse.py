"""``POST /v1/inverse-dynamics``: the inverse problem (in a worker) and limit checks."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from app.core.errors import ProblemError, too_large
from app.schemas.common import ProblemCode
from app.schemas.inverse import InverseLimits, InverseRequest
from app.services.columns import col, intervals_of, scalar
from app.services.robot import robot_for
from app.workers.protocol import WorkerConfig
from model.inverse import torques_from_path
from model.kinematics import motor_speeds
from model.params import RobotParams
from planners.constraints import BY_LIMIT, limit_samples


@dataclass(frozen=True)
class InverseTask:
    """What a worker needs for one inverse-dynamics request (picklable)."""

    robot: RobotParams
    t: list[float]
    x: list[float]
    y: list[float]
    initial_heading: float | None
    min_speed: float
    limits: InverseLimits | None


def build_inverse_task(request: InverseRequest, max_samples: int) -> InverseTask:
    """Check sizes in the service process."""
    if len(request.t) > max_samples:
        raise too_large(f"{len(request.t)} samples, more than {max_samples}", max_samples, "t")
    return InverseTask(
        robot=robot_for(request.robot),
        t=list(request.t),
        x=list(request.x),
        y=list(request.y),
        initial_heading=request.initial_heading,
        min_speed=request.min_speed,
        limits=request.limits,
    )


def run_inverse(
    task: InverseTask, time_limit: float, config: WorkerConfig
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Eq. (14)-(15) along the samples (in a worker): the response body and statistics."""
    del time_limit, config
    robot = task.robot
    t = np.asarray(task.t, dtype=float)
    try:
        res = torques_from_path(
            robot,
            t,
            task.x,
            task.y,
            initial_heading=task.initial_heading,
            min_speed=task.min_speed,
        )
    except ValueError as exc:
        raise ProblemError(ProblemCode.validation_error, 422, str(exc)) from None
    wl, wr = motor_speeds(res.V, res.omega, robot.gear_ratio, robot.wheel_radius, robot.half_track)
    T = res.motor_torques
    with np.errstate(all="ignore"):
        finite = all(
            np.all(np.isfinite(a))
            for a in (res.psi, res.V, res.omega, res.Vdot, res.omegadot, T, wl * wr)
        )
    if not finite:
        raise ProblemError(
            ProblemCode.validation_error,
            422,
            "the samples give non-finite derivatives (sample times too close together?)",
        )
    ratios: dict[str, float] = {}
    exceeded: list[dict[str, Any]] = []
    if task.limits is not None:
        # the planner's own limit rows (planners.constraints) on the samples' states
        z = np.column_stack([task.x, task.y, res.psi, res.V, res.omega, T])
        values = limit_samples(robot, z)
        for name, limit in task.limits.model_dump(exclude_none=True).items():
            q = BY_LIMIT[name].magnitude(t, z, values)
            ratio = q / float(limit)
            ratios[name] = scalar(ratio.max())
            over = ratio > 1.0
            if over.any():
                exceeded.append(
                    {
                        "limit": name,
                        "value": float(limit),
                        "max_ratio": ratios[name],
                        "samples": int(over.sum()),
                        "intervals": intervals_of(t, over),
                    }
                )
    body = {
        "t": col(t),
        "heading": col(res.psi),
        "v": col(res.V),
        "omega": col(res.omega),
        "acceleration": col(res.Vdot),
        "angular_acceleration": col(res.omegadot),
        "torque_left": col(T[:, 0]),
        "torque_right": col(T[:, 1]),
        "wheel_torque_left": col(res.wheel_torques[:, 0]),
        "wheel_torque_right": col(res.wheel_torques[:, 1]),
        "motor_speed_left": col(wl),
        "motor_speed_right": col(wr),
        "low_speed": np.ascontiguousarray(res.low_speed, dtype=bool),
        "limit_ratios": ratios,
        "within_limits": not exceeded,
        "exceeded": exceeded,
    }
    return body, {}


__all__ = ["InverseTask", "build_inverse_task", "run_inverse", "too_large"]

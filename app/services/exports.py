"""Exports of a plan (docs/exports.md): the task a worker runs for ``POST
/v1/plan/export/{vda5050,ros2}``: the plan as ``POST /v1/plan`` makes it (no currents, no
gains), then the format's messages built from its samples."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.schemas.export import ExportRequest, Ros2ExportRequest, Vda5050ExportRequest
from app.schemas.plan import PlanRequest
from app.services import ros2, vda5050
from app.services.planning import PlanTask, build_plan_task, run_plan
from app.services.profiles import ProfileRegistry
from app.workers.protocol import WorkerConfig


@dataclass(frozen=True)
class ExportTask:
    """What a worker needs for one export (picklable): the plan's task and the request."""

    plan: PlanTask
    request: ExportRequest


def plan_request_of(request: ExportRequest) -> PlanRequest:
    """The ``POST /v1/plan`` request inside an export request."""
    return PlanRequest.model_validate(
        {name: getattr(request, name) for name in PlanRequest.model_fields}
    )


def build_export_task(
    request: ExportRequest,
    max_intervals: int,
    max_samples: int,
    profiles: ProfileRegistry | None = None,
) -> ExportTask:
    """The export's task, checked and bounded like a plan's, with its profile (service
    process)."""
    plan_task = build_plan_task(plan_request_of(request), max_intervals, max_samples, profiles)
    return ExportTask(plan_task, request)


@dataclass(frozen=True)
class Samples:
    """The plan's samples an export reads (each (K,)): time [s], pose [m, m, rad], speeds
    [m/s, rad/s], wheel speeds [rad/s], the torque references at the sample times [N m];
    the waypoint times (N,) [s]."""

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    heading: NDArray[np.float64]
    v: NDArray[np.float64]
    omega: NDArray[np.float64]
    wheel_left: NDArray[np.float64]
    wheel_right: NDArray[np.float64]
    torque_left: NDArray[np.float64]
    torque_right: NDArray[np.float64]
    waypoint_times: NDArray[np.float64]

    @classmethod
    def of(cls, body: dict[str, Any]) -> Samples:
        """From the body of a plan answer (``run_plan``)."""
        tr, tq = body["trajectory"], body["torques"]
        t = np.asarray(tr["t"], dtype=float)

        def at_t(values: Any) -> NDArray[np.float64]:
            # the references are linear between their own times
            ref_t = np.asarray(tq["t"], dtype=float)
            out: NDArray[np.float64] = np.interp(t, ref_t, np.asarray(values, dtype=float))
            return out

        return cls(
            t=t,
            x=np.asarray(tr["x"], dtype=float),
            y=np.asarray(tr["y"], dtype=float),
            heading=np.asarray(tr["heading"], dtype=float),
            v=np.asarray(tr["v"], dtype=float),
            omega=np.asarray(tr["omega"], dtype=float),
            wheel_left=np.asarray(tr["wheel_speed_left"], dtype=float),
            wheel_right=np.asarray(tr["wheel_speed_right"], dtype=float),
            torque_left=at_t(tq["left"]),
            torque_right=at_t(tq["right"]),
            waypoint_times=np.asarray(body["waypoint_times"], dtype=float),
        )


def _summary(body: dict[str, Any]) -> dict[str, Any]:
    return {
        "status": body["status"],
        "message": body["message"],
        "duration": body["duration"],
        "waypoint_times": body["waypoint_times"],
    }


def run_export(
    task: ExportTask, time_limit: float, config: WorkerConfig
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Plan, then build the format's messages (in a worker): the body and statistics."""
    body, stats = run_plan(task.plan, time_limit, config)
    samples = Samples.of(body)
    req = task.request
    out: dict[str, Any]
    if isinstance(req, Vda5050ExportRequest):
        out = vda5050.export(req, task.plan.problem, samples)
    elif isinstance(req, Ros2ExportRequest):
        out = ros2.export(req, samples)
    else:  # pragma: no cover - the routes build one of the two
        raise TypeError(f"no export for {type(req).__name__}")
    out["plan"] = _summary(body)
    out["plan_full"] = body if req.include_plan else None
    out["warnings"] = list(body.get("warnings", [])) + out.get("warnings", [])
    return out, stats

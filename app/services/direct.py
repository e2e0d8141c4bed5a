"""``POST /v1/simulate``: the direct problem (in a worker), optionally with phase currents."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.core.errors import ProblemError, too_large
from app.schemas.common import ProblemCode
from app.schemas.plan import CurrentsOptions
from app.schemas.simulate import SimulateRequest
from app.services import currents as srm
from app.services.columns import col
from app.services.robot import robot_for
from app.workers.protocol import WorkerConfig
from model.direct import simulate
from model.params import RobotParams
from model.srm.drives import motor_speeds_from_states


@dataclass(frozen=True)
class SimulateTask:
    """What a worker needs for one direct simulation (picklable)."""

    robot: RobotParams
    x0: tuple[float, float, float, float, float]
    t: list[float]
    left: list[float]
    right: list[float]
    t_out: list[float] | None
    rtol: float
    currents: CurrentsOptions | None


def snap_tolerance(rtol: float) -> float:
    """``rtol`` rounded to a power of ten: the integrators are compiled and cached per
    tolerance, so the service keeps at most a dozen of them."""
    return float(10.0 ** round(math.log10(rtol)))


def build_simulate_task(request: SimulateRequest, max_samples: int) -> SimulateTask:
    """Check sizes and ranges in the service process; a problem answer if they fail."""
    n = len(request.torques.t)
    if n > max_samples:
        raise too_large(f"{n} torque samples, more than {max_samples}", max_samples, "torques.t")
    if request.t_out is not None:
        if len(request.t_out) > max_samples:
            raise too_large(
                f"{len(request.t_out)} output times, more than {max_samples}",
                max_samples,
                "t_out",
            )
        t0, t1 = request.torques.t[0], request.torques.t[-1]
        if min(request.t_out) < t0 or max(request.t_out) > t1:
            raise ProblemError(
                ProblemCode.validation_error,
                422,
                f"t_out must lie inside the torque samples' span [{t0}, {t1}] s",
                errors=[
                    {
                        "field": "t_out",
                        "loc": ["body", "t_out"],
                        "message": "outside the torque samples' time span",
                        "type": "value_error",
                    }
                ],
            )
    s = request.initial_state
    currents: CurrentsOptions | None
    if request.currents is True:
        currents = CurrentsOptions()
    elif request.currents is False:
        currents = None
    else:
        currents = request.currents
    return SimulateTask(
        robot=robot_for(request.robot),
        x0=(s.x, s.y, s.heading, s.v, s.omega),
        t=list(request.torques.t),
        left=list(request.torques.left),
        right=list(request.torques.right),
        t_out=None if request.t_out is None else sorted(request.t_out),
        rtol=snap_tolerance(request.rtol),
        currents=currents,
    )


def run_simulate(
    task: SimulateTask, time_limit: float, config: WorkerConfig
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Integrate (in a worker): the response body and statistics."""
    del time_limit
    robot = task.robot
    t0 = time.perf_counter()
    ts = np.asarray(task.t, dtype=float)
    torques = np.column_stack([task.left, task.right])
    try:
        res = simulate(
            robot, task.x0, ts, torques, task.t_out, rtol=task.rtol, atol=task.rtol * 1e-2
        )
    except (ValueError, RuntimeError) as exc:
        raise ProblemError(
            ProblemCode.validation_error, 422, f"the simulation failed: {exc}"
        ) from None
    states = res.states
    if not np.all(np.isfinite(states)):
        raise ProblemError(
            ProblemCode.validation_error, 422, "the simulation diverged (non-finite state)"
        )
    wl, wr = motor_speeds_from_states(robot, states)
    sim_seconds = time.perf_counter() - t0
    currents: dict[str, Any] | None = None
    warnings: list[str] = []
    t1 = time.perf_counter()
    if task.currents is not None:
        if res.t.size < 2:
            warnings.append("currents skipped: they need at least two output times")
        else:
            currents, warnings = srm.simulate_currents(
                robot,
                None,
                res.t,
                res.torques[:, 0],
                res.torques[:, 1],
                wl,
                wr,
                task.currents,
                max_duration=config.currents_max_duration,
                max_buckets=config.currents_max_buckets,
                parallel=config.currents_parallel,
            )
    body = {
        "t": col(res.t),
        "x": col(states[:, 0]),
        "y": col(states[:, 1]),
        "heading": col(states[:, 2]),
        "v": col(states[:, 3]),
        "omega": col(states[:, 4]),
        "torque_left": col(res.torques[:, 0]),
        "torque_right": col(res.torques[:, 1]),
        "motor_speed_left": col(wl),
        "motor_speed_right": col(wr),
        "currents": currents,
        "warnings": warnings,
    }
    stats = {"simulate_seconds": sim_seconds, "currents_seconds": time.perf_counter() - t1}
    return body, stats


__all__ = ["SimulateTask", "build_simulate_task", "run_simulate", "too_large"]

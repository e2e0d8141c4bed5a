"""``POST /v1/track``: request -> task (service process); plan if asked, gains, closed and open
loop on the perturbed plant (worker process). The control law is :mod:`tracking`."""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from pydantic import ValidationError

from app.core.errors import ProblemError, too_large
from app.schemas.common import ProblemCode
from app.schemas.plan import PlanRequest
from app.schemas.track import PlanIn, SimulationIn, TrackRequest
from app.services.columns import col, scalar
from app.services.gains import controller_options
from app.services.planning import (
    PlanTask,
    _failure,
    check_envelope,
    resolved_problem,
    run_plan,
)
from app.services.profiles import ProfileRegistry
from app.services.robot import robot_for
from app.services.validation import validation_problem
from app.workers.protocol import WorkerConfig
from model.dynamics import FloatArray
from model.params import PARAM_ORDER, RobotParams
from model.srm import MotorParams
from planners import PlanProblem, plan
from planners.replan import RobotState, replan_body
from tracking import (
    Gains,
    PlantPerturbation,
    Reference,
    RunResult,
    SimulationOptions,
    SrmTorqueLoop,
    closed_loop,
    compute_gains,
    open_loop,
)

log = logging.getLogger("app.track")

#: longest plan the service tracks [s] (the closed loop costs about 0.1-0.2 s per second)
MAX_TRACK_DURATION = 600.0


@dataclass(frozen=True)
class TrackTask:
    """What a worker needs for one tracking run (picklable): the validated request and, for a
    given plan, the planning robot; for a plan request, the planner's problem of it (its
    profile applied in the service process)."""

    request: TrackRequest
    robot: RobotParams | None
    problem: PlanProblem | None = None


def build_track_task(
    request: TrackRequest, max_samples: int, profiles: ProfileRegistry | None = None
) -> TrackTask:
    """Check sizes and resolve a plan request's profile (of ``profiles``) in the service
    process; a problem answer if they fail."""
    robot: RobotParams | None = None
    problem: PlanProblem | None = None
    if request.plan_request is not None:
        problem, _ = resolved_problem(request.plan_request, profiles, ("plan_request",))
    if request.plan is not None:
        n = len(request.plan.trajectory.t)
        if n > max_samples or len(request.plan.torques.t) > max_samples:
            raise too_large(f"{n} plan samples, more than {max_samples}", max_samples, "plan")
        duration = request.plan.trajectory.t[-1]
        if duration > MAX_TRACK_DURATION:
            raise too_large(
                f"the plan lasts {duration:.4g} s, more than {MAX_TRACK_DURATION:.0f} s",
                int(MAX_TRACK_DURATION),
                "plan.trajectory.t",
            )
        robot = robot_for(request.robot)
    return TrackTask(request=request, robot=robot, problem=problem)


def simulation_options(s: SimulationIn) -> SimulationOptions:
    """The tracking package's options of a request's ``simulation``."""
    return SimulationOptions(**s.model_dump())  # every field is the option of the same name


def reference_of(p: PlanIn) -> Reference:
    """The reference of a plan response's trajectory and torques."""
    tr, tq = p.trajectory, p.torques
    states = np.column_stack([tr.x, tr.y, tr.heading, tr.v, tr.omega]).astype(float)
    acc = np.column_stack([tr.acceleration, tr.angular_acceleration]).astype(float)
    return Reference(
        t=np.asarray(tr.t, dtype=float),
        states=states,
        accelerations=acc,
        torque_t=np.asarray(tq.t, dtype=float),
        torques=np.column_stack([tq.left, tq.right]).astype(float),
    )


def _run_out(run: RunResult) -> dict[str, Any]:
    if not (np.all(np.isfinite(run.states)) and np.all(np.isfinite(run.torques))):
        raise ProblemError(
            ProblemCode.validation_error,
            422,
            f"the {run.loop.replace('_', ' ')} simulation diverged (non-finite state); check "
            "that the plan, the robot and the plant are physically plausible",
        )
    s = run.states
    arrival = run.arrival_time if math.isfinite(run.arrival_time) else None
    return {
        "t": col(run.t),
        "x": col(s[:, 0]),
        "y": col(s[:, 1]),
        "heading": col(s[:, 2]),
        "v": col(s[:, 3]),
        "omega": col(s[:, 4]),
        "torque": {"left": col(run.torques[:, 0]), "right": col(run.torques[:, 1])},
        "cross_track_error": col(run.cross_track),
        "along_track_error": col(run.along_track),
        "heading_error": col(run.heading_error),
        "speed_scale": col(run.speed_scale),
        "final_error": scalar(run.final_error),
        "max_cross_track_error": scalar(run.max_cross_track_error),
        "rms_cross_track_error": scalar(run.rms_cross_track_error),
        "saturation_share": scalar(run.saturation_share),
        "clipped_share": scalar(run.clipped_share),
        "max_torque": scalar(run.max_torque),
        "arrival_time": None if arrival is None else scalar(arrival),
        "final_heading_error": scalar(run.final_heading_error),
        "final_speed": scalar(run.final_speed),
        "diverged": bool(run.diverged),
    }


def _gains_out(g: Gains) -> dict[str, Any]:
    return {
        "t": col(g.t),
        "period": scalar(g.period),
        "torque_limit": scalar(g.torque_limit),
        "state_names": list(g.state_names),
        "left": [col(g.gains[:, 0, j]) for j in range(g.gains.shape[2])],
        "right": [col(g.gains[:, 1, j]) for j in range(g.gains.shape[2])],
        "holding_left": [scalar(v) for v in g.holding[0]],
        "holding_right": [scalar(v) for v in g.holding[1]],
    }


def run_track(
    task: TrackTask, time_limit: float, config: WorkerConfig
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Plan (if asked), then gains, closed and open loop (in a worker)."""
    request = task.request
    warnings: list[str] = []
    t0 = time.perf_counter()
    motor: MotorParams | None = None
    if request.plan_request is not None:
        problem = task.problem
        if problem is None:  # a task built without build_track_task
            problem, _ = resolved_problem(request.plan_request, loc=("plan_request",))
        check_envelope(problem, ("plan_request",))
        motor = problem.motor
        result = plan(problem, time_limit=time_limit)
        if not result.status.ok:
            raise _failure(result, time_limit)
        reference = Reference.from_plan(result)
        robot = problem.robot
        limit = problem.resolved().limits.motor_torque
        if reference.duration > MAX_TRACK_DURATION:
            raise too_large(
                f"the plan lasts {reference.duration:.4g} s, more than {MAX_TRACK_DURATION:.0f} s",
                int(MAX_TRACK_DURATION),
                "plan_request",
            )
    else:
        assert request.plan is not None and task.robot is not None
        assert request.motor_torque is not None
        reference = reference_of(request.plan)
        robot = task.robot
        limit = request.motor_torque
        peak = float(np.max(np.abs(reference.torques)))
        if peak > limit * (1 + 1e-6):
            warnings.append(
                f"the plan's torques reach {peak:.4g} N m, above motor_torque {limit:.4g} N m; "
                "the controller saturates them"
            )
    plan_seconds = time.perf_counter() - t0
    try:
        plant = PlantPerturbation(**request.plant.model_dump(exclude_none=True)).apply(robot)
    except ValidationError as exc:
        raise validation_problem(exc.errors(), prefix=("body", "plant")) from None
    copts = controller_options(request.controller)
    sopts = simulation_options(request.simulation)
    steps = ((1.0 + sopts.max_delay) * reference.duration + sopts.settle_time) * copts.rate
    if steps > config.max_samples:
        raise too_large(
            f"the run would have {steps:.0f} samples, more than {config.max_samples}",
            config.max_samples,
            "controller.rate",
        )
    srm_loop: SrmTorqueLoop | None = None
    if sopts.torque_loop == "srm":
        span = (1.0 + sopts.max_delay) * reference.duration + sopts.settle_time
        if span > config.currents_max_duration:
            raise too_large(
                f"with torque_loop 'srm' the closed loop may simulate {span:.4g} s of the drives, "
                f"more than {config.currents_max_duration:.4g} s",
                int(config.currents_max_duration),
                "simulation.torque_loop",
            )
        srm_loop = SrmTorqueLoop(plant, motor)
    t1 = time.perf_counter()
    try:
        with np.errstate(all="ignore"):
            gains = compute_gains(reference, robot, limit, copts)
            t2 = time.perf_counter()
            cl = closed_loop(reference, gains, robot, plant, copts, sopts, torque_loop=srm_loop)
            t3 = time.perf_counter()
            ol = open_loop(reference, plant, limit, sopts.settle_time, gains.period)
            t4 = time.perf_counter()
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
        # numbers the linearisation or the integrators cannot handle (an implausible plan)
        log.warning("tracking raised", exc_info=True)
        raise ProblemError(
            ProblemCode.validation_error,
            422,
            f"tracking failed on this request ({type(exc).__name__}); check that the plan, "
            "the robot and the plant are physically plausible",
        ) from None
    if not np.all(np.isfinite(gains.gains)):
        raise ProblemError(
            ProblemCode.validation_error,
            422,
            "the feedback gains of this plan are not finite; check that the plan is plausible",
        )
    if cl.diverged:
        warnings.append("the closed loop diverged: the position error exceeded 5 m")
    if srm_loop is not None and srm_loop.stats.buckets > 0:
        share = float(np.max(srm_loop.stats.flagged_buckets)) / srm_loop.stats.buckets
        if share > 0.0:
            warnings.append(
                f"the SRM drives could not deliver their torque reference in {share:.2%} of the "
                "0.5 ms buckets (back-EMF at speed or the current limit; see docs/srm.md)"
            )
    body: dict[str, Any] = {
        "plan_duration": scalar(reference.duration),
        "torque_limit": scalar(limit),
        "plant": {name: scalar(getattr(plant, name)) for name in PARAM_ORDER},
        "closed_loop": _run_out(cl),
        "open_loop": _run_out(ol),
        "gains": _gains_out(gains) if request.gains else None,
        "timing": {
            "plan_seconds": plan_seconds,
            "gains_seconds": t2 - t1,
            "closed_loop_seconds": t3 - t2,
            "open_loop_seconds": t4 - t3,
        },
        "warnings": warnings,
    }
    if request.replan_at is not None:
        assert request.plan_request is not None and problem is not None
        assert result.waypoint_times is not None
        t5 = time.perf_counter()
        remaining = max(time_limit - (t5 - t0), 0.1 * time_limit)
        body["replan"] = replan_from_run(
            request.plan_request, problem, result.waypoint_times, cl,
            request.replan_at, remaining, config,
        )  # fmt: skip
        body["timing"]["replan_seconds"] = time.perf_counter() - t5
    stats = {"plan_seconds": plan_seconds, "track_seconds": t4 - t1}
    return body, stats


def replan_from_run(
    request: PlanRequest,
    problem: PlanProblem,
    waypoint_times: FloatArray,
    run: RunResult,
    at: float,
    time_limit: float,
    config: WorkerConfig,
) -> dict[str, Any]:
    """The ``replan`` answer: the tracked state of ``run`` at ``at`` [s] (clipped to the
    run), the POST /v1/plan body that plans the rest of ``request``'s route from it
    (:func:`planners.replan.replan_body`, currents false, no gains) and its plan, or the
    problem document POST /v1/plan answers for that body. The plan itself is solved on
    ``problem`` (the request's profile and overrides already applied: a worker knows no
    profiles) with the same changes."""
    t = float(np.clip(at, run.t[0], run.t[-1]))
    state = RobotState.at(t, run.t, run.states, run.t, run.torques)
    tau = float(np.interp(t, run.t, run.tau))
    public = replan_body(
        request.model_dump(mode="json", exclude_none=True), waypoint_times, tau, state
    )
    public["currents"] = False
    public.pop("gains", None)
    out: dict[str, Any] = {
        "state": {"t": t, "plan_time": tau, **{k: scalar(v) for k, v in asdict(state).items()}},
        "request": public,
        "plan": None,
        "problem": None,
    }
    own = replan_body(problem.model_dump(mode="json"), waypoint_times, tau, state)
    try:
        replanned = PlanProblem.model_validate(own)
        sub = PlanRequest.model_validate(public)
        out["plan"], _ = run_plan(PlanTask(sub, replanned), time_limit, config)
    except ValidationError as exc:
        out["problem"] = validation_problem(exc.errors(), prefix=()).body()
    except ProblemError as exc:
        out["problem"] = exc.body()
    return out


__all__ = ["MAX_TRACK_DURATION", "TrackTask", "build_track_task", "run_track"]

"""``POST /v1/plan``: request -> :class:`planners.PlanProblem`, checked and bounded (service
process, before the queue), and the plan with its torque references and phase currents
(worker process)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import annotated_types
import numpy as np
from pydantic import ValidationError

from app.core.errors import ProblemError, too_large
from app.schemas.common import ProblemCode
from app.schemas.gains import ControllerIn
from app.schemas.plan import CurrentsOptions, PlanRequest, TrajectoryOut
from app.services import currents as srm
from app.services.columns import col, scalar
from app.services.gains import check_gains_size, plan_gains
from app.services.profiles import ProfileRegistry, resolve
from app.services.validation import validation_problem
from app.workers.protocol import WorkerConfig
from planners import PlanProblem, PlanResult, PlanStatus, plan
from planners.checks import path_length
from planners.mesh import mesh_intervals
from planners.problem import LimitBounds, Route

log = logging.getLogger("app.plan")

#: defaults of the settings max_plan_intervals and max_samples (app.core.config)
DEFAULT_MAX_PLAN_INTERVALS = 10_000
DEFAULT_MAX_SAMPLES = 200_000


@dataclass(frozen=True)
class PlanTask:
    """What a worker needs for one plan (picklable): the validated request and the planner's
    problem of it (built and checked in the service process, before the queue, with the
    request's profile applied), and the name of its motor (``currents.motor``)."""

    request: PlanRequest
    problem: PlanProblem
    motor_name: str = ""

    @property
    def currents(self) -> CurrentsOptions | None:
        """The currents options in force (None: no simulation)."""
        c = self.request.currents
        if c is True:
            return CurrentsOptions()
        if c is False:
            return None
        return c

    @property
    def gains(self) -> ControllerIn | None:
        """The controller whose feedback gains are asked for (None: no gains)."""
        g = self.request.gains
        return None if g is None else g.controller


def build_plan_task(
    request: PlanRequest,
    max_intervals: int = DEFAULT_MAX_PLAN_INTERVALS,
    max_samples: int = DEFAULT_MAX_SAMPLES,
    profiles: ProfileRegistry | None = None,
) -> PlanTask:
    """The task of a schema-valid request, in the service process before the queue: its
    profile (of ``profiles``, default the built-in one alone) with its robot, motor and
    limits overrides, the planner's cross-field checks (a 422 at once, e.g. waypoints closer
    than 1 cm or an unknown profile, even when every worker is busy) and the bounds on its
    work (a 413 at once: the planner's mesh over ``max_intervals`` intervals names
    ``waypoints``; a plan that cannot take fewer than ``max_samples`` samples names
    ``sample_period``; gains too large for a fixed duration)."""
    if request.gains is not None and request.duration is not None:
        check_gains_size(request.duration, request.gains.controller.rate)
    problem, motor_name = resolved_problem(request, profiles)
    check_plan_size(problem, max_intervals, max_samples)
    return PlanTask(request=request, problem=problem, motor_name=motor_name)


def check_plan_size(problem: PlanProblem, max_intervals: int, max_samples: int) -> None:
    """413 ``too_large`` unless the planner's work stays within the bounds (see
    :func:`build_plan_task`). The sample count is bounded below by the path length over the
    speed limit (the plan cannot be faster) or the fixed duration."""
    intervals = sum(mesh_intervals(problem))
    if intervals > max_intervals:
        raise too_large(
            f"the route needs {intervals} mesh intervals, more than the limit of "
            f"{max_intervals}; split it into shorter routes",
            max_intervals,
            "waypoints",
        )
    lim = problem.limits
    if problem.duration is not None:
        shortest = problem.duration
    elif lim.speed is not None:
        shortest = path_length(problem) / lim.speed
    else:
        return
    samples = shortest / problem.sample_period
    if samples > max_samples:
        raise too_large(
            f"the plan takes at least {shortest:.4g} s, {samples:.0f} samples of "
            f"{problem.sample_period:.4g} s, more than the limit of {max_samples}; ask for a "
            "longer sample_period",
            max_samples,
            "sample_period",
        )


def resolved_problem(
    request: PlanRequest,
    profiles: ProfileRegistry | None = None,
    loc: tuple[str, ...] = (),
) -> tuple[PlanProblem, str]:
    """The planner's problem of a request with its profile and overrides applied, and the
    name of its motor (a 422 problem for an unknown profile, an invalid robot or motor, a
    missing motor_torque and the planner's cross-field checks, e.g. waypoints closer than
    1 cm; ``loc``: where the request sits in the body, e.g. ``("plan_request",)``). The
    request's :class:`planners.problem.Route` fields are handed over as the validated
    objects they are; only the problem's own checks run on them."""
    found = resolve(request, profiles, ("body", *loc))
    route = {name: getattr(request, name) for name in Route.model_fields}
    try:
        problem = PlanProblem.model_validate(
            {**route, "limits": found.limits, "robot": found.robot, "motor": found.motor}
        )
    except ValidationError as exc:
        raise validation_problem(exc.errors(), prefix=loc) from None
    return problem, found.motor_name


def plan_problem(request: PlanRequest, profiles: ProfileRegistry | None = None) -> PlanProblem:
    """The planner's problem of a request (see :func:`resolved_problem`)."""
    return resolved_problem(request, profiles)[0]


def _lower_bound(name: str) -> float:
    """The smallest value field ``name`` of :class:`planners.problem.LimitBounds` takes."""
    for rule in LimitBounds.model_fields[name].metadata:
        if isinstance(rule, annotated_types.Ge):
            return float(rule.ge)  # type: ignore[arg-type]
    raise KeyError(name)


#: the smallest envelope limits a plan can use (the lower bounds of the limit fields)
_ENVELOPE_FLOORS = {
    name: _lower_bound(name) for name in ("motor_torque", "motor_power", "motor_speed")
}


def check_envelope(problem: PlanProblem, loc: tuple[str, ...] = ()) -> None:
    """With ``limits.motor_envelope``, a 422 ``validation_error`` naming ``motor`` and
    ``limits.motor_envelope`` when the motor's torque-speed envelope at its bus voltage
    leaves a limit below the smallest a plan can use (a motor override that cannot drive,
    e.g. too little bus voltage for its winding resistance). Computes the envelope (memoised
    per motor; 2-7 s for a motor other than the default) so call it in the worker; ``loc``:
    where the request sits in the body)."""
    if not problem.limits.motor_envelope:
        return
    from planners.envelope import envelope_limits

    env = envelope_limits(problem.motor)
    weak = [
        f"{name} {getattr(env, name):.3g} (at least {floor:g} needed)"
        for name, floor in _ENVELOPE_FLOORS.items()
        if not getattr(env, name) >= floor
    ]
    if not weak:
        return
    message = (
        "the motor's torque-speed envelope at its bus voltage leaves no usable limit: "
        + ", ".join(weak)
        + "; check the motor (bus_voltage, phase_resistance, current_limit) or drop "
        "limits.motor_envelope"
    )
    fields = [".".join((*loc, name)) for name in ("motor", "limits.motor_envelope")]
    errors = [
        {"field": f, "loc": ["body", *f.split(".")], "message": message, "type": "value_error"}
        for f in fields
    ]
    raise ProblemError(ProblemCode.validation_error, 422, message, errors=errors)


def _failure(result: PlanResult, time_limit: float) -> ProblemError:
    """The problem answer of a plan without a trajectory."""
    solver = _solver(result, time_limit)
    common: dict[str, Any] = {
        "solver_status": result.status.value,
        "solver_return_status": result.solver.return_status,
    }
    if result.status is PlanStatus.infeasible:
        diag = result.diagnosis
        err = ProblemError(
            ProblemCode.infeasible,
            422,
            diag.message if diag else result.message,
            diagnosis=(
                {
                    "message": diag.message,
                    "culprits": list(diag.culprits),
                    "suggestions": dict(diag.suggestions),
                }
                if diag
                else None
            ),
            **common,
        )
    elif result.status is PlanStatus.time_limit:
        err = ProblemError(
            ProblemCode.solver_time_limit,
            422,
            f"the solver did not finish within the time limit of {time_limit:.4g} s; "
            "ask for a longer time_limit (up to the server's cap) or simplify the request",
            time_limit=time_limit,
            **common,
        )
    else:
        err = ProblemError(
            ProblemCode.solver_failure,
            422,
            f"the solver stopped without a solution ({result.solver.return_status})",
            **common,
        )
    err.stats = {"solver_status": result.status.value, "solve_seconds": solver["solve_seconds"]}
    return err


def _solver(result: PlanResult, time_limit: float) -> dict[str, Any]:
    s = result.solver
    return {
        "name": s.name,
        "return_status": s.return_status,
        "iterations": int(s.iterations),
        "build_seconds": float(s.build_seconds),
        "solve_seconds": float(s.solve_seconds),
        "cached": bool(s.cached),
        "solves": int(s.solves),
        "refinements": int(s.refinements),
        "time_limit": float(time_limit),
    }


def run_plan(
    task: PlanTask, time_limit: float, config: WorkerConfig
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Solve (in a worker): the response body and statistics, or raise a problem."""
    t0 = time.perf_counter()
    problem = task.problem
    check_envelope(problem)
    try:
        result = plan(problem, time_limit=time_limit)
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
        # numbers the planner cannot handle (e.g. an extreme robot); logged for inspection
        log.warning("planner raised", exc_info=True)
        err = ProblemError(
            ProblemCode.solver_failure,
            422,
            f"the planner failed on this request ({type(exc).__name__}); check that the "
            "robot and limits are physically plausible",
            solver_status=PlanStatus.solver_failure.value,
        )
        err.stats = {"solver_status": PlanStatus.solver_failure.value}
        raise err from None
    plan_seconds = time.perf_counter() - t0
    if not result.status.ok:
        raise _failure(result, time_limit)
    traj, torques, ver = result.trajectory, result.torques, result.verification
    assert traj is not None and torques is not None and ver is not None
    assert result.duration is not None and result.waypoint_times is not None
    if traj.t.size > config.max_samples:
        raise too_large(
            f"the plan has {traj.t.size} samples, more than the limit of {config.max_samples}; "
            "ask for a longer sample_period",
            config.max_samples,
            "sample_period",
        )
    gains: dict[str, Any] | None = None
    gains_seconds = 0.0
    if task.gains is not None:
        t1 = time.perf_counter()
        gains = plan_gains(
            result, result.problem.robot, result.problem.limits, task.gains, config.max_samples
        )
        gains_seconds = time.perf_counter() - t1
    warnings: list[str] = []
    currents: dict[str, Any] | None = None
    t1 = time.perf_counter()
    options = task.currents
    if options is not None:
        currents, warnings = srm.simulate_currents(
            problem.robot,
            problem.motor,
            traj.t,
            torques.left,
            torques.right,
            traj.motor_speed_left,
            traj.motor_speed_right,
            options,
            max_duration=config.currents_max_duration,
            max_buckets=config.currents_max_buckets,
            parallel=config.currents_parallel,
            motor_name=task.motor_name or None,
        )
    currents_seconds = time.perf_counter() - t1
    body: dict[str, Any] = {
        "status": result.status.value,
        "message": result.message,
        "duration": scalar(result.duration),
        "waypoint_times": col(result.waypoint_times),
        "objective_value": (
            None if result.objective_value is None else scalar(result.objective_value)
        ),
        "trajectory": {name: col(getattr(traj, name)) for name in TrajectoryOut.model_fields},
        "torques": {"t": col(torques.t), "left": col(torques.left), "right": col(torques.right)},
        "currents": currents,
        "verification": {
            "limit_ratios": {k: scalar(v) for k, v in ver.limit_ratios.items()},
            "dense_limit_ratios": {k: scalar(v) for k, v in ver.dense_limit_ratios.items()},
            "resim_final_error": scalar(ver.resim_final_error),
            "resim_max_waypoint_error": scalar(ver.resim_max_waypoint_error),
            "max_heading_error": scalar(ver.max_heading_error),
            "max_stop_speed": scalar(ver.max_stop_speed),
        },
        "solver": _solver(result, time_limit),
        "mesh": [int(n) for n in result.mesh],
        "gains": gains,
        "timing": {
            "plan_seconds": plan_seconds,
            "currents_seconds": currents_seconds,
            "gains_seconds": gains_seconds,
        },
        "warnings": warnings,
    }
    stats = {
        "solver_status": result.status.value,
        "solve_seconds": float(result.solver.solve_seconds),
        "plan_seconds": plan_seconds,
        "currents_seconds": currents_seconds,
        "gains_seconds": gains_seconds,
    }
    return body, stats

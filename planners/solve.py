"""Plan a torque-bounded optimal trajectory through waypoints (the planner's entry point).

Steps: mesh from segment length and turning -> initial guess (:mod:`planners.guess`) ->
solve the cached transcription (:mod:`planners.transcription`) with IPOPT -> check every limit
on a dense grid between the mesh points and refine the segments where a limit is exceeded by
more than ``DENSE_TOLERANCE`` -> sample, compute the torque references by the inverse dynamics
of :mod:`model` and verify them by an open-loop re-simulation. Infeasible requests are
diagnosed by re-solving with one constraint family relaxed at a time.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from model.direct import simulate_fixed_step
from model.dynamics import FloatArray, wheel_speeds
from model.srm import envelope_torque
from planners.bounds import (
    Bounds,
    guess_energy,
    initial_decision,
    nlp_bounds,
    nlp_parameters,
)
from planners.checks import (
    DENSE_TOLERANCE,
    dense_check,
    drift_contributions,
    drift_tolerance,
    inconsistent_segments,
    limit_ratios,
    limit_values,
    open_loop_drift,
    sample_times,
    sampled,
    torque_samples,
)
from planners.collocation import DEGREE
from planners.constraints import NZ
from planners.guess import PathGuess, initial_guess
from planners.mesh import (
    MAX_INTERVALS,
    active_families,
    bucket,
    mesh_intervals,
    mesh_limited_segments,
    segments_holding_half,
)
from planners.problem import PlanProblem
from planners.result import (
    Diagnosis,
    PlanResult,
    PlanStatus,
    SolverInfo,
    TorqueReferences,
    Trajectory,
    Verification,
)
from planners.sampling import Solution
from planners.transcription import DEFAULT_CACHE, Layout, Transcription, TranscriptionCache

MAX_REFINEMENTS = 3
DEFAULT_TIME_LIMIT = 60.0


_STATUS = {
    "Solve_Succeeded": PlanStatus.optimal,
    "Solved_To_Acceptable_Level": PlanStatus.acceptable,
    "Infeasible_Problem_Detected": PlanStatus.infeasible,
    "Maximum_Iterations_Exceeded": PlanStatus.iteration_limit,
    "Maximum_WallTime_Exceeded": PlanStatus.time_limit,
    "Maximum_CpuTime_Exceeded": PlanStatus.time_limit,
}


@dataclass
class _Run:
    status: PlanStatus
    return_status: str
    w: FloatArray
    f: float
    iterations: int
    seconds: float
    lam_g: FloatArray | None = None


def _solve_once(
    tr: Transcription, w0: FloatArray, b: Bounds, q: FloatArray, deadline: float
) -> _Run:
    tr.deadline[0] = deadline
    t0 = time.perf_counter()
    res = tr.solver(x0=w0, p=q, lbx=b.lbw, ubx=b.ubw, lbg=b.lbg, ubg=b.ubg)
    seconds = time.perf_counter() - t0
    tr.solves += 1
    stats = tr.solver.stats()
    rs = str(stats.get("return_status", "unknown"))
    status = _STATUS.get(rs, PlanStatus.solver_failure)
    if rs == "User_Requested_Stop" and time.perf_counter() > deadline:
        status = PlanStatus.time_limit
    w = np.asarray(res["x"], dtype=float).ravel()
    if status.ok and not np.all(np.isfinite(w)):
        status = PlanStatus.solver_failure
    lam_g = np.asarray(res["lam_g"], dtype=float).ravel()
    return _Run(status, rs, w, float(res["f"]), int(stats.get("iter_count", 0)), seconds, lam_g)


def _guess_from_solution(sol: Solution) -> PathGuess:
    t = sol.dense_times(4)
    z, _ = sol.evaluate(t)
    c = [z[:, i] for i in range(NZ)]
    return PathGuess(t, c[0], c[1], c[2], c[3], c[4], c[5], c[6], sol.waypoint_times)


def _guess_from_result(prev: PlanResult) -> PathGuess | None:
    tr, tq = prev.trajectory, prev.torques
    if tr is None or tq is None or prev.waypoint_times is None:
        return None
    return PathGuess(
        tr.t,
        tr.x,
        tr.y,
        tr.heading,
        tr.v,
        tr.omega,
        tq.left,
        tq.right,
        waypoint_times=np.asarray(prev.waypoint_times),
    )


@dataclass
class _Outcome:
    run: _Run
    sol: Solution | None
    layout: Layout
    cached: bool
    build_seconds: float
    refinements: int
    dense: dict[str, float]
    solves: int
    solve_seconds: float
    iterations: int


def _drifting_segments(problem: PlanProblem, sol: Solution) -> set[int]:
    """Segments to refine when the plan's open-loop drift (:func:`planners.checks.
    open_loop_drift`) exceeds :func:`planners.checks.drift_tolerance`: the largest
    contributors to it (see :func:`planners.checks.drift_contributions`) that together hold
    at least half of the estimate."""
    if open_loop_drift(problem, sol) <= drift_tolerance(problem):
        return set()
    d = drift_contributions(problem, sol)
    per_seg = np.bincount(
        sol.layout.segment_of_interval(), weights=d, minlength=sol.layout.n_segments
    )
    return segments_holding_half(per_seg, 0.0)


def _optimise(
    problem: PlanProblem,
    guess: PathGuess,
    intervals: tuple[int, ...],
    *,
    w_time: float,
    w_energy: float,
    use_duration: bool,
    deadline: float,
    cache: TranscriptionCache,
    use_corridor: bool = True,
    torque_scale: float = 1.0,
    refine: bool = True,
    refine_gain: bool = True,
) -> _Outcome:
    """Solve on ``intervals``, check, and refine up to MAX_REFINEMENTS times.

    A refinement doubles the intervals of the segments that fail the dense limit check, the
    drift estimate or the kinematic consistency check (required), or, with ``refine_gain``,
    of those whose mesh holds the objective (duration or torque-squared integral) back by
    more than MESH_GAIN_TOLERANCE of it (optional: a worse result gives way to the checked
    plan before it).
    ``refine=False`` solves once.
    """
    psi_wp = np.interp(guess.waypoint_times, guess.t, guess.psi)
    build_s = 0.0
    cached_all = True
    solves, solve_s, iters = 0, 0.0, 0
    refinements = 0
    families = active_families(problem, use_corridor=use_corridor)
    # the mesh term's scale stays the first guess's, so that a repeat starting on the refined
    # mesh solves the same NLP as this call's last solve
    tau_ref = np.diff(guess.waypoint_times)
    energy_ref = guess_energy(problem, guess)
    best: _Outcome | None = None  # the last plan that passed every check (see below)

    def merit(sol: Solution) -> float:
        """The objective proper of this call's solves: duration, or torque-squared integral."""
        return sol.duration if w_time > 0.0 else _energy_value(problem, sol)

    def kept(plan_: _Outcome) -> _Outcome:
        """``plan_`` with the counters of every solve of this call."""
        return dataclasses.replace(
            plan_,
            refinements=refinements,
            solves=solves,
            solve_seconds=solve_s,
            iterations=iters,
            build_seconds=build_s,
            cached=cached_all,
        )

    while True:
        layout = Layout(intervals, families)
        tr, cached = cache.get(layout)
        if not cached:
            build_s += tr.build_seconds
            cached_all = False
        q = nlp_parameters(problem, layout, w_time, w_energy, tau_ref, energy_ref)
        b = nlp_bounds(
            problem,
            layout,
            psi_wp,
            use_duration=use_duration,
            use_corridor=use_corridor,
            torque_scale=torque_scale,
        )
        w0 = np.clip(initial_decision(layout, guess), b.lbw, b.ubw)
        run = _solve_once(tr, w0, b, q, deadline)
        solves += 1
        solve_s += run.seconds
        iters += run.iterations
        sol = Solution.from_w(layout, run.w) if run.status.ok else None
        dense: dict[str, float] = {}
        bad: set[int] = set()
        if sol is not None:
            dense, bad = dense_check(problem, sol)
            bad |= _drifting_segments(problem, sol)
            bad |= inconsistent_segments(problem, sol)
        out = _Outcome(
            run, sol, layout, cached_all, build_s, refinements, dense, solves, solve_s, iters
        )

        if best is not None and best.sol is not None:
            # ``best`` is the last plan that passed every check, refined for optimality alone:
            # keep it if this one is worse, or still fails a check with no refinement left.
            # The objective proper is compared (the duration, or the torque-squared integral),
            # not IPOPT's: the mesh term differs from mesh to mesh.
            worse = sol is None or merit(sol) > merit(best.sol)
            if worse or (bad and (not refine or refinements >= MAX_REFINEMENTS)):
                return kept(best)
        if sol is None or not refine or refinements >= MAX_REFINEMENTS:
            return out
        if not bad and refine_gain and run.lam_g is not None:
            bad = mesh_limited_segments(layout, run.lam_g, run.w, q, merit(sol))
            best = out if bad else None
        if not bad:
            return out
        new = tuple(
            bucket(min(2 * n, MAX_INTERVALS)) if k in bad else n for k, n in enumerate(intervals)
        )
        if new == intervals:
            # nothing left to refine: a plan failing a check gives way to the checked one
            return kept(best) if best is not None and best is not out else out
        intervals = new
        guess = _guess_from_solution(sol)
        refinements += 1


def _objective_value(problem: PlanProblem, sol: Solution) -> float:
    """The objective proper, without the NLP's torque-rate regularisation and mesh term.

    Minimum time: the duration [s]. With a fixed duration (objective ``energy``, or ``time``
    with a ``duration``, both minimise the copper-loss proxy): int (T_L^2 + T_R^2) dt /
    T_max^2 [s], exact for the torques linear on each interval,
    sum_j h_j (a_j^2 + a_j b_j + b_j^2) / 3 with a_j, b_j the torques at its mesh points.
    """
    if problem.duration is None:
        return sol.duration
    return _energy_value(problem, sol)


def _energy_value(problem: PlanProblem, sol: Solution) -> float:
    """int (T_L^2 + T_R^2) dt / T_max^2 [s] of ``sol``, exact for its linear torques."""
    T = sol.Z[::DEGREE, 5:7]
    a, b = T[:-1], T[1:]
    integral = float(np.sum(sol.h[:, None] * (a * a + a * b + b * b)) / 3.0)
    return integral / problem.limits.motor_torque**2


def _build_result(problem: PlanProblem, out: _Outcome, message: str) -> PlanResult:
    sol = out.sol
    assert sol is not None
    robot = problem.robot
    t = sample_times(sol.duration, problem.sample_period)
    z, zdot = sampled(problem, sol, t)
    T = torque_samples(problem, sol, t)
    wl, wr = wheel_speeds(z.T, robot.vector())
    wl, wr = np.asarray(wl, dtype=float), np.asarray(wr, dtype=float)
    traj = Trajectory(
        t=t,
        x=z[:, 0],
        y=z[:, 1],
        heading=z[:, 2],
        v=z[:, 3],
        omega=z[:, 4],
        acceleration=zdot[:, 3],
        angular_acceleration=zdot[:, 4],
        wheel_speed_left=wl,
        wheel_speed_right=wr,
        motor_speed_left=robot.gear_ratio * wl,
        motor_speed_right=robot.gear_ratio * wr,
    )
    vals = limit_values(problem, z)
    vals[:, 0:2] = T
    ratios = limit_ratios(problem, vals)
    if problem.limits.motor_envelope:
        wm = np.column_stack([traj.motor_speed_left, traj.motor_speed_right])
        cap = envelope_torque(problem.motor, wm, np.sign(T))
        ratios["motor_envelope"] = float(np.max(np.abs(T) / np.maximum(cap, 1e-12)))
    wpt_times = sol.waypoint_times
    # open-loop re-simulation of the returned torque samples (linear interpolation)
    x0 = z[0, :5]
    sim = simulate_fixed_step(robot, x0, t, T, t_out=wpt_times)
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    err = np.linalg.norm(sim.states[:, 0:2] - pts, axis=1)
    zw, _ = sol.evaluate(wpt_times)
    head_err = [
        abs(zw[k, 2] - w.heading) % (2 * math.pi)
        for k, w in enumerate(problem.waypoints)
        if w.heading is not None
    ]
    head_err = [min(e, 2 * math.pi - e) for e in head_err]
    stop_v = [max(abs(zw[k, 3]), abs(zw[k, 4])) for k, w in enumerate(problem.waypoints) if w.stop]
    ver = Verification(
        limit_ratios=ratios,
        dense_limit_ratios=out.dense,
        resim_final_error=float(err[-1]),
        resim_max_waypoint_error=float(err.max()),
        max_heading_error=float(max(head_err, default=0.0)),
        max_stop_speed=float(max(stop_v, default=0.0)),
    )
    return PlanResult(
        status=out.run.status,
        message=message,
        solver=_solver_info(out),
        mesh=list(out.layout.intervals),
        duration=sol.duration,
        waypoint_times=wpt_times,
        objective_value=_objective_value(problem, sol),
        trajectory=traj,
        torques=TorqueReferences(t=t, left=T[:, 0], right=T[:, 1]),
        verification=ver,
    )


def _solver_info(out: _Outcome) -> SolverInfo:
    return SolverInfo(
        name="ipopt",
        return_status=out.run.return_status,
        iterations=out.iterations,
        build_seconds=out.build_seconds,
        solve_seconds=out.solve_seconds,
        cached=out.cached,
        solves=out.solves,
        refinements=out.refinements,
    )


def _diagnose(
    problem: PlanProblem,
    guess: PathGuess,
    intervals: tuple[int, ...],
    deadline: float,
    cache: TranscriptionCache,
    w_time: float,
    w_energy: float,
) -> Diagnosis:
    """Re-solve with one constraint family relaxed at a time; report what restores feasibility."""
    culprits: list[str] = []
    sugg: dict[str, str] = {}

    def relaxed(**kw: Any) -> _Outcome:
        args: dict[str, Any] = {"w_time": w_time, "w_energy": w_energy, "use_duration": True}
        args.update(kw)
        return _optimise(
            problem, guess, intervals, deadline=deadline, cache=cache, refine=False, **args
        )

    if problem.duration is not None:
        out = relaxed(w_time=1.0, w_energy=0.0, use_duration=False)
        if out.run.status.ok and out.sol is not None:
            tmin = out.sol.duration
            if tmin > problem.duration:
                culprits.append("duration")
                sugg["duration"] = (
                    f"the minimum time with these limits is {tmin:.4g} s; "
                    f"the requested duration {problem.duration:.4g} s is too short"
                )
    if problem.corridor is not None:
        out = relaxed(use_corridor=False)
        if out.run.status.ok and out.sol is not None:
            culprits.append("corridor")
            sugg["corridor"] = (
                f"feasible without the corridor of {problem.corridor:.4g} m; that plan "
                "needs a wider corridor or a longer duration"
            )
    for scale in (2.0, 4.0):
        out = relaxed(torque_scale=scale)
        if out.run.status.ok:
            culprits.append("limits.motor_torque")
            sugg["limits.motor_torque"] = (
                f"feasible with motor_torque x{scale:g} "
                f"= {problem.limits.motor_torque * scale:.4g} N m"
            )
            break
    if culprits:
        msg = "infeasible: relaxing " + " or ".join(culprits) + " makes the request feasible"
    else:
        msg = (
            "infeasible: no single relaxation of duration, corridor or torque restored feasibility"
        )
    return Diagnosis(message=msg, culprits=culprits, suggestions=sugg)


def plan(
    problem: PlanProblem,
    *,
    time_limit: float = DEFAULT_TIME_LIMIT,
    warm_start: PlanResult | None = None,
    cache: TranscriptionCache | None = None,
    diagnose: bool = True,
) -> PlanResult:
    """Solve ``problem``; never raises for "no solution" (see :class:`PlanResult`).

    Args:
        problem: validated planning problem.
        time_limit: wall-time limit for all solves of this call [s].
        warm_start: a previous result whose trajectory seeds the initial guess.
        cache: solver cache (the process-wide default when None).
        diagnose: on failure, spend extra solves to find the constraint to relax.
    """
    cache = cache or DEFAULT_CACHE
    deadline = time.perf_counter() + time_limit
    problem = problem.resolved()
    guess = (_guess_from_result(warm_start) if warm_start is not None else None) or initial_guess(
        problem
    )
    initial = mesh_intervals(problem)
    hint_key = problem.model_dump_json()
    hint = cache.mesh_hint(hint_key)
    intervals = hint or initial
    fixed = problem.duration is not None
    w_time, w_energy = (0.0, 1.0) if fixed else (1.0, 0.0)
    out = _optimise(
        problem,
        guess,
        intervals,
        w_time=w_time,
        w_energy=w_energy,
        use_duration=fixed,
        deadline=deadline,
        cache=cache,
        # a remembered mesh is where the same request's refinement ended: do not try again
        # the optional refinements for optimality that it already settled
        refine_gain=hint is None,
    )
    if out.run.status.ok and out.sol is not None:
        cache.remember_mesh(hint_key, out.layout.intervals)
        msg = "optimal" if out.run.status is PlanStatus.optimal else "solved to acceptable level"
        over = {k: v for k, v in out.dense.items() if v > 1 + DENSE_TOLERANCE}
        if over:
            worst = ", ".join(f"{k} x{v:.4f}" for k, v in sorted(over.items()))
            msg = f"between mesh points after refinement the plan still exceeds: {worst}"
            out.run.status = PlanStatus.acceptable
        return _build_result(problem, out, msg)
    diagnosis = None
    if out.run.status in (PlanStatus.infeasible, PlanStatus.solver_failure) and diagnose:
        diagnosis = _diagnose(problem, guess, intervals, deadline, cache, w_time, w_energy)
        status: PlanStatus = PlanStatus.infeasible if diagnosis.culprits else out.run.status
    else:
        status = out.run.status
    return PlanResult(
        status=status,
        message=diagnosis.message if diagnosis else f"solver stopped: {out.run.return_status}",
        solver=_solver_info(out),
        mesh=list(out.layout.intervals),
        diagnosis=diagnosis,
    )

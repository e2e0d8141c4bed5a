"""Plan a torque-bounded optimal trajectory through waypoints (the planner's entry point).

Steps: mesh from segment length and turning -> initial guess (:mod:`planners.guess`) ->
solve the cached transcription (:mod:`planners.transcription`) with IPOPT -> check every limit
on a dense grid between the mesh points and refine the segments where a limit is exceeded by
more than ``DENSE_TOLERANCE`` -> sample, compute the torque references by the inverse dynamics
of :mod:`model` and verify them by an open-loop re-simulation. Infeasible requests are
diagnosed by re-solving with one constraint family relaxed at a time.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from model.direct import simulate
from model.dynamics import FloatArray, state_derivative, wheel_speeds, wheel_torques_for
from planners.constraints import LIMIT_ROWS, NZ, limit_function
from planners.guess import PathGuess, initial_guess
from planners.problem import PlanProblem
from planners.references import bounded_projection, hat_loads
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
from planners.transcription import (
    DEFAULT_CACHE,
    FAMILIES,
    Layout,
    Transcription,
    TranscriptionCache,
)

MIN_INTERVALS = 4
MAX_INTERVALS = 64
METRES_PER_INTERVAL = 0.75
RADIANS_PER_INTERVAL = math.pi / 8
INTERVAL_BUCKETS = (4, 5, 6, 8, 10, 12, 14, 16, 20, 24, 28, 32, 40, 48, 56, 64)
DENSE_TOLERANCE = 1e-3  # relative excess over a limit that triggers refinement
#: the NLP imposes the point limits tightened by this fraction, so that the polynomials
#: between collocation points (and the torques of eq. 15 on them) stay within DENSE_TOLERANCE
LIMIT_MARGIN = 1e-3
MAX_REFINEMENTS = 3
FREE_RAMP_TIME = 1e-3  # s: a rate limit this fast counts as "no rate limit" at the ends
REG_WEIGHT = 1e-3
DEFAULT_TIME_LIMIT = 60.0
REFERENCE_OVERSAMPLING = 16  # fine-grid points per output sample for the projection


def active_families(problem: PlanProblem, *, use_corridor: bool = True) -> tuple[str, ...]:
    """The optional constraint families of :data:`FAMILIES` this problem needs."""
    lim = problem.limits
    present = {
        "motor_speed": lim.motor_speed is not None,
        "motor_power": lim.motor_power is not None,
        "lateral_acceleration": lim.lateral_acceleration is not None,
        "corridor": problem.corridor is not None and use_corridor,
    }
    return tuple(f for f in FAMILIES if present[f])


def _bucket(n: int) -> int:
    for b in INTERVAL_BUCKETS:
        if b >= n:
            return b
    return INTERVAL_BUCKETS[-1]


def mesh_intervals(problem: PlanProblem) -> tuple[int, ...]:
    """Intervals per segment: 2 + length / 0.75 m + turning / (pi/8), bucketed, in [4, 64].

    Turning of a segment is half the heading change at each of its ends (chord directions,
    or the given headings at the ends).
    """
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    d = np.diff(pts, axis=0)
    length = np.linalg.norm(d, axis=1)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(ang))))  # at interior waypoints
    out = []
    for k in range(len(length)):
        t_in = turn[k - 1] / 2 if k > 0 else 0.0
        t_out = turn[k] / 2 if k < len(turn) else 0.0
        if k == 0 and problem.waypoints[0].heading is not None:
            t_in = abs(float(np.angle(np.exp(1j * (ang[0] - problem.waypoints[0].heading)))))
        if k == len(length) - 1 and problem.waypoints[-1].heading is not None:
            t_out = abs(float(np.angle(np.exp(1j * (problem.waypoints[-1].heading - ang[-1])))))
        n = 2 + length[k] / METRES_PER_INTERVAL + (t_in + t_out) / RADIANS_PER_INTERVAL
        out.append(_bucket(int(min(max(math.ceil(n), MIN_INTERVALS), MAX_INTERVALS))))
    return tuple(out)


@dataclass
class _Bounds:
    lbw: FloatArray
    ubw: FloatArray
    lbg: FloatArray
    ubg: FloatArray


def _inf(v: float | None) -> float:
    return math.inf if v is None else float(v)


def _bounds(
    problem: PlanProblem,
    layout: Layout,
    psi_guess: FloatArray,
    *,
    use_duration: bool,
    use_corridor: bool = True,
    torque_scale: float = 1.0,
) -> _Bounds:
    lim = problem.limits
    P, N, S = layout.n_points, layout.n_intervals, layout.n_segments
    keep = 1.0 - LIMIT_MARGIN
    tmax = lim.motor_torque * torque_scale * keep
    v_hi = _inf(lim.speed) * keep
    v_lo = -v_hi if problem.allow_reverse else 0.0
    om = _inf(lim.angular_speed) * keep
    lz = np.tile([-np.inf, -np.inf, -np.inf, v_lo, -om, -tmax, -tmax], (P, 1))
    uz = np.tile([np.inf, np.inf, np.inf, v_hi, om, tmax, tmax], (P, 1))
    bp = layout.boundary_points()
    rate = lim.torque_rate
    free_ends = lim.motor_torque / rate < FREE_RAMP_TIME
    for k, wpt in enumerate(problem.waypoints):
        i = int(bp[k])
        lz[i, 0:2] = uz[i, 0:2] = (wpt.x, wpt.y)
        if wpt.heading is not None:
            target = wpt.heading + 2 * math.pi * round((psi_guess[k] - wpt.heading) / (2 * math.pi))
            lz[i, 2] = uz[i, 2] = target
        if wpt.stop or k in (0, S):
            lz[i, 3:5] = uz[i, 3:5] = 0.0
        if k in (0, S) and not free_ends:
            lz[i, 5:7] = uz[i, 5:7] = 0.0
    lu = np.full((N, 2), -rate)
    uu = np.full((N, 2), rate)
    lbw = layout.pack(lz, lu, np.full(N, 1e-4), np.full(S, 1e-3))
    ubw = layout.pack(uz, uu, np.full(N, 1e3), np.full(S, 1e4))

    n_def = layout.n_defects
    W, Pw, alat = (
        _inf(v) * keep for v in (lim.motor_speed, lim.motor_power, lim.lateral_acceleration)
    )
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    seg_pt = layout.segment_of_point()
    cw = _inf(problem.corridor) if use_corridor else math.inf
    magnitude = {"motor_speed": (W, W), "motor_power": (Pw, Pw), "lateral_acceleration": (alat,)}
    lo_cols: list[FloatArray] = []
    hi_cols: list[FloatArray] = []
    for fam in layout.families:
        for bnd in magnitude.get(fam, ()):
            lo_cols.append(np.full(P, -bnd))
            hi_cols.append(np.full(P, bnd))
    if "corridor" in layout.families:
        lo_cols += [np.full(P, -cw), np.full(P, -cw)]
        hi_cols += [np.full(P, cw), seg_len[seg_pt] + cw]
    lo_rows = np.column_stack(lo_cols).ravel() if lo_cols else np.zeros(0)
    hi_rows = np.column_stack(hi_cols).ravel() if hi_cols else np.zeros(0)
    if use_duration and problem.duration is not None:
        dur_lo = dur_hi = problem.duration
    else:
        dur_lo, dur_hi = 0.0, math.inf
    mesh_lo = np.tile([0.0, -np.inf], N)
    mesh_hi = np.tile([np.inf, 0.0], N)
    lbg = np.concatenate([np.zeros(n_def), lo_rows, mesh_lo, np.zeros(S), [dur_lo]])
    ubg = np.concatenate([np.zeros(n_def), hi_rows, mesh_hi, np.zeros(S), [dur_hi]])
    return _Bounds(lbw, ubw, lbg, ubg)


def _parameters(problem: PlanProblem, w_time: float, w_energy: float) -> FloatArray:
    lim = problem.limits
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    u_scale = lim.motor_torque / 0.05
    return np.concatenate(
        [
            problem.robot.vector(),
            pts.ravel(),
            [lim.motor_torque, w_time, w_energy, REG_WEIGHT, u_scale],
        ]
    )


def _initial_w(layout: Layout, guess: PathGuess) -> FloatArray:
    """Decision vector from a guess: each segment's points at the guess's own times."""
    seg_int = layout.segment_of_interval()
    tau = np.diff(guess.waypoint_times)
    from planners.collocation import radau_points

    c = radau_points()
    times = [np.array([0.0])]
    for j in range(layout.n_intervals):
        k = int(seg_int[j])
        j0 = j - int(np.sum(layout.intervals[:k]))
        base = guess.waypoint_times[k] + tau[k] * (j0 + c[1:]) / layout.intervals[k]
        times.append(base)
    Zg = guess.at(np.concatenate(times))
    h = tau[seg_int] / np.asarray(layout.intervals)[seg_int]
    T_end = Zg[3::3, 5:7]
    T_start = Zg[0:-1:3, 5:7]
    U = (T_end - T_start) / h[:, None]
    return layout.pack(Zg, U, h)


_STATUS = {
    "Solve_Succeeded": PlanStatus.optimal,
    "Solved_To_Acceptable_Level": PlanStatus.acceptable,
    "Infeasible_Problem_Detected": PlanStatus.infeasible,
    "Restoration_Failed": PlanStatus.infeasible,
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


def _solve_once(
    tr: Transcription, w0: FloatArray, b: _Bounds, q: FloatArray, deadline: float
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
    return _Run(status, rs, w, float(res["f"]), int(stats.get("iter_count", 0)), seconds)


def _limit_values(problem: PlanProblem, z: FloatArray) -> FloatArray:
    """Rows of :data:`LIMIT_ROWS` at states z (K, 7), shape (K, 9)."""
    return np.asarray(limit_function()(z.T, problem.robot.vector()), dtype=float).T


def _limit_ratios(problem: PlanProblem, values: FloatArray) -> dict[str, float]:
    lim = problem.limits.model_dump()
    ratios: dict[str, float] = {}
    for r, (_, field) in enumerate(LIMIT_ROWS):
        bound = lim.get(field)
        if bound is None:
            continue
        ratios[field] = max(ratios.get(field, 0.0), float(np.max(np.abs(values[:, r])) / bound))
    return ratios


def _reference_torques(problem: PlanProblem, z: FloatArray, zdot: FloatArray) -> FloatArray:
    """Motor-side torques (K, 2) from eq. (15) on sampled states and their derivatives."""
    robot = problem.robot
    M = wheel_torques_for(robot, z[:, :5], zdot[:, 3:5])
    return M / (robot.gear_efficiency * robot.gear_ratio)


def _sampled(problem: PlanProblem, sol: Solution, t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(z, zdot) at ``t`` from the polynomials; at t = 0 zdot comes from eq. (9)."""

    def f(z: FloatArray) -> FloatArray:
        return state_derivative(problem.robot, z[:, :5], z[:, 5:7])

    return sol.evaluate_consistent(t, f)


def _dense_check(problem: PlanProblem, sol: Solution) -> tuple[dict[str, float], set[int]]:
    """Dense limit ratios and the segments where a limit is exceeded beyond tolerance.

    The grid is the union of 12 points per mesh interval and the output sample times."""
    t = np.union1d(sol.dense_times(), sample_times(sol.duration, problem.sample_period))
    z, zdot = _sampled(problem, sol, t)
    vals = _limit_values(problem, z)
    vals[:, 0:2] = _reference_torques(problem, z, zdot)
    ratios = _limit_ratios(problem, vals)
    lim = problem.limits.model_dump()
    bad: set[int] = set()
    j = np.clip(np.searchsorted(sol.t_start, t, side="right") - 1, 0, sol.h.size - 1)
    seg = sol.layout.segment_of_interval()[j]
    for r, (_, field) in enumerate(LIMIT_ROWS):
        bound = lim.get(field)
        if bound is None:
            continue
        over = np.abs(vals[:, r]) > bound * (1 + DENSE_TOLERANCE)
        bad.update(int(s) for s in np.unique(seg[over]))
    if problem.corridor is not None:
        pts = np.array([[w.x, w.y] for w in problem.waypoints])
        d = pts[seg + 1] - pts[seg]
        e = d / np.linalg.norm(d, axis=1, keepdims=True)
        rel = z[:, 0:2] - pts[seg]
        lat = np.abs(e[:, 0] * rel[:, 1] - e[:, 1] * rel[:, 0])
        ratios["corridor"] = float(np.max(lat) / problem.corridor)
        bad.update(int(s) for s in np.unique(seg[lat > problem.corridor * (1 + DENSE_TOLERANCE)]))
    return ratios, bad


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
    tr: Transcription
    cached: bool
    build_seconds: float
    refinements: int
    dense: dict[str, float]
    solves: int
    solve_seconds: float
    iterations: int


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
) -> _Outcome:
    q = _parameters(problem, w_time, w_energy)
    psi_wp = np.interp(guess.waypoint_times, guess.t, guess.psi)
    build_s = 0.0
    cached_all = True
    solves, solve_s, iters = 0, 0.0, 0
    refinements = 0
    families = active_families(problem, use_corridor=use_corridor)
    while True:
        tr, cached = cache.get(Layout(intervals, families))
        if not cached:
            build_s += tr.build_seconds
            cached_all = False
        layout = tr.layout
        b = _bounds(
            problem,
            layout,
            psi_wp,
            use_duration=use_duration,
            use_corridor=use_corridor,
            torque_scale=torque_scale,
        )
        w0 = np.clip(_initial_w(layout, guess), b.lbw, b.ubw)
        run = _solve_once(tr, w0, b, q, deadline)
        solves += 1
        solve_s += run.seconds
        iters += run.iterations
        if not run.status.ok:
            return _Outcome(
                run, None, tr, cached_all, build_s, refinements, {}, solves, solve_s, iters
            )
        sol = Solution.from_w(layout, run.w)
        dense, bad = _dense_check(problem, sol)
        if not refine or not bad or refinements >= MAX_REFINEMENTS:
            return _Outcome(
                run, sol, tr, cached_all, build_s, refinements, dense, solves, solve_s, iters
            )
        new = tuple(
            _bucket(min(2 * n, MAX_INTERVALS)) if k in bad else n for k, n in enumerate(intervals)
        )
        if new == intervals:
            return _Outcome(
                run, sol, tr, cached_all, build_s, refinements, dense, solves, solve_s, iters
            )
        intervals = new
        guess = _guess_from_solution(sol)
        refinements += 1


def sample_times(duration: float, period: float) -> FloatArray:
    """0, period, 2 period, ... and exactly ``duration`` last (shape (K,))."""
    n = math.floor(duration / period + 1e-9)
    t: FloatArray = np.arange(n + 1, dtype=float) * period
    if duration - t[-1] > 1e-9 * max(1.0, duration):
        t = np.append(t, duration)
    else:
        t[-1] = duration
    return t


def torque_samples(problem: PlanProblem, sol: Solution, t: FloatArray) -> FloatArray:
    """Motor torque references (K, 2) on the grid ``t``: eq. (15) on the polynomials,
    projected onto linear interpolation within the torque limit (:mod:`planners.references`).
    """
    fine = np.linspace(0.0, sol.duration, REFERENCE_OVERSAMPLING * t.size)
    tf = np.union1d(fine, np.concatenate([t, sol.t_start]))
    z, zdot = _sampled(problem, sol, tf)
    loads = hat_loads(t, tf, _reference_torques(problem, z, zdot))
    bound = problem.limits.motor_torque
    return np.column_stack([bounded_projection(t, loads[:, c], bound) for c in range(2)])


def _build_result(problem: PlanProblem, out: _Outcome, message: str) -> PlanResult:
    sol = out.sol
    assert sol is not None
    robot = problem.robot
    t = sample_times(sol.duration, problem.sample_period)
    z, zdot = _sampled(problem, sol, t)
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
    vals = _limit_values(problem, z)
    vals[:, 0:2] = T
    ratios = _limit_ratios(problem, vals)
    wpt_times = sol.waypoint_times
    # open-loop re-simulation of the returned torque samples (linear interpolation)
    x0 = z[0, :5]
    sim = simulate(robot, x0, t, T, t_out=wpt_times, rtol=1e-8, atol=1e-10)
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
        mesh=list(out.tr.layout.intervals),
        duration=sol.duration,
        waypoint_times=wpt_times,
        objective_value=out.run.f,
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
    guess = (_guess_from_result(warm_start) if warm_start is not None else None) or initial_guess(
        problem
    )
    initial = mesh_intervals(problem)
    hint_key = (initial, active_families(problem))
    intervals = cache.mesh_hints.get(hint_key, initial)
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
    )
    if out.run.status.ok and out.sol is not None:
        cache.mesh_hints[hint_key] = out.tr.layout.intervals
        msg = "optimal" if out.run.status is PlanStatus.optimal else "solved to acceptable level"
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
        mesh=list(out.tr.layout.intervals),
        diagnosis=diagnosis,
    )

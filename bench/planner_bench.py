"""Planner benchmark: the planner's targets on the scenario suite, and the alternatives.

Run from the repository root:

    PYTHONPATH=. .venv/bin/python bench/planner_bench.py [--repeats 5] [--skip-reference]

Sections (each prints a table, then PASS/FAIL lines for the planner's targets):

A. every scenario of ``examples/scenarios/``: status, duration, mesh, iterations, build time,
   solve time p50/p95 over repeated solves with the structure cached, torque ratio, open-loop
   re-simulation errors; correctness and speed targets.
B. optimality: ``straight-10m`` with the torque-rate limit lifted against its closed form, and
   every scenario's duration against a reference solve on a mesh four times finer (the
   ``planners.solve.solve_on_mesh`` with explicit intervals, seeded with our plan).
C. side by side:
   1. TOPP-RA time-parameterising a cubic spline through the waypoints, q = (x, y, psi) with
      psi the spline's tangent heading, the motor torques of eq. (9) as a second-order
      constraint and V^2 <= v_max^2 in the same constraint; its output re-evaluated through
      the inverse dynamics of ``model`` (scenarios without stops or headings);
   2. the paper's method: eq. (14)-(15) (``model.inverse.torques_from_path``) on that spline at
      the constant speed that reaches the goal in our duration;
   3. a plain CasADi ``Opti`` script of the same problem: one phase, uniform mesh, trapezoidal
      collocation, torques as controls, straight-line constant-speed guess.

Timings are wall clock on whatever else the machine is doing; see ``bench/README.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import json
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from model.dynamics import functions, wheel_torques_for
from model.inverse import torques_from_path
from model.params import RobotParams
from planners import PlanProblem, PlanResult, PlanStatus, plan, transcription
from planners.solve import _guess_from_result, solve_on_mesh
from planners.transcription import TranscriptionCache

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "examples" / "scenarios"

TORQUE_TARGET = 1.001
RESIM_TARGET = 0.01  # m
SPEED_TARGETS = {"square-4m": 0.050, "long-route-30": 0.400}  # s, solve p50
CLOSED_FORM_TARGET = 0.002
REFERENCE_TARGET = 0.005
TOPPRA_NEVER_SLOWER = 1.005
TOPPRA_MEDIAN_GAIN = 0.05
RATE_LIFTED = 1e6  # N m/s: "no rate limit"
REFERENCE_TIME_LIMIT = 300.0  # s per reference solve
REFERENCE_MU_INIT = 1e-4
OPTI_TIME_LIMIT = 120.0  # s per Opti solve


def _load(name: str) -> dict[str, Any]:
    with (SCENARIOS / f"{name}.json").open(encoding="utf-8") as f:
        request: dict[str, Any] = json.load(f)["request"]
    return request


def _rate_lifted(request: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = json.loads(json.dumps(request))
    out["limits"]["motor_torque_rate"] = RATE_LIFTED
    return out


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def _mesh_text(mesh: list[int]) -> str:
    body = ",".join(str(n) for n in mesh)
    if len(body) > 22:
        body = body[:19] + "..."
    return f"{sum(mesh)}[{body}]"


def sample_times(duration: float, period: float) -> np.ndarray:
    """0, period, 2 period, ... and exactly ``duration`` last, as the planner samples."""
    n = math.floor(duration / period + 1e-9)
    t = np.arange(n + 1, dtype=float) * period
    if duration - t[-1] > 1e-9 * max(1.0, duration):
        return np.append(t, duration)
    t[-1] = duration
    return t


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


# ---- A. the scenario suite ----------------------------------------------------------------


@dataclass
class Run:
    name: str
    request: dict[str, Any]
    problem: PlanProblem
    cache: TranscriptionCache
    first: PlanResult
    solve_times: list[float]
    wall_times: list[float]
    repeat_iterations: list[int]
    repeat_cached: int
    builds: int


def run_scenario(name: str, repeats: int) -> Run:
    request = _load(name)
    problem = PlanProblem.from_request(request)
    cache = TranscriptionCache()
    first = plan(problem, cache=cache)
    solve_times: list[float] = []
    wall_times: list[float] = []
    iters: list[int] = []
    cached = 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = plan(problem, cache=cache)
        wall_times.append(time.perf_counter() - t0)
        solve_times.append(res.solver.solve_seconds)
        iters.append(res.solver.iterations)
        cached += int(res.solver.cached)
    return Run(
        name, request, problem, cache, first, solve_times, wall_times, iters, cached, cache.builds
    )


def section_a(runs: list[Run]) -> list[str]:
    print("\n== A. scenario suite (fresh cache per scenario; repeats reuse the built structure)")
    head = (
        f"{'scenario':17s} {'status':8s} {'dur s':>8s} {'mesh':>27s} {'it1':>4s} {'itR':>4s} "
        f"{'ref':>3s} {'hit':>3s} {'bld':>3s} {'build s':>7s} {'solve1 s':>8s} {'p50 s':>7s} "
        f"{'p95 s':>7s} {'wall50':>7s} {'T/Tmax':>8s} {'denseT':>8s} {'resim wp m':>10s} "
        f"{'resim end':>9s}"
    )
    print(head)
    fails: list[str] = []
    misses: list[str] = []
    for r in runs:
        f = r.first
        v = f.verification
        ratio = v.limit_ratios.get("motor_torque", math.nan) if v else math.nan
        dense = v.dense_limit_ratios.get("motor_torque", math.nan) if v else math.nan
        wp = v.resim_max_waypoint_error if v else math.nan
        end = v.resim_final_error if v else math.nan
        print(
            f"{r.name:17s} {f.status.value:8s} {f.duration or math.nan:8.4f} "
            f"{_mesh_text(f.mesh):>27s} {f.solver.iterations:4d} "
            f"{int(statistics.median(r.repeat_iterations)):4d} {f.solver.refinements:3d} "
            f"{r.repeat_cached:3d} {r.builds:3d} "
            f"{f.solver.build_seconds:7.2f} {f.solver.solve_seconds:8.3f} "
            f"{_pct(r.solve_times, 50):7.3f} {_pct(r.solve_times, 95):7.3f} "
            f"{_pct(r.wall_times, 50):7.3f} {ratio:8.5f} {dense:8.5f} {wp:10.5f} {end:9.5f}"
        )
        # the first repeat may build the whole route's NLP on the final mesh and the second
        # its warm-start solver (planners.solve); the later ones must only solve
        if r.repeat_cached < len(r.solve_times) - 2:
            misses.append(
                f"{r.name}: {len(r.solve_times) - r.repeat_cached} of {len(r.solve_times)} "
                f"repeats built a new structure ({r.builds} builds)"
            )
        if f.status is not PlanStatus.optimal:
            fails.append(f"{r.name}: status {f.status.value}")
        if not ratio <= TORQUE_TARGET:
            fails.append(f"{r.name}: torque ratio {ratio:.5f} > {TORQUE_TARGET}")
        if not max(wp, end) <= RESIM_TARGET:
            fails.append(f"{r.name}: resim error {max(wp, end):.4f} m > {RESIM_TARGET} m")
    print(
        "  it1/itR: iterations of the first / median repeat call; ref: refinements of the first"
        " call;\n  hit: repeats served without any build; bld: structures built in all calls;"
        "\n  p50/p95: IPOPT wall time of the repeat calls; wall50: their plan() wall time;"
        "\n  T/Tmax on the returned samples, denseT on the polynomials (eq. 15) between them"
    )
    print("\ntargets (correctness): every scenario optimal, T <= 1.001 Tmax, resim <= 1 cm")
    ok_all = not fails
    print(f"  {_verdict(ok_all)} correctness on {len(runs)} scenarios")
    for line in fails:
        print(f"    FAIL {line}")
    verdicts = [f"correctness: {_verdict(ok_all)} ({len(fails)} shortfalls)"]
    print(
        "target (cache): repeats of a request only solve (after the first two, which may build "
        "the whole route's NLP and its warm-start solver)"
    )
    print(f"  {_verdict(not misses)} cached repeats on {len(runs)} scenarios")
    for line in misses:
        print(f"    FAIL {line}")
    verdicts.append(f"cache: {_verdict(not misses)} ({len(misses)} scenarios rebuild on repeat)")
    print("targets (speed, solve p50 with cached structure):")
    for name, target in SPEED_TARGETS.items():
        match = [r for r in runs if r.name == name]
        if not match:
            continue
        p50 = _pct(match[0].solve_times, 50)
        line = f"{name} solve p50 {p50 * 1e3:.0f} ms <= {target * 1e3:.0f} ms"
        print(f"  {_verdict(p50 <= target)} {line} (x{p50 / target:.1f} of target)")
        verdicts.append(f"speed {line}: {_verdict(p50 <= target)}")
    return verdicts


# ---- B. optimality ------------------------------------------------------------------------


def straight_line_min_time(robot: RobotParams, torque: float, speed: float, length: float) -> float:
    """Accelerate at a = 2 eta n T_max / (r m), cruise at ``speed``, brake at -a."""
    a = 2 * robot.gear_efficiency * robot.gear_ratio * torque / (robot.wheel_radius * robot.m)
    if length <= speed**2 / a:
        return 2 * math.sqrt(length / a)
    return 2 * speed / a + (length - speed**2 / a) / speed


@contextlib.contextmanager
def _warm_barrier() -> Iterator[None]:
    """Build solvers with IPOPT's barrier starting at REFERENCE_MU_INIT (not the planner's own).

    The reference starts from our plan; a small initial barrier keeps IPOPT in that plan's
    basin, so the comparison measures the discretisation and not a different local optimum
    (on 2026-12-12, from mu = 0.1, the slalom-10 reference wandered to a 14 % slower one).
    """
    saved = dict(transcription.IPOPT_OPTIONS)
    transcription.IPOPT_OPTIONS.update(mu_init=REFERENCE_MU_INIT, bound_push=1e-6, bound_frac=1e-6)
    try:
        yield
    finally:
        transcription.IPOPT_OPTIONS.clear()
        transcription.IPOPT_OPTIONS.update(saved)


def section_b(runs: list[Run], skip_reference: bool) -> list[str]:
    print("\n== B. optimality")
    verdicts: list[str] = []
    body = _rate_lifted(_load("straight-10m"))
    prob = PlanProblem.from_request(body)
    res = plan(prob, cache=TranscriptionCache())
    assert prob.limits.speed is not None
    pts = prob.waypoints
    length = math.hypot(pts[-1].x - pts[0].x, pts[-1].y - pts[0].y)
    rb = prob.robot
    t_cf = straight_line_min_time(rb, prob.limits.motor_torque, prob.limits.speed, length)
    a = 2 * rb.gear_efficiency * rb.gear_ratio * prob.limits.motor_torque / (rb.wheel_radius * rb.m)
    rel = (res.duration or math.nan) / t_cf - 1
    ok = abs(rel) <= CLOSED_FORM_TARGET
    print(
        f"straight-10m, rate {RATE_LIFTED:g} N m/s: {res.status.value} {res.duration:.5f} s, "
        f"closed form {t_cf:.5f} s (a = 2 eta n T_max / (r m) = {a:.4f} m/s^2, m = {rb.m:g} kg), "
        f"{rel * 100:+.3f} %"
    )
    print(f"  {_verdict(ok)} within {CLOSED_FORM_TARGET * 100:.1f} % of the closed form")
    verdicts.append(f"closed form straight-10m {rel * 100:+.3f} %: {_verdict(ok)}")
    if skip_reference:
        print("reference solves skipped (--skip-reference)")
        return verdicts
    print(
        "\nreference: our final mesh x 4 (no refinement), seeded with our plan, min time;"
        " rel = ours / reference - 1"
    )
    print(
        f"{'scenario':17s} {'ours s':>9s} {'ref s':>9s} {'ref status':>10s} {'ref mesh':>6s} "
        f"{'build s':>7s} {'solve s':>7s} {'rel %':>8s}"
    )
    worst = 0.0
    all_ok = True
    for r in runs:
        if not r.first.status.ok or r.first.duration is None:
            print(f"{r.name:17s} (our plan failed: no reference)")
            all_ok = False
            continue
        guess = _guess_from_result(r.first)
        assert guess is not None
        fine = tuple(4 * n for n in r.first.mesh)
        with _warm_barrier():
            out = solve_on_mesh(
                r.problem,
                guess,
                fine,
                deadline=time.perf_counter() + REFERENCE_TIME_LIMIT,
                cache=TranscriptionCache(),
            )
        ref = out.sol.duration if out.sol is not None else math.nan
        rel = r.first.duration / ref - 1
        ok = out.run.status.ok and abs(rel) <= REFERENCE_TARGET
        all_ok &= ok
        worst = max(worst, abs(rel)) if math.isfinite(rel) else math.inf
        print(
            f"{r.name:17s} {r.first.duration:9.4f} {ref:9.4f} {out.run.status.value:>10s} "
            f"{sum(fine):6d} {0.0:7.2f} {out.run.seconds:7.2f} {rel * 100:+8.3f}"
        )
    print(f"  {_verdict(all_ok)} every scenario within 0.5 % of the 4x reference (worst ", end="")
    print(f"{worst * 100:.3f} %)")
    verdicts.append(f"4x reference worst {worst * 100:.3f} %: {_verdict(all_ok)}")
    return verdicts


# ---- C1. TOPP-RA ----------------------------------------------------------------------------


def spline_path(problem: PlanProblem) -> tuple[CubicSpline, float]:
    """Not-a-knot cubic spline through the waypoints, parameterised by chord length."""
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return CubicSpline(u, pts, bc_type="not-a-knot"), float(u[-1])


def _check_closed_form_inverse(robot: RobotParams) -> float:
    """Largest difference [N m] between the closed-form inverse used for TOPP-RA and
    ``model.dynamics.wheel_torques_for`` on random states (dissipation must be zero)."""
    if robot.viscous_friction or robot.rolling_resistance:
        raise SystemExit("TOPP-RA comparison assumes no dissipation (quadratic in qd)")
    rng = np.random.default_rng(0)
    s = rng.normal(size=(50, 5))
    acc = rng.normal(size=(50, 2))
    ref = wheel_torques_for(robot, s, acc) / (robot.gear_efficiency * robot.gear_ratio)
    ssum = (acc[:, 0] - robot.a45 * s[:, 4] ** 2) / robot.m4
    sdif = (acc[:, 1] - robot.a54 * s[:, 3] * s[:, 4]) / robot.m5
    eta_n = robot.gear_efficiency * robot.gear_ratio
    mine = np.column_stack([(ssum - sdif) / 2, (ssum + sdif) / 2]) / eta_n
    return float(np.abs(mine - ref).max())


@dataclass
class ToppraOut:
    duration: float
    seconds: float
    torque_ratio: float
    speed_ratio: float
    gridpoints: int


def run_toppra(problem: PlanProblem) -> ToppraOut:
    import toppra
    import toppra.algorithm as talgo
    import toppra.constraint as tcon

    toppra.setup_logging("WARNING")
    robot, lim = problem.robot, problem.limits
    assert lim.speed is not None
    t0 = time.perf_counter()
    xy, _ = spline_path(problem)
    knots = xy.x
    ud = np.concatenate(
        [np.linspace(knots[k], knots[k + 1], 40, endpoint=False) for k in range(len(knots) - 1)]
        + [knots[-1:]]
    )
    d1 = xy(ud, 1)
    psi = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
    path = toppra.SplineInterpolator(ud, np.column_stack([xy(ud), psi]))
    eta_n = robot.gear_efficiency * robot.gear_ratio
    a45, m4, a54, m5 = robot.a45, robot.m4, robot.a54, robot.m5

    def inv_dyn(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        # eq. (9) solved for the motor torques with V = xd cos psi + yd sin psi, omega = psid;
        # w = (T_L, T_R, V^2): A(q) qdd + qd' B(q) qd form, as TOPP-RA requires
        c, s = math.cos(q[2]), math.sin(q[2])
        V = qd[0] * c + qd[1] * s
        om = qd[2]
        Vd = qdd[0] * c + qdd[1] * s + om * (qd[1] * c - qd[0] * s)
        ssum = (Vd - a45 * om * om) / m4
        sdif = (qdd[2] - a54 * V * om) / m5
        return np.array([(ssum - sdif) / (2 * eta_n), (ssum + sdif) / (2 * eta_n), V * V])

    F = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]])
    g = np.array([lim.motor_torque] * 4 + [lim.speed**2])
    con = tcon.SecondOrderConstraint(
        inv_dyn,
        lambda _q: F,
        lambda _q: g,
        dof=3,
        discretization_scheme=tcon.DiscretizationType.Interpolation,
    )
    inst = talgo.TOPPRA([con], path, parametrizer="ParametrizeConstAccel")
    traj = inst.compute_trajectory(0.0, 0.0)
    seconds = time.perf_counter() - t0
    if traj is None:
        return ToppraOut(math.nan, seconds, math.nan, math.nan, len(inst.gridpoints))
    T = float(traj.path_interval[1])
    t = np.linspace(0.0, T, int(T / 1e-3) + 1)
    q, qd, qdd = traj(t), traj(t, 1), traj(t, 2)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    V = qd[:, 0] * c + qd[:, 1] * s
    om = qd[:, 2]
    Vd = qdd[:, 0] * c + qdd[:, 1] * s + om * (qd[:, 1] * c - qd[:, 0] * s)
    states = np.column_stack([q, V, om])
    M = wheel_torques_for(robot, states, np.column_stack([Vd, qdd[:, 2]]))
    ratio = float(np.abs(M / eta_n).max() / lim.motor_torque)
    return ToppraOut(T, seconds, ratio, float(np.abs(V).max() / lim.speed), len(inst.gridpoints))


# ---- C2. the paper's method -------------------------------------------------------------------


def paper_peak_torque(problem: PlanProblem, duration: float) -> float:
    """Peak |T| / T_max of eq. (14)-(15) on the spline at constant speed over ``duration``."""
    xy, _ = spline_path(problem)
    knots = xy.x
    uu = np.concatenate(
        [np.linspace(knots[k], knots[k + 1], 400, endpoint=False) for k in range(len(knots) - 1)]
        + [knots[-1:]]
    )
    P = xy(uu)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    u_of_s = CubicSpline(arc, uu)
    t = sample_times(duration, problem.sample_period)
    xyt = xy(u_of_s(arc[-1] * t / duration))
    d0 = xy(knots[0], 1)
    inv = torques_from_path(
        problem.robot, t, xyt[:, 0], xyt[:, 1], initial_heading=math.atan2(d0[1], d0[0])
    )
    return float(np.abs(inv.motor_torques).max() / problem.limits.motor_torque)


# ---- C3. a plain CasADi Opti script -----------------------------------------------------------


@dataclass
class OptiOut:
    status: str
    duration: float
    iterations: int
    setup_seconds: float
    solve_seconds: float
    ipopt_seconds: float
    n: int


def run_opti(problem: PlanProblem, n: int) -> OptiOut:
    """What a user writes by hand: one phase of n uniform intervals, trapezoidal collocation,
    torques as controls (rate limit by differences), waypoint k pinned to the node at its
    share of the polyline length, straight-line constant-speed (v_max / 2) guess."""
    robot, lim = problem.robot, problem.limits
    t0 = time.perf_counter()
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    idx = np.round(cum / cum[-1] * n).astype(int)
    for k in range(1, idx.size):
        idx[k] = max(idx[k], idx[k - 1] + 1)
    n = int(idx[-1])
    f = functions()["f_motor"]
    p = robot.vector()
    opti = ca.Opti()
    X = opti.variable(5, n + 1)
    U = opti.variable(2, n + 1)
    tf = opti.variable()
    h = tf / n
    F = f.map(n + 1)(X, U, p)
    opti.subject_to(X[:, 1:] == X[:, :-1] + h / 2 * (F[:, :-1] + F[:, 1:]))
    opti.subject_to(opti.bounded(-lim.motor_torque, ca.vec(U), lim.motor_torque))
    rate = lim.torque_rate
    opti.subject_to(opti.bounded(-rate, ca.vec(U[:, 1:] - U[:, :-1]) / h, rate))
    v_hi = lim.speed if lim.speed is not None else 3.0
    opti.subject_to(opti.bounded(-v_hi if problem.allow_reverse else 0.0, X[3, :].T, v_hi))
    last = len(problem.waypoints) - 1
    for k, w in enumerate(problem.waypoints):
        i = int(idx[k])
        opti.subject_to(X[0:2, i] == ca.DM([w.x, w.y]))
        if w.heading is not None:
            opti.subject_to(X[2, i] == w.heading)
        if w.stop or k in (0, last):
            opti.subject_to(X[3:5, i] == 0)
    opti.subject_to(U[:, 0] == 0)
    opti.subject_to(U[:, n] == 0)
    opti.subject_to(tf >= 1e-2)
    opti.minimize(tf)
    v0 = 0.5 * v_hi
    s = np.linspace(0.0, cum[-1], n + 1)
    ang = np.unwrap(np.arctan2(np.diff(pts[:, 1]), np.diff(pts[:, 0])))
    kseg = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, seg.size - 1)
    guess = np.vstack(
        [
            np.interp(s, cum, pts[:, 0]),
            np.interp(s, cum, pts[:, 1]),
            ang[kseg],
            np.full(n + 1, v0),
            np.zeros(n + 1),
        ]
    )
    opti.set_initial(X, guess)
    opti.set_initial(U, 0.0)
    opti.set_initial(tf, cum[-1] / v0)
    ipopt: dict[str, Any] = {
        "print_level": 0,
        "sb": "yes",
        "max_iter": 3000,
        "max_wall_time": OPTI_TIME_LIMIT,
    }
    opti.solver("ipopt", {"expand": True, "print_time": False, "record_time": True}, ipopt)
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        sol: Any = opti.solve()
    except RuntimeError:
        sol = opti.debug
    seconds = time.perf_counter() - t1
    st = opti.stats()
    return OptiOut(
        str(st.get("return_status")),
        float(sol.value(tf)),
        int(st.get("iter_count", 0)),
        setup,
        seconds,
        float(st.get("t_wall_total", math.nan)),
        n,
    )


def section_c(runs: list[Run]) -> list[str]:
    verdicts: list[str] = []
    print("\n== C1. TOPP-RA (toppra) on a cubic spline through the waypoints")
    plain = [
        r
        for r in runs
        if not any(w.stop or w.heading is not None for w in r.problem.waypoints)
        and r.problem.duration is None
    ]
    if plain:
        err = _check_closed_form_inverse(plain[0].problem.robot)
        print(f"closed-form inverse for TOPP-RA vs model.dynamics.wheel_torques_for: {err:.1e} N m")
    print(
        f"{'scenario':17s} {'TOPP-RA s':>9s} {'grid':>5s} {'TR cpu s':>8s} {'T/Tmax':>7s} "
        f"{'V/Vmax':>7s} {'lifted s':>9s} {'solve s':>7s} {'wall s':>7s} {'default s':>9s} "
        f"{'lift/TR':>7s} {'dflt/TR':>7s} {'wall/TR cpu':>11s} {'paper T/Tmax':>12s}"
    )
    ratios: list[float] = []
    never_slower = True
    for r in plain:
        tr = run_toppra(r.problem)
        lifted_prob = PlanProblem.from_request(_rate_lifted(r.request))
        lifted = plan(lifted_prob, cache=r.cache)  # same structure: cached
        t0 = time.perf_counter()
        lifted = plan(lifted_prob, cache=r.cache)
        lifted_wall = time.perf_counter() - t0
        ours = r.first.duration or math.nan
        lift = lifted.duration if lifted.status.ok and lifted.duration else math.nan
        paper = paper_peak_torque(r.problem, ours)
        ratio = lift / tr.duration
        ratios.append(ratio)
        never_slower &= ratio <= TOPPRA_NEVER_SLOWER
        print(
            f"{r.name:17s} {tr.duration:9.4f} {tr.gridpoints:5d} {tr.seconds:8.3f} "
            f"{tr.torque_ratio:7.4f} {tr.speed_ratio:7.4f} {lift:9.4f} "
            f"{lifted.solver.solve_seconds:7.3f} {lifted_wall:7.3f} {ours:9.4f} {ratio:7.4f} "
            f"{ours / tr.duration:7.4f} {lifted_wall / tr.seconds:11.1f} {paper:12.3f}"
        )
    if ratios:
        med = statistics.median(ratios)
        print(
            "  TOPP-RA s, T/Tmax, V/Vmax: its duration and its output re-evaluated through"
            " model.dynamics (1 ms grid);\n"
            "  lifted: ours with motor_torque_rate = 1e6 (solve s, wall s: cached plan() call);"
            " default: ours with the default rate;\n"
            "  lift/TR, dflt/TR: our durations over TOPP-RA's; wall/TR cpu: our plan() wall time"
            " over TOPP-RA's compute time;\n"
            "  C2 paper T/Tmax: eq. (14)-(15) on the same spline at the constant speed reaching"
            " the goal in our default duration"
        )
        worst = max(ratios)
        print(f"  {_verdict(never_slower)} never slower than 1.005 x TOPP-RA (worst {worst:.4f})")
        ok = med <= 1 - TOPPRA_MEDIAN_GAIN
        print(f"  {_verdict(ok)} median scenario >= 5 % faster (median ratio {med:.4f})")
        verdicts.append(f"TOPP-RA never slower (worst {worst:.4f}): {_verdict(never_slower)}")
        verdicts.append(f"TOPP-RA median >= 5 % faster (median {med:.4f}): {_verdict(ok)}")

    print("\n== C3. plain CasADi Opti (single phase, uniform trapezoidal, naive guess)")
    print(
        f"{'scenario':17s} {'N':>5s} {'status':>22s} {'it':>4s} {'dur s':>9s} {'setup s':>7s} "
        f"{'total s':>7s} {'ipopt s':>7s} {'ours p50':>8s} {'ipopt/ours':>10s} "
        f"{'total/ours':>10s} {'dur O/ours':>10s}"
    )
    faster_ipopt = True
    faster_total = True
    for r in runs:
        n = 3 * sum(r.first.mesh)  # as many state points as our collocation
        o = run_opti(r.problem, n)
        ours = _pct(r.solve_times, 50)
        faster_ipopt &= ours < o.ipopt_seconds
        faster_total &= ours < o.setup_seconds + o.solve_seconds
        dur = (r.first.duration or math.nan) if r.first.status.ok else math.nan
        total = o.setup_seconds + o.solve_seconds
        print(
            f"{r.name:17s} {o.n:5d} {o.status:>22s} {o.iterations:4d} {o.duration:9.4f} "
            f"{o.setup_seconds:7.3f} {total:7.3f} {o.ipopt_seconds:7.3f} {ours:8.3f} "
            f"{o.ipopt_seconds / ours:10.3f} {total / ours:10.3f} {o.duration / dur:10.4f}"
        )
    print(
        "  N: intervals (3 x ours, as many state points); total s: Opti model + nlpsol build +"
        " solve; ipopt s: the solver call alone;\n  ours p50: our solve p50 with the structure"
        " cached; dur O/ours: Opti's duration over ours (its waypoint times are pinned)"
    )
    print(f"  {_verdict(faster_ipopt)} our solve lower than Opti's IPOPT time on every scenario")
    print(f"  {_verdict(faster_total)} our solve lower than Opti's total time on every scenario")
    verdicts.append(f"faster than plain Opti (IPOPT time) everywhere: {_verdict(faster_ipopt)}")
    verdicts.append(f"faster than plain Opti (total time) everywhere: {_verdict(faster_total)}")
    return verdicts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5, help="cached solves per scenario")
    ap.add_argument("--skip-reference", action="store_true", help="skip the 4x-mesh references")
    ap.add_argument("--scenarios", nargs="*", help="subset of scenario names")
    args = ap.parse_args(argv)
    names = sorted(p.stem for p in SCENARIOS.glob("*.json"))
    if args.scenarios:
        names = [n for n in names if n in set(args.scenarios)]
    start = time.perf_counter()
    print(
        f"planner bench {dt.datetime.now().isoformat(timespec='seconds')} | python "
        f"{platform.python_version()} casadi {ca.CasadiMeta.version()} | {platform.machine()} | "
        f"repeats {args.repeats} | load average {os.getloadavg()[0]:.2f}"
    )
    runs = []
    for name in names:
        runs.append(run_scenario(name, args.repeats))
    verdicts = section_a(runs)
    verdicts += section_b(runs, args.skip_reference)
    verdicts += section_c(runs)
    print(f"\n== summary (load average at the end {os.getloadavg()[0]:.2f})")
    for line in verdicts:
        print(f"  {line}")
    print(f"total bench time {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

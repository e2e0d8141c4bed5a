"""A solved plan turned into its result: samples, torque references and their verification.

From the collocation polynomials of a :class:`~planners.sampling.Solution`: the trajectory
every ``sample_period``, the torque references (eq. 15 projected onto linear interpolation,
:mod:`planners.references`), the limit ratios on the samples and an open-loop
re-simulation of the references through eq. (9) (fixed-step RK4,
:func:`model.direct.simulate_fixed_step`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from model.direct import simulate_fixed_step
from model.dynamics import FloatArray
from model.kinematics import motor_speeds, wheel_speeds
from model.srm import envelope_torque
from planners.checks import (
    SampleGrid,
    limit_ratios,
    limit_values,
    torque_samples,
)
from planners.collocation import DEGREE
from planners.constraints import MOTOR_TORQUE
from planners.problem import PlanProblem
from planners.result import (
    PlanResult,
    PlanStatus,
    SolverInfo,
    TorqueReferences,
    Trajectory,
    Verification,
)
from planners.sampling import Solution


def objective_value(problem: PlanProblem, sol: Solution) -> float:
    """The objective proper, without the NLP's torque-rate regularisation and mesh term.

    Minimum time: the duration [s]. With a fixed duration (objective ``energy``, or ``time``
    with a ``duration``, both minimise the copper-loss proxy): int (T_L^2 + T_R^2) dt /
    T_max^2 [s], exact for the torques linear on each interval,
    sum_j h_j (a_j^2 + a_j b_j + b_j^2) / 3 with a_j, b_j the torques at its mesh points.
    """
    if problem.duration is None:
        return sol.duration
    return energy_value(problem, sol)


def energy_value(problem: PlanProblem, sol: Solution) -> float:
    """int (T_L^2 + T_R^2) dt / T_max^2 [s] of ``sol``, exact for its linear torques."""
    T = sol.Z[::DEGREE, 5:7]
    a, b = T[:-1], T[1:]
    integral = float(np.sum(sol.h[:, None] * (a * a + a * b + b * b)) / 3.0)
    return integral / problem.limits.motor_torque**2


def trajectory_of(
    problem: PlanProblem, t: FloatArray, z: FloatArray, zdot: FloatArray
) -> Trajectory:
    """The sampled trajectory from states z (K, >= 5) and derivatives zdot (K, >= 5) at t."""
    robot = problem.robot
    V, omega = z[:, 3], z[:, 4]
    wl, wr = wheel_speeds(V, omega, robot.wheel_radius, robot.half_track)
    ml, mr = motor_speeds(V, omega, robot.gear_ratio, robot.wheel_radius, robot.half_track)
    return Trajectory(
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
        motor_speed_left=ml,
        motor_speed_right=mr,
    )


@dataclass(frozen=True)
class PlanSamples:
    """A plan on its output grid: the trajectory, the torque references T (K, 2) [N m], and
    the distances [m] of their open-loop re-simulation from each waypoint, (S + 1,)."""

    trajectory: Trajectory
    T: FloatArray
    resim_errors: FloatArray


def sample_plan(problem: PlanProblem, sol: Solution, grid: SampleGrid | None = None) -> PlanSamples:
    """Sample ``sol`` every ``sample_period`` (``grid``: already evaluated there), compute its
    torque references (eq. 15, :func:`planners.checks.torque_samples`) and re-simulate them
    open loop from the first sample's state (:func:`model.direct.simulate_fixed_step`) to the
    waypoint times."""
    grid = grid or SampleGrid.of(problem, sol)
    t, z, zdot = grid.t, grid.z, grid.zdot
    T = torque_samples(problem, sol, t, z)
    traj = trajectory_of(problem, t, z, zdot)
    sim = simulate_fixed_step(problem.robot, z[0, :5], t, T, t_out=sol.waypoint_times)
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    return PlanSamples(traj, T, np.linalg.norm(sim.states[:, 0:2] - pts, axis=1))


def verify(
    problem: PlanProblem,
    samples: PlanSamples,
    waypoint_states: FloatArray,
    dense: dict[str, float],
) -> Verification:
    """Limit ratios on the samples, the re-simulation errors, and the heading and stop
    errors at the waypoints (``waypoint_states`` (S + 1, >= 5) at their times)."""
    traj, T = samples.trajectory, samples.T
    z = np.column_stack([traj.x, traj.y, traj.heading, traj.v, traj.omega])
    vals = limit_values(problem, np.column_stack([z, T]))
    vals[:, MOTOR_TORQUE.columns] = T
    ratios = limit_ratios(problem, vals)
    if problem.limits.motor_envelope:
        wm = np.column_stack([traj.motor_speed_left, traj.motor_speed_right])
        cap = envelope_torque(problem.motor, wm, np.sign(T))
        ratios["motor_envelope"] = float(np.max(np.abs(T) / np.maximum(cap, 1e-12)))
    err = samples.resim_errors
    head_err = [
        abs(waypoint_states[k, 2] - w.heading) % (2 * math.pi)
        for k, w in enumerate(problem.waypoints)
        if w.heading is not None
    ]
    head_err = [min(e, 2 * math.pi - e) for e in head_err]
    stop_v = [
        max(abs(waypoint_states[k, 3]), abs(waypoint_states[k, 4]))
        for k, w in enumerate(problem.waypoints)
        if w.stop
    ]
    return Verification(
        limit_ratios=ratios,
        dense_limit_ratios=dense,
        resim_final_error=float(err[-1]),
        resim_max_waypoint_error=float(err.max()),
        max_heading_error=float(max(head_err, default=0.0)),
        max_stop_speed=float(max(stop_v, default=0.0)),
    )


def build_result(
    problem: PlanProblem,
    sol: Solution,
    status: PlanStatus,
    message: str,
    solver: SolverInfo,
    dense: dict[str, float],
    samples: PlanSamples | None = None,
) -> PlanResult:
    """The :class:`PlanResult` of a solved plan (see the module docstring); ``samples``
    when :func:`sample_plan` has already run on ``sol``."""
    samples = samples or sample_plan(problem, sol)
    traj = samples.trajectory
    wpt_times = sol.waypoint_times
    zw, _ = sol.evaluate(wpt_times)
    return PlanResult(
        status=status,
        message=message,
        solver=solver,
        mesh=list(sol.layout.intervals),
        problem=problem,
        duration=sol.duration,
        waypoint_times=wpt_times,
        objective_value=objective_value(problem, sol),
        trajectory=traj,
        torques=TorqueReferences(t=traj.t, left=samples.T[:, 0], right=samples.T[:, 1]),
        verification=verify(problem, samples, zw, dense),
    )

"""Typed results of the planner: a status enum and diagnostics instead of exceptions."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from planners.problem import PlanProblem

FloatArray = NDArray[np.float64]


class PlanStatus(StrEnum):
    """Outcome of a plan. Only ``optimal`` and ``acceptable`` carry a trajectory."""

    optimal = "optimal"  #: IPOPT converged to its tolerance and every check passed
    #: converged to IPOPT's looser "acceptable" tolerance, or converged but a limit is still
    #: exceeded between mesh points after refinement (the message and verification say which)
    acceptable = "acceptable"
    infeasible = "infeasible"  #: no trajectory satisfies the constraints (see diagnosis)
    time_limit = "time_limit"  #: the solver's wall-time limit was reached
    iteration_limit = "iteration_limit"  #: the solver's iteration limit was reached
    solver_failure = "solver_failure"  #: the solver stopped for another reason

    @property
    def ok(self) -> bool:
        return self in (PlanStatus.optimal, PlanStatus.acceptable)


@dataclass(frozen=True)
class Trajectory:
    """The plan sampled at a fixed period from the collocation polynomials; all (K,).

    t [s], x, y [m], heading [rad], v [m/s], omega [rad/s], wheel_speed_left/right and
    motor_speed_left/right [rad/s] (motor = gear ratio x wheel), acceleration [m/s^2] and
    angular_acceleration [rad/s^2]. The last sample is exactly at the end.
    """

    t: FloatArray
    x: FloatArray
    y: FloatArray
    heading: FloatArray
    v: FloatArray
    omega: FloatArray
    acceleration: FloatArray
    angular_acceleration: FloatArray
    wheel_speed_left: FloatArray
    wheel_speed_right: FloatArray
    motor_speed_left: FloatArray
    motor_speed_right: FloatArray


@dataclass(frozen=True)
class TorqueReferences:
    """Motor-side torque references [N m] at ``t`` [s]; (K,). Meant to be followed with
    linear interpolation between samples: they are eq. (15) on the trajectory, projected onto
    linear interpolation on this grid within the torque limit (see
    :mod:`planners.references`), so the interpolated profile keeps the impulse of the plan."""

    t: FloatArray
    left: FloatArray
    right: FloatArray


@dataclass(frozen=True)
class Verification:
    """Checks of the returned plan.

    limit_ratios: for every limit given, max |value| / limit over the returned samples;
    dense_limit_ratios: the same on a dense grid of the collocation polynomials (10 points
    per mesh interval); resim_final_error [m]: distance between the open-loop re-simulation
    of the torque samples (direct problem of ``model``) and the goal; resim_max_waypoint_error
    [m]: the largest such distance at the waypoint arrival times; max_heading_error [rad] and
    max_stop_speed [m/s] at waypoints that ask for them.
    """

    limit_ratios: dict[str, float]
    dense_limit_ratios: dict[str, float]
    resim_final_error: float
    resim_max_waypoint_error: float
    max_heading_error: float
    max_stop_speed: float


@dataclass(frozen=True)
class SolverInfo:
    """Solver name, its own return status, iterations and wall times [s]."""

    name: str
    return_status: str
    iterations: int
    build_seconds: float
    solve_seconds: float
    cached: bool
    solves: int
    refinements: int


@dataclass(frozen=True)
class Diagnosis:
    """Why a request has no solution, in terms a person can act on.

    culprits: the limit or constraint fields whose relaxation alone makes the problem
    feasible, each with a suggestion (for example the smallest feasible duration).
    """

    message: str
    culprits: list[str]
    suggestions: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class PlanResult:
    """Result of :func:`planners.plan`: the status, the plan when there is one, and the
    ``problem`` it solves (the request's, with ``limits.motor_envelope`` resolved into the
    numeric limits: the limits every check of the plan used)."""

    status: PlanStatus
    message: str
    solver: SolverInfo
    mesh: list[int]
    problem: PlanProblem
    duration: float | None = None
    waypoint_times: FloatArray | None = None
    #: the objective proper (see :func:`planners.solve._objective_value`): the duration [s]
    #: for minimum time, int (T_L^2 + T_R^2) dt / T_max^2 [s] with a fixed duration
    objective_value: float | None = None
    trajectory: Trajectory | None = None
    torques: TorqueReferences | None = None
    verification: Verification | None = None
    diagnosis: Diagnosis | None = None

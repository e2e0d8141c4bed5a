"""Closed-loop and open-loop runs of a plan on a plant that may differ from the model.

Closed loop (:func:`closed_loop`): the controller of :mod:`tracking.controller` sampled at
f_c (default 100 Hz), its feedback held over each period (zero-order hold), the torque loop
delivering sat(T_ff(tau(t)) + u_k) at the RK4 substep nodes of :mod:`tracking.plant`
(default 1 kHz): ideal by default, or the switching-level SRM drives
(:class:`tracking.srm_loop.SrmTorqueLoop`, ``SimulationOptions(torque_loop="srm")``). The
controller measures the plant state ``measurement_delay`` ago (rounded to substeps; the
initial state before t = 0), with white Gaussian noise of standard deviation
``position_noise`` on x and y (NumPy's PCG64 generator, seeded). The run covers
[0, t_f + settle_time].

Open loop (:func:`open_loop`): the plan's torque samples alone, linearly interpolated, through
``model.direct.simulate`` (CVODES) with the plant's parameters; after t_f the torque is zero
and the robot coasts until t_f + settle_time.

Both report the same :class:`RunResult`: the tracked trajectory on the controller grid,
the errors against the planned path (:mod:`tracking.metrics`), ``final_error`` = distance
from the goal at t_f + settle_time [m], the largest and the RMS cross-track error over the
whole run [m], the applied torques and the share of time at the torque limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from model.direct import simulate as direct_simulate
from model.dynamics import FloatArray
from model.params import RobotParams
from model.srm import MotorParams
from planners import PlanResult
from tracking.controller import TrackingController
from tracking.lqr import Gains, compute_gains
from tracking.metrics import path_errors
from tracking.options import ControllerOptions, PlantPerturbation, SimulationOptions
from tracking.plant import IdealTorqueLoop, Plant, TorqueLoop
from tracking.reference import Reference
from tracking.srm_loop import SrmTorqueLoop

#: |T_i| >= (1 - AT_LIMIT_TOL) T_max counts as "at the limit" in ``saturation_share``.
AT_LIMIT_TOL = 1e-3


@dataclass(frozen=True)
class RunResult:
    """One run (closed or open loop). Times on the output grid ``t`` (N,) [s].

    states: (N, 5) tracked (x, y, psi, V, omega); torques: (N, 2) applied motor torques at
    ``t`` [N m]; cross_track, along_track [m], heading_error [rad]: (N,) against the planned
    path (definitions in :mod:`tracking.metrics`); tau: (N,) reference plan time (closed loop;
    equal to ``t`` clipped to t_f in open loop) [s]; speed_scale: (N,) the governor's sigma
    [-]; inflation: (N, 2) the estimated torque inflation (rho_c, rho_d) [-];
    controller_error: (N, 7) the error state the controller fed back, in
    :data:`tracking.lqr.STATE_NAMES` order (e_a against the schedule, capped; NaN in open
    loop); final_error: |p(t_end) - p_goal| at
    t_end = t_f + settle_time [m]; max_cross_track_error, rms_cross_track_error [m] over the
    run; saturation_share: share of the run's time with a motor at its torque limit [-];
    clipped_share: share of controller periods whose command was clipped by the
    saturation [-] (0 in open loop); max_torque: largest |T_i| applied (substeps included)
    [N m]; arrival_time: first time the reference reached t_f (closed loop; t_f in open loop)
    [s]; final_heading_error [rad] and final_speed [m/s] at t_end; diverged: the closed-loop
    run was stopped because the position error exceeded ``divergence_distance``.
    """

    loop: str
    t: FloatArray
    states: FloatArray
    torques: FloatArray
    tau: FloatArray
    speed_scale: FloatArray
    inflation: FloatArray
    controller_error: FloatArray
    cross_track: FloatArray
    along_track: FloatArray
    heading_error: FloatArray
    final_error: float
    max_cross_track_error: float
    rms_cross_track_error: float
    saturation_share: float
    clipped_share: float
    max_torque: float
    arrival_time: float
    final_heading_error: float
    final_speed: float
    diverged: bool = False


@dataclass(frozen=True)
class Comparison:
    """Closed and open loop on the same plant (see :func:`track`)."""

    closed_loop: RunResult
    open_loop: RunResult
    plant: RobotParams
    gains: Gains


def _summary(
    loop: str,
    reference: Reference,
    t: FloatArray,
    states: FloatArray,
    torques: FloatArray,
    tau: FloatArray,
    speed_scale: FloatArray,
    inflation: FloatArray,
    controller_error: FloatArray,
    limit: float,
    at_limit_share: float,
    clipped_share: float,
    max_torque: float,
    arrival: float,
    diverged: bool = False,
) -> RunResult:
    err = path_errors(reference, t, states)
    goal = reference.goal
    final = states[-1]
    psi_f = float(reference.states[-1, 2])
    return RunResult(
        loop=loop,
        t=t,
        states=states,
        torques=torques,
        tau=tau,
        speed_scale=speed_scale,
        inflation=inflation,
        controller_error=controller_error,
        cross_track=err.cross_track,
        along_track=err.along_track,
        heading_error=err.heading,
        final_error=float(np.hypot(final[0] - goal[0], final[1] - goal[1])),
        max_cross_track_error=float(np.max(np.abs(err.cross_track))),
        rms_cross_track_error=float(np.sqrt(np.mean(err.cross_track**2))),
        saturation_share=at_limit_share,
        clipped_share=clipped_share,
        max_torque=max_torque,
        arrival_time=arrival,
        final_heading_error=float(
            math.atan2(math.sin(final[2] - psi_f), math.cos(final[2] - psi_f))
        ),
        final_speed=float(final[3]),
        diverged=diverged,
    )


def closed_loop(
    reference: Reference,
    gains: Gains,
    model: RobotParams,
    plant_params: RobotParams,
    controller: ControllerOptions | None = None,
    simulation: SimulationOptions | None = None,
    *,
    torque_loop: TorqueLoop | None = None,
    initial_state: FloatArray | None = None,
    motor: MotorParams | None = None,
) -> RunResult:
    """Simulate the tracking controller on the plant ``plant_params`` (see module docstring).

    Args:
        reference: the plan.
        gains: gains for ``reference`` at the controller's rate (:func:`compute_gains`).
        model: the planning model's parameters (the controller's model).
        plant_params: the simulated robot's parameters.
        controller: controller options (those the gains were computed with).
        simulation: plant step, noise, delay, settle time, torque loop.
        torque_loop: the torque loop; when None, ``simulation.torque_loop`` picks it:
            ``ideal`` (:class:`IdealTorqueLoop`) or ``srm`` (a new :class:`SrmTorqueLoop` on
            ``plant_params`` with ``motor``, its drives de-energised at t = 0).
        initial_state: (5,) plant state at t = 0; the plan's initial state by default.
        motor: the SRM of both wheels for ``torque_loop="srm"``; the default profile when
            None (``model/data/default_motor.json``, the planner's default motor too).
    """
    copts = controller or ControllerOptions()
    sopts = simulation or SimulationOptions()
    loop: TorqueLoop
    if torque_loop is not None:
        loop = torque_loop
    elif sopts.torque_loop == "srm":
        loop = SrmTorqueLoop(plant_params, motor)
    else:
        loop = IdealTorqueLoop()
    h = gains.period
    limit = gains.torque_limit
    plant = Plant(plant_params, h, sopts.plant_step)
    n_sub, hp = plant.n_sub, plant.step
    ctrl = TrackingController(reference, gains, model, copts, sopts.measurement_delay)
    tf = reference.duration
    # the run ends settle_time after the reference reaches t_f (its arrival), at the latest
    # settle_time after (1 + max_delay) t_f
    max_periods = math.ceil(((1.0 + sopts.max_delay) * tf + sopts.settle_time) / h - 1e-9)
    delay_steps = round(sopts.measurement_delay / hp)
    rng = np.random.default_rng(sopts.seed)
    s = np.array(reference.states[0] if initial_state is None else initial_state, dtype=float)
    # substep history for the measurement delay: history[i] = state at time i * hp
    history = np.empty((max_periods * n_sub + 1, 5))
    history[0] = s
    states_out = np.empty((max_periods + 1, 5))
    tau_out = np.empty(max_periods + 1)
    sigma_out = np.ones(max_periods + 1)
    rho_out = np.ones((max_periods + 1, 2))
    err_out = np.zeros((max_periods + 1, 7))
    torque_out = np.zeros((max_periods + 1, 2))
    states_out[0] = s
    offsets: FloatArray = np.arange(2 * n_sub + 1, dtype=float) * (hp / 2)
    at_limit_steps = 0
    clipped = 0
    max_torque = 0.0
    arrival = math.inf
    k = 0
    diverged = False
    while k < max_periods and k * h < arrival + sopts.settle_time - 1e-9:
        i_meas = max(0, k * n_sub - delay_steps)
        y = history[i_meas].copy()
        if sopts.position_noise > 0.0:
            y[:2] += rng.normal(0.0, sopts.position_noise, 2)
        cmd = ctrl.step(y)
        if cmd.holding and not math.isfinite(arrival):
            arrival = k * h
        commanded = ctrl.torque_profile(n_sub)
        delivered = loop.deliver(k * h, k * h + offsets, commanded.T, s)
        S = plant.advance(s, delivered)
        history[k * n_sub + 1 : (k + 1) * n_sub + 1] = S
        s = S[-1]
        states_out[k + 1] = s
        tau_out[k] = cmd.tau
        sigma_out[k] = cmd.sigma
        rho_out[k] = cmd.inflation
        err_out[k] = cmd.error
        torque_out[k] = delivered[:, 0]
        starts = np.abs(delivered[:, 0:-1:2])  # the torque at each substep's start
        max_torque = max(max_torque, float(np.max(np.abs(delivered))))
        at_limit_steps += int(np.sum(np.any(starts >= (1 - AT_LIMIT_TOL) * limit, axis=0)))
        clipped += int(cmd.saturated)
        k += 1
        if math.hypot(float(cmd.error[0]), float(cmd.error[1])) > sopts.divergence_distance:
            diverged = True
            break
    n = k
    tau_out[n] = ctrl.tau
    sigma_out[n] = ctrl.sigma
    rho_out[n] = rho_out[n - 1] if n > 0 else 1.0
    err_out[n] = err_out[n - 1] if n > 0 else 0.0
    torque_out[n] = torque_out[n - 1] if n > 0 else 0.0
    if not math.isfinite(arrival):
        arrival = math.nan
    t_out: FloatArray = np.arange(n + 1, dtype=float) * h
    return _summary(
        "closed_loop",
        reference,
        t_out,
        states_out[: n + 1],
        torque_out[: n + 1],
        tau_out[: n + 1],
        sigma_out[: n + 1],
        rho_out[: n + 1],
        err_out[: n + 1],
        limit,
        at_limit_steps / max(n * n_sub, 1),
        clipped / max(n, 1),
        max_torque,
        arrival,
        diverged,
    )


def open_loop(
    reference: Reference,
    plant_params: RobotParams,
    torque_limit: float,
    settle_time: float = 2.0,
    period: float = 0.01,
) -> RunResult:
    """The plan's torques alone on the plant (``model.direct.simulate``), coasting after t_f.

    Output on the grid k * period over [0, t_f + settle_time] (plus t_f itself).
    """
    tf = reference.duration
    ts = reference.torque_t
    T = reference.torques
    s0 = reference.states[0]
    t_plan = np.union1d(np.arange(0.0, tf, period), [tf])
    run = direct_simulate(plant_params, s0, ts, T, t_plan)
    t_all, states, torques = run.t, run.states, run.torques
    if settle_time > 0.0:
        n = max(1, math.ceil(settle_time / period - 1e-9))
        t_after = tf + np.arange(n + 1) * (settle_time / n)
        coast = direct_simulate(plant_params, states[-1], t_after, np.zeros((n + 1, 2)))
        t_all = np.concatenate([t_all, t_after[1:]])
        states = np.vstack([states, coast.states[1:]])
        torques = np.vstack([torques, np.zeros((n, 2))])
    share = float(np.mean(np.any(np.abs(T) >= (1 - AT_LIMIT_TOL) * torque_limit, axis=1)))
    return _summary(
        "open_loop",
        reference,
        t_all,
        states,
        torques,
        np.minimum(t_all, tf),
        np.ones(t_all.size),
        np.ones((t_all.size, 2)),
        np.full((t_all.size, 7), np.nan),
        torque_limit,
        share * tf / (tf + settle_time),
        0.0,
        float(np.max(np.abs(T))),
        tf,
    )


def track(
    plan: PlanResult,
    robot: RobotParams,
    torque_limit: float,
    perturbation: PlantPerturbation | None = None,
    controller: ControllerOptions | None = None,
    simulation: SimulationOptions | None = None,
    *,
    torque_loop: TorqueLoop | None = None,
    motor: MotorParams | None = None,
) -> Comparison:
    """Closed and open loop of ``plan`` on the plant ``perturbation.apply(robot)``.

    Args:
        plan: a successful plan.
        robot: the planning model (the problem's robot); the gains are designed on it.
        torque_limit: T_max [N m] (the plan's ``limits.motor_torque``).
        perturbation: how the plant differs from ``robot`` (identity by default).
        controller, simulation: options.
        torque_loop: the closed loop's torque loop (by default the one
            ``simulation.torque_loop`` names, see :func:`closed_loop`).
        motor: the SRM for ``simulation.torque_loop="srm"`` (default profile when None).
    """
    ref = Reference.from_plan(plan)
    copts = controller or ControllerOptions()
    sopts = simulation or SimulationOptions()
    plant = (perturbation or PlantPerturbation()).apply(robot)
    g = compute_gains(ref, robot, torque_limit, copts)
    cl = closed_loop(ref, g, robot, plant, copts, sopts, torque_loop=torque_loop, motor=motor)
    ol = open_loop(ref, plant, torque_limit, sopts.settle_time, g.period)
    return Comparison(closed_loop=cl, open_loop=ol, plant=plant, gains=g)

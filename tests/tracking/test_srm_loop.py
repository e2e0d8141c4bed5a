"""The tracking bounds with the SRM drives in the loop: they hold within a factor 2.

The closed loop of ``test_tracking_bounds.py`` and ``test_integral_action.py`` again, with the
switching-level drives of :mod:`model.srm` (default 8/6 48 V motor, 2 us step, hysteresis
current control, torque sharing) between the controller and the plant instead of the ideal
torque loop (:class:`tracking.SrmTorqueLoop`: motor speeds held over each 10 ms period, the
drives' mean torque over half-substeps delivered at the RK4 nodes). Bounds are twice the
ideal loop's:

- plant +20 % platform mass, +20 % platform inertia, wheel radius -3 %, every scenario:
  final error <= 4 cm, largest cross-track error <= 10 cm;
- unknown rolling resistance C_rr = 0.03, with integral action: final error <= 2 cm
  (straight-10m only, to keep the run time down; the ideal test also runs square-4m);
- nominal plant: the path within 4 mm of the plan (2 x the ideal loop's 2 mm), as the
  largest cross-track error on the session plans of every scenario and on every scenario
  planned with ``limits.motor_envelope`` (the plans meant for this drive), the latter also
  arriving within 2 x 0.05 s of the plan's clock;
- the same bounds on staircase-tight from three more initial rotor angles, each of which
  took the robot 60-120 mm off the path before the governor kept a torque reserve.

Why the clock only on envelope plans, and the one known exception: the scenario plans are
planned without the drive's torque-speed envelope and ask for up to 0.6-0.8 N m of braking
with the outer wheel's motor at 200-290 rad/s, where this drive's braking envelope is far
lower (0.60 N m at 167 rad/s and falling, ``docs/srm.md``). The drive then brakes less than
commanded and the controller's time governor re-times the reference: the robot stays on the
path but not on the plan's clock (long-route-30: 0.4 mm off the path, 0.5 s late).
warehouse-aisles asks for 3.7 x the drive's braking envelope at 276 rad/s in its aisle
turns, and there no controller can keep the path: 24 mm (strict ``xfail``; its envelope
plan is followed to 0.6 mm). On plans inside the envelope the robot keeps to the path and
nearly to the clock: the governor re-times a plan at the limit for the drive's 0.3-1 %
shortfall and keeps a torque reserve of 1 % of T_max for the feedback, at most half that
share of the plan's time (0.14-0.16 s on slalom-10 and long-route-30).

staircase-tight, a plan at 99 % or more of the torque limit 98 % of the time, went 124 mm
off the path here until the controller's estimator dead band came down from 2 % to 0.2 % and
the governor gain k_g from 10 to 3 /s: the drive delivers its command to 0.3 % on average,
and a torque loop that much weaker was inside the old dead band, so nothing slowed the
reference while the feedback had no torque left (the ideal loop at 99.5 % of the command: 46
mm then, 0.08 mm now).

Torques: the controller's command is saturated at T_max. What the drive delivers may exceed
it by the drive's own tolerances: every period's mean within 3 % of T_max above the period's
mean command (the drive's validated accuracy over 10 ms buckets, ``docs/srm.md``), and the
phase currents within the current limit. Every delivered node value is a mean over half a
substep (0.5 ms), which still carries the hysteresis controller's torque ripple: those are
held within twice ``TRACKING_TOLERANCE`` (10 % of T_max; up to +7.7 % observed on staircase-
tight, a plan at the limit almost throughout), the same factor 2 applied to the drive's
tracking-flag tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from model.params import RobotParams
from model.srm.motor import TRACKING_TOLERANCE
from planners import PlanProblem, plan
from tests.tracking.conftest import PERTURBED, SCENARIOS, Planned, scenario_request
from tracking import (
    ControllerOptions,
    PlantPerturbation,
    Reference,
    RunResult,
    SrmLoopStats,
    SrmTorqueLoop,
    closed_loop,
    compute_gains,
)

FACTOR = 2.0
NOMINAL_BOUND = FACTOR * 2e-3  # m
NOMINAL_FINAL = FACTOR * 1e-3  # m
FINAL_BOUND = FACTOR * 0.02  # m
CROSS_TRACK_BOUND = FACTOR * 0.05  # m
INTEGRAL_BOUND = FACTOR * 0.01  # m
ARRIVAL_BOUND = FACTOR * 0.05  # s
PERIOD_TOLERANCE = 0.03  # of T_max, the drive's accuracy over 10 ms
ROLLING = PlantPerturbation(rolling_resistance=0.03, rolling_smoothing_speed=1e-3)
ENVELOPE_SCENARIOS = SCENARIOS

NOMINAL_SCENARIOS = SCENARIOS
KNOWN: dict[str, str] = {
    "warehouse-aisles": "its plan brakes at 3.7 x the drive's braking envelope at 276 rad/s "
    "in the aisle turns: 24 mm off the path (0.6 mm on its envelope plan)",
}


@dataclass(frozen=True)
class SrmRun:
    run: RunResult
    stats: SrmLoopStats
    current_limit: float


def srm_run(
    reference: Reference,
    problem: PlanProblem,
    plant: RobotParams,
    controller: ControllerOptions | None = None,
    initial_rotor_angle: float = 0.0,
) -> SrmRun:
    """Closed loop with the SRM drives of ``problem.motor`` on ``plant`` (rotors starting at
    ``initial_rotor_angle`` [rad])."""
    opts = controller or ControllerOptions()
    limit = problem.resolved().limits.motor_torque
    g = compute_gains(reference, problem.robot, limit, opts)
    loop = SrmTorqueLoop(plant, problem.motor, initial_rotor_angle=initial_rotor_angle)
    run = closed_loop(reference, g, problem.robot, plant, opts, torque_loop=loop)
    return SrmRun(run, loop.stats, problem.motor.current_limit)


def check_torques(name: str, r: SrmRun, limit: float) -> None:
    """The delivered torques stay within the drive's own tolerances of the limit."""
    s = r.stats
    period = float(np.max(s.max_period_torque))
    print(
        f"{name}: SRM max |T| delivered {r.run.max_torque:.4f} N m "
        f"({(r.run.max_torque / limit - 1) * 100:+.2f} % of {limit} N m), largest period mean "
        f"{period:.4f} N m ({(period / limit - 1) * 100:+.2f} %), period error <= "
        f"{np.max(s.max_period_error) * 1e3:.1f} mN m, mean relative error "
        f"{np.max(s.mean_relative_error) * 100:.2f} %, peak phase current "
        f"{np.max(s.peak_current):.2f} A, flagged buckets {s.flagged_buckets.astype(int)} of "
        f"{s.buckets}"
    )
    assert r.run.max_torque <= limit * (1.0 + FACTOR * TRACKING_TOLERANCE)
    assert np.all(np.abs(r.run.torques) <= limit * (1.0 + FACTOR * TRACKING_TOLERANCE))
    assert np.all(s.max_period_torque <= (1.0 + PERIOD_TOLERANCE) * limit)
    assert np.all(s.peak_current <= r.current_limit)


def _known(names: tuple[str, ...] | list[str]) -> list[object]:
    return [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=KNOWN[n])) if n in KNOWN else n
        for n in names
    ]


@pytest.fixture(scope="module")
def srm_perturbed(planned: dict[str, Planned]) -> dict[str, SrmRun]:
    return {
        n: srm_run(p.reference, p.problem, PERTURBED.apply(p.problem.robot))
        for n, p in planned.items()
    }


@pytest.fixture(scope="module")
def srm_nominal(planned: dict[str, Planned]) -> dict[str, SrmRun]:
    return {
        n: srm_run(planned[n].reference, planned[n].problem, planned[n].problem.robot)
        for n in NOMINAL_SCENARIOS
    }


@pytest.fixture(scope="module")
def envelope_planned() -> dict[str, Planned]:
    """Scenarios planned with ``limits.motor_envelope`` (the drive's torque-speed envelope)."""
    out: dict[str, Planned] = {}
    for name in ENVELOPE_SCENARIOS:
        body = scenario_request(name)
        body["limits"] = {**body["limits"], "motor_envelope": True}
        problem = PlanProblem.from_request(body)
        result = plan(problem)
        assert result.status.ok, f"{name}: {result.status} {result.message}"
        out[name] = Planned(problem, result, Reference.from_plan(result))
    return out


def _time_indexed(reference: Reference, run: RunResult) -> float:
    inside = run.t <= reference.duration + 1e-9
    d = run.states[inside, :2] - reference.state(run.t[inside])[:, :2]
    return float(np.max(np.hypot(d[:, 0], d[:, 1])))


@pytest.mark.parametrize("name", SCENARIOS)
def test_srm_wrong_model_closed_loop_holds(
    name: str, planned: dict[str, Planned], srm_perturbed: dict[str, SrmRun]
) -> None:
    p, r = planned[name], srm_perturbed[name]
    cl = r.run
    print(
        f"{name}: SRM in the loop, +20 % plant: final {cl.final_error * 1e3:.3f} mm, max "
        f"cross-track {cl.max_cross_track_error * 1e3:.3f} mm, rms "
        f"{cl.rms_cross_track_error * 1e3:.3f} mm, arrival +"
        f"{cl.arrival_time - p.reference.duration:.2f} s"
    )
    assert cl.final_error <= FINAL_BOUND
    assert cl.max_cross_track_error <= CROSS_TRACK_BOUND
    assert not cl.diverged
    assert cl.arrival_time > p.reference.duration
    assert np.min(cl.speed_scale) < 0.99
    check_torques(name, r, p.torque_limit)


def test_srm_integral_removes_rolling_resistance_error(planned: dict[str, Planned]) -> None:
    p = planned["straight-10m"]
    tf = p.reference.duration
    r = srm_run(p.reference, p.problem, ROLLING.apply(p.problem.robot))
    cl = r.run
    mid = (cl.t > tf / 3) & (cl.t < 2 * tf / 3)
    lag = float(np.median(cl.controller_error[mid, 0]))
    print(
        f"straight-10m, C_rr = 0.03, SRM in the loop: final {cl.final_error * 1e3:.4f} mm, "
        f"cruise lag {lag * 1e3:.3f} mm"
    )
    assert cl.final_error <= INTEGRAL_BOUND
    assert abs(lag) <= FACTOR * 0.5e-3
    assert not cl.diverged
    check_torques("straight-10m C_rr", r, p.torque_limit)


@pytest.mark.parametrize("name", _known(NOMINAL_SCENARIOS))
def test_srm_nominal_path_within_4mm(
    name: str, planned: dict[str, Planned], srm_nominal: dict[str, SrmRun]
) -> None:
    p, r = planned[name], srm_nominal[name]
    run = r.run
    bound = NOMINAL_BOUND
    print(
        f"{name}: SRM in the loop, nominal: max cross-track "
        f"{run.max_cross_track_error * 1e3:.3f} mm (bound {bound * 1e3:.2f} mm), final "
        f"{run.final_error * 1e3:.4f} mm, max |p(t) - p_plan(t)| "
        f"{_time_indexed(p.reference, run) * 1e3:.3f} mm, arrival "
        f"{run.arrival_time - p.reference.duration:+.3f} s"
    )
    check_torques(name, r, p.torque_limit)
    assert not run.diverged
    assert run.max_cross_track_error <= bound
    assert run.final_error <= NOMINAL_FINAL


@pytest.mark.parametrize("angle", [0.01, 0.15, 0.3])
def test_srm_at_the_limit_keeps_the_path_from_any_rotor_angle(
    planned: dict[str, Planned], angle: float
) -> None:
    """staircase-tight is planned at 99 % of the torque limit or more for 98 % of its time.
    The robot's start does not choose the rotors' angle; from these initial angles, without
    the governor's torque reserve (``governor_reserve`` 0), the robot left the path by
    60-120 mm (it held 0.3 mm from 8 of 11 angles tried), at a 1 or a 2 us drive step alike.
    With the reserve the feedback keeps 1 % of T_max wherever the estimator sees the drive
    deliver less than commanded."""
    p = planned["staircase-tight"]
    run = srm_run(p.reference, p.problem, p.problem.robot, initial_rotor_angle=angle).run
    print(
        f"staircase-tight, rotors at {angle} rad: max cross-track "
        f"{run.max_cross_track_error * 1e3:.3f} mm, final {run.final_error * 1e3:.4f} mm, "
        f"arrival {run.arrival_time - p.reference.duration:+.3f} s"
    )
    assert not run.diverged
    assert run.max_cross_track_error <= NOMINAL_BOUND
    assert run.final_error <= NOMINAL_FINAL
    assert run.arrival_time - p.reference.duration <= ARRIVAL_BOUND


@pytest.mark.parametrize("name", ENVELOPE_SCENARIOS)
def test_srm_nominal_keeps_to_an_envelope_plan(
    name: str, envelope_planned: dict[str, Planned]
) -> None:
    """On a plan inside the drive's envelope the robot keeps to the path and nearly to the
    plan's clock: within ARRIVAL_BOUND plus what the governor's torque reserve r costs by
    design. The drive delivers its command to ~0.3 % on average; the controller's estimator
    sees that (dead band 0.2 %) and the governor re-times the reference rather than saturate
    on a plan at the limit, keeping r of T_max for the feedback: the speed scale
    sqrt(1 - r) ~ 1 - r / 2 where the plan is at the limit, at most (r / 2) t_f late
    (long-route-30, 47 s: 0.16 s with r = 1 %). The time-indexed distance |p(t) - p_plan(t)|
    (printed) is that re-timing, not a path error."""
    p = envelope_planned[name]
    r = srm_run(p.reference, p.problem, p.problem.robot)
    run = r.run
    tf = p.reference.duration
    worst = _time_indexed(p.reference, run)
    bound = NOMINAL_BOUND
    print(
        f"{name} (envelope plan, {tf:.3f} s): SRM in the loop, nominal: max |p(t) - p_plan(t)| "
        f"{worst * 1e3:.3f} mm, max cross-track {run.max_cross_track_error * 1e3:.3f} mm "
        f"(bound {bound * 1e3:.2f} mm), final {run.final_error * 1e3:.4f} mm, arrival "
        f"{run.arrival_time - tf:+.3f} s"
    )
    assert run.max_cross_track_error <= bound
    reserve = ControllerOptions().governor_reserve
    assert abs(run.arrival_time - tf) <= ARRIVAL_BOUND + 0.5 * reserve * tf
    assert run.final_error <= NOMINAL_FINAL
    assert not run.diverged
    check_torques(name, r, p.problem.resolved().limits.motor_torque)

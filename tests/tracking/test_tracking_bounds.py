"""The closed-loop tracking bounds (the paper's Fig. 3), on every scenario.

- Nominal plant, ideal torque loop: the closed-loop path within 2 mm of the plan at every
  sample. The comparison is time-indexed (the robot's position at t against the plan's at
  t), which is stronger than a path distance. It needs plans whose positions agree with the
  integral of their own V (cos psi, sin psi) (:func:`tracking.kinematic_inconsistency`); the
  planner refines its mesh until they do to 1.5 mm per 0.5 s
  (``planners.checks.inconsistent_segments``), and the test checks that too.
- Plant +20 % platform mass, +20 % platform inertia, wheel radius -3 %: the open-loop error
  at the goal is reported (and large), the closed-loop final error <= 2 cm, the largest
  cross-track error <= 5 cm, and the torques never beyond the limit.
"""

from __future__ import annotations

import numpy as np
import pytest

from planners.checks import CONSISTENCY_TOLERANCE
from tests.tracking.conftest import SCENARIOS, Planned
from tracking import Comparison, RunResult, kinematic_inconsistency

NOMINAL_BOUND = 2e-3  # m
FINAL_BOUND = 0.02  # m
CROSS_TRACK_BOUND = 0.05  # m
OPEN_LOOP_LARGE = 0.10  # m


@pytest.mark.parametrize("name", SCENARIOS)
def test_nominal_within_2mm_of_plan(
    name: str, planned: dict[str, Planned], nominal_runs: dict[str, RunResult]
) -> None:
    p, run = planned[name], nominal_runs[name]
    tf = p.reference.duration
    inside = run.t <= tf + 1e-9
    ref = p.reference.state(run.t[inside])
    dev = np.hypot(*(run.states[inside, :2] - ref[:, :2]).T)
    worst = float(np.max(dev))
    own = kinematic_inconsistency(p.reference, 0.5)
    bound = NOMINAL_BOUND
    assert own <= CONSISTENCY_TOLERANCE * (1 + 1e-6), own
    print(
        f"{name}: nominal max |p(t) - p_plan(t)| = {worst * 1e3:.3f} mm, max cross-track "
        f"{run.max_cross_track_error * 1e3:.3f} mm, final {run.final_error * 1e3:.4f} mm; "
        f"plan's own kinematic inconsistency (0.5 s) {own * 1e3:.3f} mm"
    )
    assert worst <= bound, (name, worst, own)
    assert run.max_cross_track_error <= bound
    # and the robot keeps to the plan's timing: the reference was never re-timed noticeably
    assert abs(run.arrival_time - tf) <= 0.05
    assert run.final_error <= 1e-3
    assert not run.diverged


@pytest.mark.parametrize("name", SCENARIOS)
def test_wrong_model_open_loop_is_off_and_closed_loop_holds(
    name: str, planned: dict[str, Planned], perturbed_runs: dict[str, Comparison]
) -> None:
    p, c = planned[name], perturbed_runs[name]
    cl, ol = c.closed_loop, c.open_loop
    limit = p.torque_limit
    print(
        f"{name}: open loop final {ol.final_error * 1e3:.1f} mm (max cross-track "
        f"{ol.max_cross_track_error * 1e3:.1f} mm); closed loop final "
        f"{cl.final_error * 1e3:.3f} mm, max cross-track {cl.max_cross_track_error * 1e3:.3f} "
        f"mm, rms {cl.rms_cross_track_error * 1e3:.3f} mm, arrival +"
        f"{cl.arrival_time - p.reference.duration:.2f} s, max |T| {cl.max_torque:.4f} / "
        f"{limit} N m, at the limit {cl.saturation_share:.1%}"
    )
    assert ol.final_error > OPEN_LOOP_LARGE
    assert cl.final_error <= FINAL_BOUND
    assert cl.max_cross_track_error <= CROSS_TRACK_BOUND
    assert cl.max_torque <= limit * (1.0 + 1e-12)
    assert np.all(np.abs(cl.torques) <= limit * (1.0 + 1e-12))
    assert not cl.diverged
    # the controller found the plant heavier and slowed the reference down
    assert cl.arrival_time > p.reference.duration
    assert np.min(cl.speed_scale) < 0.99

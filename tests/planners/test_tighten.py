"""Row families tightened where refining the mesh did not hold them between the points
(:func:`planners.solve._tighten`, ``tighten`` of :func:`planners.bounds.nlp_bounds`).

The motor power and the lateral acceleration are rows of g at each interval's three Radau
points and its midpoint; between those points nothing bounds them. Where a time-optimal plan
drives one to a short peak, refining the mesh moves the peak but need not lower it. After
the refinement rounds the planner holds the points of such a segment at 1 / r of the bound,
r the ratio it still passes the limit by. The two requests here are random requests
(``bench/random_requests_bench.py --seed 4242``, cases 24 and 32) that ended ``acceptable``
with the limit passed by 0.13 % and 0.10 % before.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import planners.solve as solve_module
from planners import PlanProblem, PlanStatus, plan
from planners.bounds import nlp_bounds
from planners.checks import DENSE_TOLERANCE, row_families
from planners.guess import initial_guess
from planners.mesh import active_families
from planners.transcription import Layout, TranscriptionCache

#: an S-bend into a stop whose lateral acceleration peaks inside one interval
LATERAL_PEAK: dict[str, Any] = {
    "waypoints": [
        {"x": 0.0, "y": 0.0},
        {"x": 0.7615315142064065, "y": -0.18094153086878995},
        {"x": 0.7589688001412825, "y": -1.3548880672732757, "stop": True},
        {"x": 4.505248334743313, "y": -3.355120631108816},
        {"x": 4.611412442692033, "y": -2.740712629719364},
    ],
    "limits": {
        "motor_torque": 0.7126304410676023,
        "speed": 1.8182367956554326,
        "lateral_acceleration": 0.7688926685612152,
    },
}
#: a power-limited route in a corridor, reversing allowed
POWER_PEAK: dict[str, Any] = {
    "waypoints": [
        {"x": 0.0, "y": 0.0},
        {"x": -0.7157443835362237, "y": -1.5983592401972968},
        {"x": 1.9326372755706984, "y": -2.854085989995563},
        {"x": 3.766265950107438, "y": -0.6164339298605719},
        {"x": 4.153107101851466, "y": 2.9119735297786407},
    ],
    "limits": {
        "motor_torque": 1.424410052440368,
        "motor_power": 25.134103615792192,
        "motor_speed": 315.4353633730177,
        "motor_torque_rate": 6086.083500297978,
    },
    "corridor": 0.3799018162244389,
    "allow_reverse": True,
}


def test_row_families_are_the_ones_bounded_at_points_only() -> None:
    """The families with rows of g at the path points: power and lateral acceleration (the
    torque and speed are simple bounds, yaw rate and motor speed hulls)."""
    assert {f.name for f in row_families()} == {"motor_power", "lateral_acceleration"}


def test_nlp_bounds_tightens_one_family_on_its_segments_only() -> None:
    """``tighten`` scales that family's path rows on the intervals of the segments given,
    and nothing else: the other family's rows, the simple bounds and the other segments
    keep their bounds."""
    problem = PlanProblem.from_request(
        {
            "waypoints": [{"x": 0, "y": 0}, {"x": 2, "y": 0}, {"x": 3, "y": 1.5}, {"x": 3, "y": 3}],
            "limits": {"motor_torque": 0.6, "motor_power": 60.0, "lateral_acceleration": 1.0},
        }
    )
    layout = Layout((4, 5, 3), active_families(problem))
    guess = initial_guess(problem)
    psi = np.interp(guess.waypoint_times, guess.t, guess.psi)
    plain = nlp_bounds(problem, layout, psi, use_duration=False)
    factor = np.array([1.0, 0.9, 1.0])
    tight = nlp_bounds(
        problem, layout, psi, use_duration=False, tighten={"lateral_acceleration": factor}
    )
    np.testing.assert_array_equal(tight.lbw, plain.lbw)
    np.testing.assert_array_equal(tight.ubw, plain.ubw)
    changed = np.flatnonzero(tight.ubg != plain.ubg)
    np.testing.assert_array_equal(changed, np.flatnonzero(tight.lbg != plain.lbg))
    np.testing.assert_allclose(tight.ubg[changed] / plain.ubg[changed], 0.9, rtol=1e-15)
    np.testing.assert_allclose(tight.lbg[changed] / plain.lbg[changed], 0.9, rtol=1e-15)
    # one row at each of the 3 Radau points and the midpoint of segment 1's 5 intervals
    assert changed.size == 5 * 4
    path = layout.rows("path")
    in_segment_1 = path[layout.segment_of_interval() == 1].ravel()
    assert np.all(np.isin(changed, in_segment_1))
    # the power rows there keep theirs: 2 motors x 4 points per interval of segment 1
    unchanged = np.setdiff1d(in_segment_1, changed)
    np.testing.assert_array_equal(tight.ubg[unchanged], plain.ubg[unchanged])
    assert np.sum(np.isfinite(plain.ubg[unchanged]) & (plain.ubg[unchanged] > 0)) >= 5 * 8


@pytest.mark.parametrize(
    ("request_", "family"),
    [(LATERAL_PEAK, "lateral_acceleration"), (POWER_PEAK, "motor_power")],
    ids=["lateral_acceleration", "motor_power"],
)
def test_a_peak_between_points_is_held(
    request_: dict[str, Any], family: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With the tightening the plan holds the limit on the dense check and is ``optimal``,
    and so is a repeat of it, in one solve; without it (the control) the same request ends
    ``acceptable``, slowed down uniformly until the limit holds (0.13 % and 0.10 % slower
    than the tightened plan), and without the slow-down too, the limit passed beyond the
    dense tolerance and named. The tightening costs under 0.05 % of the duration."""
    problem = PlanProblem.from_request(request_)
    cache = TranscriptionCache()
    held = plan(problem, cache=cache)
    assert held.status is PlanStatus.optimal, held.message
    assert held.verification is not None and held.duration is not None
    assert held.verification.dense_limit_ratios[family] <= 1.0 + DENSE_TOLERANCE

    # a repeat starts from the mesh and the bounds the first call ended on: one solve of
    # the whole route on them, which the local repairs' plan may leave a little behind
    again = plan(problem, cache=cache)
    assert again.status is PlanStatus.optimal, again.message
    assert again.solver.solves == 1 and again.solver.refinements == 0
    assert again.verification is not None
    assert again.verification.dense_limit_ratios[family] <= 1.0 + DENSE_TOLERANCE
    assert again.duration is not None
    assert held.duration * (1 - 2e-3) <= again.duration <= held.duration * (1 + 1e-5)

    monkeypatch.setattr(solve_module, "_tighten", lambda asm, checked: set())
    slowed = plan(problem, cache=TranscriptionCache())
    monkeypatch.setattr(solve_module, "_slowed", lambda *args: None)
    passed = plan(problem, cache=TranscriptionCache())
    assert passed.status is PlanStatus.acceptable
    assert family in passed.message
    assert passed.verification is not None and passed.duration is not None
    assert passed.verification.dense_limit_ratios[family] > 1.0 + DENSE_TOLERANCE
    assert held.duration == pytest.approx(passed.duration, rel=5e-4)
    # without the tightening the plan is slowed down uniformly until the limit holds
    # (planners/time_scaling.py): acceptable, the excess named, slower than the tightened plan
    assert slowed.status is PlanStatus.acceptable
    assert f"the optimised plan exceeds: {family} x" in slowed.message
    assert "% slower" in slowed.message
    assert slowed.verification is not None and slowed.duration is not None
    assert max(slowed.verification.dense_limit_ratios.values()) <= 1.0 + DENSE_TOLERANCE
    assert passed.duration < slowed.duration
    assert held.duration <= slowed.duration * (1 + 1e-5)

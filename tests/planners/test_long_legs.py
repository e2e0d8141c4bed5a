"""Long legs (tens to hundreds of metres): the heading may not wind by 2 pi where the eq. 9
rows cannot see it, and a long segment gets the intervals its ends need.

The rows read the heading psi only through cos psi and sin psi, so on a long straight leg a
heading wound by a turn or two meets them as well as a straight one; without bounds IPOPT's
early steps on long intervals found such plans (a spin of 19 rad on a 50 m x 50 m L, 52 rad
on a 300 m leg), which the dense check then rejected. The heading at every point is bounded
to the guess's range on its segment widened by HEADING_SLACK (:func:`planners.bounds.nlp_bounds`).

A 300 m leg into a stop, capped at 64 intervals (128 after refinement), passed the torque
limit by 0.2 % between the points where it brakes (``acceptable``); MAX_INITIAL_INTERVALS and
MAX_INTERVALS of :mod:`planners.mesh` are 256 and 512.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from planners import PlanProblem, PlanStatus, plan
from planners.bounds import HEADING_SLACK, nlp_bounds
from planners.guess import initial_guess
from planners.mesh import active_families, mesh_intervals
from planners.transcription import Layout, TranscriptionCache
from tests.planners.test_fleet import _check_plan

LIMITS = {"motor_torque": 0.6, "speed": 1.5}


def _route(points: list[tuple[float, float]], stop: bool = False) -> PlanProblem:
    """The route through ``points``, with a stop at each interior point if ``stop``."""
    waypoints: list[dict[str, float | bool]] = [{"x": x, "y": y} for x, y in points]
    for w in waypoints[1:-1]:
        w["stop"] = stop
    return PlanProblem.from_request({"waypoints": waypoints, "limits": LIMITS})


@pytest.mark.parametrize(
    ("points", "turn"),
    [
        ([(0.0, 0.0), (50.0, 0.0), (50.0, 50.0)], math.pi / 2),
        ([(0.0, 0.0), (300.0, 0.0), (500.0, 20.0)], math.atan2(20.0, 200.0)),
    ],
)
@pytest.mark.parametrize("stop", [False, True])
def test_long_legs_are_driven_without_winding_the_heading(
    points: list[tuple[float, float]], turn: float, stop: bool
) -> None:
    problem = _route(points, stop=stop)
    res = plan(problem, cache=TranscriptionCache())
    assert res.status is PlanStatus.optimal, res.message
    _check_plan(problem, res)
    tr = res.trajectory
    assert tr is not None and res.duration is not None
    # the heading sweeps the route's one turn, plus what cutting the corner takes
    assert float(np.ptp(tr.heading)) <= turn + 0.3
    # cruising at the speed limit: the legs' length / v_max, plus starting and stopping
    length = sum(math.dist(a, b) for a, b in itertools.pairwise(points))
    assert length / 1.5 - 1.0 < res.duration < length / 1.5 + (6.0 if stop else 4.0)


def test_heading_bounds_are_the_guess_range_of_each_segment_widened() -> None:
    problem = _route([(0.0, 0.0), (5.0, 0.0), (5.0, 5.0), (0.0, 5.0)]).resolved()
    guess = initial_guess(problem)
    layout = Layout(mesh_intervals(problem), active_families(problem))
    psi_w = np.interp(guess.waypoint_times, guess.t, guess.psi)
    b = nlp_bounds(problem, layout, psi_w, use_duration=False)
    seg = layout.segment_of_point()
    col = layout.state_index[:, 2]
    lo = np.minimum(psi_w[:-1], psi_w[1:])[seg] - HEADING_SLACK
    hi = np.maximum(psi_w[:-1], psi_w[1:])[seg] + HEADING_SLACK
    np.testing.assert_allclose(b.lbw[col], lo)
    np.testing.assert_allclose(b.ubw[col], hi)
    # a loop (2 pi) is outside, reversing (pi) inside
    assert math.pi + 1.0 < HEADING_SLACK < 2 * math.pi - 1.0

"""Dense routes (``examples/dense_routes.py``): a smooth path sent as points a few centimetres
to decimetres apart. The generator draws what its docstring says, and the planner drives
such a path in a handful of windows, not one per few points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from examples.dense_routes import MAX_CURVATURE, SPACING_RANGE, dense_route
from planners import PlanProblem, PlanStatus, plan
from planners.transcription import TranscriptionCache
from tests.planners.test_fleet import _check_plan


@pytest.mark.parametrize("seed", range(20))
def test_dense_route_is_a_smooth_path_of_even_spacing(seed: int) -> None:
    req = dense_route(60, seed)
    assert req == dense_route(60, seed)
    pts = np.array([[w["x"], w["y"]] for w in req["waypoints"]])
    assert pts.shape == (60, 2)
    d = np.diff(pts, axis=0)
    step = np.linalg.norm(d, axis=1)
    # chords of an arc-length spacing: a little shorter, never longer (rounded to 0.1 mm)
    assert SPACING_RANGE[0] * 0.99 <= step.min() and step.max() <= SPACING_RANGE[1] + 1e-3
    assert step.max() - step.min() <= 0.01 * step.max() + 2e-4
    # turning between chords <= curvature bound x spacing (plus the rounding's share)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(ang) + math.pi) % (2 * math.pi) - math.pi)
    assert turn.max() <= MAX_CURVATURE * step.max() * 1.01 + 2e-3
    PlanProblem.from_request(req)  # a valid request


def test_dense_routes_differ_from_seed_to_seed() -> None:
    firsts = {dense_route(10, s)["waypoints"][3]["x"] for s in range(20)}
    assert len(firsts) == 20


@pytest.mark.parametrize("seed", [0, 1])
def test_dense_route_of_200_points_is_planned_in_few_windows(seed: int) -> None:
    problem = PlanProblem.from_request(dense_route(200, seed))
    res = plan(problem, cache=TranscriptionCache(), processes=1)
    assert res.status is PlanStatus.optimal, res.message
    _check_plan(problem, res)
    # about 820 intervals: 5 solves for each of these two routes (windows, a junction),
    # 17 and 19 before a window had to span MIN_WINDOW_SECONDS of the guess
    assert res.solver.solves <= 10, res.solver
    assert res.duration is not None
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    assert length / 1.5 < res.duration < 2 * length / 1.5

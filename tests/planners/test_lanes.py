"""Per-segment corridors (lanes): ``corridor`` as a list of a half-width, ``{left, right}``
or null per segment, held on the dense check and named in a diagnosis."""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from planners import PlanProblem, PlanResult, PlanStatus, plan
from planners.checks import DENSE_TOLERANCE, lateral_offsets
from tests.planners.helpers import scenario_request

NARROW = 0.05  #: [m], the narrowed side


def _offsets(problem: PlanProblem, res: PlanResult) -> tuple[np.ndarray, np.ndarray]:
    """(segment of each returned sample, its signed lateral offset [m], left positive)."""
    tr = res.trajectory
    assert tr is not None and res.waypoint_times is not None
    wt = np.asarray(res.waypoint_times)
    seg = np.clip(np.searchsorted(wt, tr.t, side="right") - 1, 0, wt.size - 2)
    return seg, lateral_offsets(problem, np.column_stack([tr.x, tr.y]), seg)


@cache
def _free() -> tuple[PlanProblem, PlanResult]:
    problem = PlanProblem.from_request(scenario_request("warehouse-aisles"))
    return problem, plan(problem)


def _narrowed() -> dict[str, Any]:
    """warehouse-aisles with the right side of its first two aisles narrowed to 5 cm (where
    the free plan swings out before each left turn), a 0.5 m corridor on the fourth
    segment and none on the others."""
    req = scenario_request("warehouse-aisles")
    req["corridor"] = [
        {"left": 1.0, "right": NARROW},
        {"left": 1.0, "right": NARROW},
        None,
        0.5,
        None,
    ]
    return req


def test_narrowed_side_is_held_and_the_free_plan_would_not_hold_it() -> None:
    free_problem, free = _free()
    seg, lat = _offsets(free_problem, free)
    # the constraint bites: without it the plan goes further than 5 cm to the right there
    assert -lat[seg <= 1].min() > 2 * NARROW
    problem = PlanProblem.from_request(_narrowed())
    res = plan(problem)
    assert res.status.ok, res.message
    assert res.verification is not None and free.duration is not None
    assert res.verification.dense_limit_ratios["corridor"] <= 1 + DENSE_TOLERANCE
    seg, lat = _offsets(problem, res)
    assert -lat[seg <= 1].min() <= NARROW * (1 + DENSE_TOLERANCE)
    assert lat[seg <= 1].max() <= 1.0
    assert np.abs(lat[seg == 3]).max() <= 0.5 * (1 + DENSE_TOLERANCE)
    assert res.duration is not None and res.duration >= free.duration * (1 - 1e-4)
    assert res.verification.resim_final_error <= 0.01


def test_lanes_as_numbers_equal_the_scalar_corridor() -> None:
    req = scenario_request("square-4m")
    scalar = plan(PlanProblem.from_request({**req, "corridor": 0.1}))
    listed = plan(PlanProblem.from_request({**req, "corridor": [0.1] * 4}))
    lanes = [{"left": 0.1, "right": 0.1}] * 4
    sided = plan(PlanProblem.from_request({**req, "corridor": lanes}))
    assert scalar.duration is not None
    assert listed.duration == pytest.approx(scalar.duration, rel=1e-9)
    assert sided.duration == pytest.approx(scalar.duration, rel=1e-9)


def test_too_narrow_lane_for_the_duration_names_the_segment_and_side() -> None:
    """A fixed duration the free plan meets but the narrowed lanes cannot: infeasible, and
    the diagnosis names the lanes the plan without them leaves."""
    problem = PlanProblem.from_request(_narrowed())
    res = plan(problem)
    _, free = _free()
    assert res.duration is not None and free.duration is not None
    duration = 0.5 * (free.duration + res.duration)
    assert free.duration < duration < res.duration
    req = {**_narrowed(), "duration": duration, "objective": "energy"}
    out = plan(PlanProblem.from_request(req))
    assert out.status is PlanStatus.infeasible, out.message
    assert out.diagnosis is not None
    assert {"corridor[0].right", "corridor[1].right"} & set(out.diagnosis.culprits), out.diagnosis


@pytest.mark.parametrize(
    ("corridor", "loc"),
    [
        ([0.1, 0.1], ("corridor",)),  # one entry per segment (4 here)
        ([0.1, {"left": 0.0, "right": 0.1}, None, None], ("corridor", 1, "left")),
        ([0.1, {"left": 0.1}, None, None], ("corridor", 1, "right")),
    ],
)
def test_bad_lane_lists_are_validation_errors(corridor: list[Any], loc: tuple[Any, ...]) -> None:
    req = {**scenario_request("square-4m"), "corridor": corridor}
    with pytest.raises(ValidationError) as err:
        PlanProblem.from_request(req)
    locs = {_field_path(e["loc"]) for e in err.value.errors()}
    assert loc in locs, locs


def _field_path(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    """A loc without pydantic's union member tags (``constrained-float``, ``list[...]``, a
    class name), as the service reports it."""
    return tuple(
        p for p in loc if isinstance(p, int) or not ("[" in p or "-" in p or p[:1].isupper())
    )

"""The corridor along the axes (:class:`planners.constraints.BoxCorridor`): the rectangles of
:class:`~planners.constraints.Corridor`, imposed at the Radau points as simple bounds on x
and y, the plan of the rows; an aisle grid turned off the axes solved in its own frame
(:func:`planners.spans.solve_span`), the plan of the route itself turned."""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np
import pytest

from planners import PlanProblem, PlanResult, constraints, plan
from planners.bounds import nlp_bounds
from planners.checks import DENSE_TOLERANCE, lateral_offsets
from planners.collocation import DEGREE
from planners.constraints import corridor_offsets, lane_grid_angle
from planners.guess import initial_guess
from planners.mesh import active_families, mesh_intervals
from planners.spans import Counters, Span, solve_span
from planners.transcription import Layout, TranscriptionCache
from tests.planners.helpers import scenario_request


def _rotated(req: dict[str, Any], angle: float) -> dict[str, Any]:
    """``req`` with its waypoints (and any headings) turned by ``angle`` [rad] about the
    origin."""
    c, s = math.cos(angle), math.sin(angle)
    waypoints = []
    for w in req["waypoints"]:
        w = dict(w)
        w["x"], w["y"] = c * w["x"] - s * w["y"], s * w["x"] + c * w["y"]
        if w.get("heading") is not None:
            w["heading"] += angle
        waypoints.append(w)
    return {**req, "waypoints": waypoints}


def _families(req: dict[str, Any]) -> tuple[str, ...]:
    return active_families(PlanProblem.from_request(req))


def _grid(req: dict[str, Any]) -> float | None:
    return lane_grid_angle(PlanProblem.from_request(req))


def test_the_form_follows_the_directions_of_the_segments_with_a_lane() -> None:
    req = {**scenario_request("warehouse-aisles"), "corridor": 0.5}
    assert _families(req) == ("corridor_box",)
    assert _grid(req) == 0.0
    # an aisle grid in a map frame turned by 0.3 rad: the rows in that frame, the box in
    # the grid's own (solve_span turns the NLP, next tests)
    assert _families(_rotated(req, 0.3)) == ("corridor",)
    assert _grid(_rotated(req, 0.3)) == pytest.approx(0.3, abs=1e-12)
    assert _grid(_rotated(req, -0.3)) == pytest.approx(math.pi / 2 - 0.3, abs=1e-12)
    assert _families(_rotated(req, math.pi / 2)) == ("corridor_box",)
    assert _families({**req, "corridor": None}) == ()
    assert _grid({**req, "corridor": None}) is None
    # only the segments with a lane count: a diagonal one without a lane keeps the box
    bent = {
        "waypoints": [{"x": 0, "y": 0}, {"x": 4, "y": 0}, {"x": 6, "y": 2}, {"x": 6, "y": 5}],
        "limits": {"motor_torque": 0.6, "speed": 1.5},
    }
    assert _families({**bent, "corridor": [0.5, None, 0.3]}) == ("corridor_box",)
    assert _families({**bent, "corridor": [0.5, 0.4, 0.3]}) == ("corridor",)
    assert _grid({**bent, "corridor": [0.5, 0.4, 0.3]}) is None  # 45 degrees: no one grid
    assert _grid({**bent, "corridor": [None, 0.4, None]}) == pytest.approx(math.pi / 4)


def test_the_box_costs_two_rows_per_interval_where_the_rows_cost_eight() -> None:
    mesh = (6, 8, 5)
    free, rows, box = (Layout(mesh, f) for f in ((), ("corridor",), ("corridor_box",)))
    N = sum(mesh)
    # without a corridor the interior positions are no variables (2 points x 2 per
    # interval), nor are their four collocation rows (planners.transcription.Shape)
    inner = 2 * (DEGREE - 1)
    assert rows.n_g - free.n_g == 2 * (DEGREE + 1) * N + inner * N
    assert box.n_g - free.n_g == 2 * N + inner * N
    assert box.n_w == rows.n_w == free.n_w + inner * N


def test_the_bounds_at_the_radau_points_are_the_rectangles() -> None:
    """Every box corner, mapped to its (lateral, longitudinal) offset by the rows' own
    function, is a corner of the segment's rectangle: -right or left, -c or L + c."""
    lanes = [
        {"left": 0.3, "right": 0.1},
        {"left": 0.2, "right": 0.5},
        None,
        {"left": 0.05, "right": 0.4},
    ]
    req = {**scenario_request("square-4m"), "corridor": lanes}
    problem = PlanProblem.from_request(req)
    families = active_families(problem)
    assert families == ("corridor_box",)
    layout = Layout(mesh_intervals(problem), families)
    b = nlp_bounds(problem, layout, np.zeros(layout.n_segments + 1), use_duration=False)
    si = layout.state_index[1:].reshape(layout.n_intervals, DEGREE, -1)
    seg = layout.segment_of_interval()
    pts = np.array([[w.x, w.y] for w in problem.waypoints])
    z, w0, w1 = ca.SX.sym("z", 7), ca.SX.sym("w0", 2), ca.SX.sym("w1", 2)
    offsets = ca.Function("offsets", [z, w0, w1], [corridor_offsets(z, w0, w1)])
    checked = 0
    for j in range(layout.n_intervals):
        k = int(seg[j])
        for r in range(DEGREE):
            ix, iy = si[j, r, 0], si[j, r, 1]
            lo, hi = b.lbw[[ix, iy]], b.ubw[[ix, iy]]
            if np.all(lo == hi):
                assert np.allclose(lo, pts[k + 1])  # the segment's end: its waypoint
                continue
            if lanes[k] is None:
                assert np.all(np.isinf(lo)) and np.all(np.isinf(hi))
                continue
            lane = lanes[k]
            assert lane is not None
            left, right = lane["left"], lane["right"]
            c, length = max(left, right), float(np.linalg.norm(pts[k + 1] - pts[k]))
            got = set()
            for x in (lo[0], hi[0]):
                for y in (lo[1], hi[1]):
                    zz = np.array([x, y, 0, 0, 0, 0, 0.0])
                    lat, lon = np.asarray(offsets(zz, pts[k], pts[k + 1])).ravel()
                    got.add((round(float(lat), 9), round(float(lon), 9)))
            want = {(round(a, 9), round(e, 9)) for a in (-right, left) for e in (-c, length + c)}
            assert got == want, (j, r)
            checked += 1
    assert checked > 2 * layout.n_intervals


def _plan(req: dict[str, Any]) -> tuple[PlanProblem, PlanResult]:
    problem = PlanProblem.from_request(req)
    return problem, plan(problem, cache=TranscriptionCache())


def _narrow() -> tuple[dict[str, Any], PlanResult]:
    """staircase-tight in a 10 cm corridor, which its free plan leaves by 2 cm (the free
    plan as well)."""
    req = scenario_request("staircase-tight")
    free_problem, free = _plan(req)
    tr = free.trajectory
    assert tr is not None and free.waypoint_times is not None
    wt = np.asarray(free.waypoint_times)
    seg = np.clip(np.searchsorted(wt, tr.t, side="right") - 1, 0, wt.size - 2)
    assert np.abs(lateral_offsets(free_problem, np.column_stack([tr.x, tr.y]), seg)).max() > 0.11
    return {**req, "corridor": 0.1}, free


def _checked(res: PlanResult) -> float:
    assert res.status.value == "optimal", res.message
    assert res.verification is not None and res.duration is not None
    assert res.verification.dense_limit_ratios["corridor"] <= 1 + DENSE_TOLERANCE
    return res.duration


def test_a_binding_box_gives_the_plan_of_the_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same NLP: the box at the Radau points and the rows there give one plan."""
    narrow, free = _narrow()
    box_problem, box = _plan(narrow)
    assert active_families(box_problem) == ("corridor_box",)
    monkeypatch.setattr(constraints, "axis_aligned_lanes", lambda problem: False)
    rows_problem, rows = _plan(narrow)
    assert active_families(rows_problem) == ("corridor",)
    assert free.duration is not None
    assert _checked(box) > free.duration * (1 + 5e-4)  # the corridor binds
    assert _checked(box) == pytest.approx(_checked(rows), rel=1e-6)
    assert box.trajectory is not None and rows.trajectory is not None
    t = np.asarray(box.trajectory.t)
    gap = np.hypot(
        np.interp(t, rows.trajectory.t, rows.trajectory.x) - box.trajectory.x,
        np.interp(t, rows.trajectory.t, rows.trajectory.y) - box.trajectory.y,
    )
    assert gap.max() < 1e-4


@pytest.mark.parametrize("angle", [0.7, -2.0])
def test_a_grid_turned_off_the_axes_is_solved_in_its_own_frame(angle: float) -> None:
    """The dynamics and the rectangles do not change under a rotation: the NLP of the
    turned route, solved in its grid's frame (the box there), gives the NLP's plan of the
    route itself, turned; the waypoints are met exactly."""
    narrow, _ = _narrow()
    narrow["waypoints"][-1]["heading"] = 1.2  # a heading to turn as well
    base = PlanProblem.from_request(narrow).resolved()
    turned = PlanProblem.from_request(_rotated(narrow, angle)).resolved()
    mesh = mesh_intervals(base)
    outs = []
    for p in (base, turned):
        outs.append(
            solve_span(
                p,
                initial_guess(p),
                Span(0, len(mesh), mesh, fit=False),
                w_time=1.0,
                w_energy=0.0,
                deadline=time.perf_counter() + 60.0,
                cache=TranscriptionCache(),
                counters=Counters(),
            )
        )
    a, b = outs
    assert a.ok and b.ok and a.sol is not None and b.sol is not None
    assert a.sol.layout.families == b.sol.layout.families == ("corridor_box",)
    assert b.run.iterations == a.run.iterations
    c, s = math.cos(angle), math.sin(angle)
    za, zb = a.sol.Z, b.sol.Z
    assert np.abs(c * za[:, 0] - s * za[:, 1] - zb[:, 0]).max() < 1e-7
    assert np.abs(s * za[:, 0] + c * za[:, 1] - zb[:, 1]).max() < 1e-7
    assert np.abs(za[:, 2] + angle - zb[:, 2]).max() < 1e-7
    assert np.abs(za[:, 3:] - zb[:, 3:]).max() < 1e-6
    assert np.array_equal(b.sol.h > 0, a.sol.h > 0) and np.allclose(b.sol.h, a.sol.h, atol=1e-8)
    ends = b.sol.Z[b.sol.layout.boundary_points()]
    assert np.array_equal(ends[:, 0:2], [[w.x, w.y] for w in turned.waypoints])
    assert ends[-1, 2] == pytest.approx(1.2 + angle, abs=1e-9)
    assert b.dense["corridor"] <= 1 + DENSE_TOLERANCE


@pytest.mark.parametrize("angle", [0.5, -2.0])
def test_the_turned_route_plans_as_the_route(angle: float) -> None:
    """plan() on the turned route: the same plan, except that a route of equal segments
    such as this one can tip a tie in where a repair puts its extra intervals
    (:func:`planners.mesh.fit_to_bucket`) by a rounding, and end 0.01-0.02 % longer (-2.0
    rad); never shorter."""
    narrow, _ = _narrow()
    _, box = _plan(narrow)
    _, turned = _plan(_rotated(narrow, angle))
    ratio = _checked(turned) / _checked(box)
    assert 1 - 1e-6 <= ratio <= 1 + 5e-4

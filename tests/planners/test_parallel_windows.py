"""A long route's windows in two chains solved at the same time
(:func:`planners.solve._parallel_first_plan`): the same plan as one window after the other,
and the one-after-the-other plan whenever the helper fails."""

from __future__ import annotations

import os
from functools import cache
from types import SimpleNamespace
from typing import Any

import pytest

import planners.forked as forked_module
import planners.solve as solve_module
from examples.warehouse_routes import warehouse_route
from planners import PlanProblem, PlanResult, plan
from planners.fallback import stop_and_turn
from planners.forked import can_fork
from planners.guess import initial_guess
from planners.mesh import mesh_intervals
from planners.transcription import TranscriptionCache
from tests.planners.test_fleet import _check_plan

pytestmark = pytest.mark.skipif(not can_fork(), reason="needs fork and a single thread")

ROUTE = (50, 4321)  # waypoints, seed: six windows


@cache
def _problem() -> PlanProblem:
    return PlanProblem.from_request(warehouse_route(*ROUTE))


@cache
def _sequential() -> PlanResult:
    return plan(_problem(), cache=TranscriptionCache(), processes=1)


def _spy(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """Record what the parallel first plan returned (None: it did not apply or failed)."""
    seen: list[Any] = []
    real = solve_module._parallel_first_plan

    def spy(*args: Any, **kwargs: Any) -> Any:
        out = real(*args, **kwargs)
        seen.append(out)
        return out

    monkeypatch.setattr(solve_module, "_parallel_first_plan", spy)
    return seen


def test_parallel_windows_plan_the_same_route(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every check of a plan holds, and the duration is the one-after-the-other plan's to
    0.05 % (the join of the chains is planned again from the states either side of it)."""
    seen = _spy(monkeypatch)
    res = plan(_problem(), cache=TranscriptionCache(), processes=2)
    assert len(seen) == 1 and seen[0] is not None  # the parallel plan ran and was used
    _check_plan(_problem(), res)
    seq = _sequential()
    assert res.duration is not None and seq.duration is not None
    assert abs(res.duration / seq.duration - 1) <= 5e-4, (res.duration, seq.duration)
    # the helper's solves are counted: the windows, the second chain's start and the join
    assert res.solver.solves > seq.solver.solves


def test_a_helper_that_dies_leaves_the_sequential_plan(monkeypatch: pytest.MonkeyPatch) -> None:
    """The helper process exits before its task: the plan is the one-after-the-other plan,
    to the last digit."""

    def die(*args: Any) -> None:
        os._exit(5)

    monkeypatch.setattr(forked_module, "_serve", die)
    seen = _spy(monkeypatch)
    res = plan(_problem(), cache=TranscriptionCache(), processes=2)
    assert seen == [None]
    _check_plan(_problem(), res)
    assert res.duration == _sequential().duration


def test_one_process_or_a_short_budget_never_forks(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = _spy(monkeypatch)
    plan(_problem(), cache=TranscriptionCache(), processes=1)
    assert seen == []
    # a time limit far below what the windows need: the one-after-the-other plan cuts it
    res = plan(_problem(), cache=TranscriptionCache(), processes=2, time_limit=0.3)
    assert seen == [None]
    assert res.status.ok


@pytest.mark.parametrize(("value", "want"), [("1", 1), ("2", 2), ("7", 1), ("x", 1)])
def test_window_processes_setting(monkeypatch: pytest.MonkeyPatch, value: str, want: int) -> None:
    monkeypatch.setenv("PLANNER_WINDOW_PROCESSES", value)
    assert solve_module.window_processes() == want


def test_window_processes_auto_follows_the_idle_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("PLANNER_WINDOW_PROCESSES", raising=False)
    monkeypatch.setattr(solve_module, "idle_cores", lambda: 0)
    assert solve_module.window_processes() == 1
    monkeypatch.setattr(solve_module, "idle_cores", lambda: 1)
    assert solve_module.window_processes() == 2


def test_a_parallel_plan_cut_short_keeps_what_its_first_chain_reached(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The time limit stops the two chains (made to here: the time left is judged too short
    for any window after this process's first one, and for any window at all in the
    helper): the answer is this process's first window to its stop, then stop-and-turn, as
    the one-after-the-other plan would be when cut there; before, a parallel plan that the
    time limit stopped left only stop-and-turn from the start, so budgets too short for the
    two chains to finish were never given to them."""
    parent, calls = os.getpid(), []

    def hopeless(ctx: Any, intervals: int) -> bool:
        calls.append(intervals)
        return os.getpid() != parent or len(calls) > 1

    monkeypatch.setattr(solve_module, "_hopeless", hopeless)
    seen = _spy(monkeypatch)
    problem = _problem()
    res = plan(problem, cache=TranscriptionCache(), processes=2)
    assert len(seen) == 1 and isinstance(seen[0], solve_module._Cut)
    resolved = problem.resolved()
    windows = solve_module._windows(
        SimpleNamespace(guess=initial_guess(resolved)), mesh_intervals(resolved)
    )
    at = windows[0][1]  # the first window's stop
    _check_plan(problem, res)
    assert f"cut the optimisation short at waypoint {at} of {ROUTE[0] - 1}" in res.message
    seq = _sequential()
    assert res.duration is not None and seq.duration is not None
    assert seq.duration < res.duration < stop_and_turn(resolved).duration

"""End-to-end test of the page at ``GET /`` in headless Chromium, driven by Playwright.

The browser is Debian's ``/usr/bin/chromium`` (``.ci/run`` installs it with apt-get);
Playwright never downloads one. Each test opens the page of the shared live server (see
``conftest.py``), works it as a person would (clicks on the plan view, the Plan button, the
scenario list) and compares what the page shows with what the API answers for the same
request body. Screenshots go to ``artifacts/page/`` (gitignored) for a person to look at.
"""

from __future__ import annotations

import json
import os
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import httpx
import numpy as np
import pytest
from playwright.sync_api import BrowserContext, Page, sync_playwright

from planners.replan import RobotState, replan_body
from tests.app.conftest import ROOT, LiveServer, scenario

os.environ.setdefault("PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD", "1")

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = ROOT / "artifacts" / "page"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
#: what Chromium itself logs for a fetch answered 4xx/5xx (the page expects those answers)
FAILED_LOAD = "Failed to load resource: the server responded with a status of"
PLAN_TIMEOUT_MS = 120_000

pytestmark = [
    pytest.mark.skipif(
        not CHROMIUM.exists(),
        reason="Debian's chromium is not installed (/usr/bin/chromium); .ci/run installs it",
    ),
    pytest.mark.timeout(600),
]


@pytest.fixture(scope="module")
def browser() -> Iterator[BrowserContext]:
    """Chromium with a fresh profile directory, 1280x800."""
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile, sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            profile,
            executable_path=str(CHROMIUM),
            args=CHROMIUM_ARGS,
            headless=True,
            viewport={"width": 1280, "height": 800},
            accept_downloads=True,
        )
        try:
            yield context
        finally:
            context.close()


class PageRun:
    """An open page: its console errors and the POST /v1/plan bodies it sent."""

    def __init__(self, page: Page) -> None:
        self.page = page
        self.errors: list[str] = []
        self.plan_bodies: list[dict[str, Any]] = []
        #: the answers to those requests, as the page received them (read with .json())
        self.plan_responses: list[Any] = []
        page.on("console", self._console)
        page.on("pageerror", lambda exc: self.errors.append(f"page error: {exc}"))
        page.on("request", self._request)
        page.on("response", self._response)

    def _console(self, msg: Any) -> None:
        if msg.type == "error":
            self.errors.append(msg.text)

    def _request(self, request: Any) -> None:
        if request.method == "POST" and request.url.endswith("/v1/plan"):
            self.plan_bodies.append(json.loads(request.post_data or "{}"))

    def _response(self, response: Any) -> None:
        if response.request.method == "POST" and response.url.endswith("/v1/plan"):
            self.plan_responses.append(response)

    def unexpected_errors(self, allowed_statuses: tuple[int, ...] = ()) -> list[str]:
        """Console errors, less Chromium's own log line of an expected error answer."""
        allowed = tuple(f"{FAILED_LOAD} {s}" for s in allowed_statuses)
        return [e for e in self.errors if not (allowed and e.startswith(allowed))]

    def shot(self, name: str) -> None:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        self.page.screenshot(path=str(ARTIFACTS / f"{name}.png"))

    def plan(self, expect: str, button: str = "#plan") -> None:
        """Press Plan (or another button that plans, e.g. ``#replan``) and wait until the
        page is done (``done``) or shows a problem."""
        self.page.click(button)
        self.page.wait_for_selector(
            "body[data-state=done], body[data-state=error]", timeout=PLAN_TIMEOUT_MS
        )
        state = self.page.get_attribute("body", "data-state")
        if state != expect:
            problem = self.page.inner_text("#problem") if state == "error" else ""
            raise AssertionError(f"page state {state}, expected {expect}: {problem}")


@pytest.fixture()
def run(browser: BrowserContext, server: LiveServer) -> Iterator[PageRun]:
    page = browser.new_page()
    r = PageRun(page)
    page.goto(f"{server.url}/")
    page.wait_for_selector("body[data-state=idle]", timeout=30_000)
    try:
        yield r
    finally:
        page.close()


def click_plan_view(
    page: Page, fx: float, fy: float, button: Literal["left", "right"] = "left"
) -> None:
    """Click the plan view at a fraction of its width and height."""
    box = page.locator("#planview").bounding_box()
    assert box is not None
    page.mouse.click(box["x"] + fx * box["width"], box["y"] + fy * box["height"], button=button)


def table_points(page: Page) -> list[tuple[float, float]]:
    rows = page.locator("#waypoints tbody tr")
    out = []
    for i in range(rows.count()):
        cells = rows.nth(i).locator("input[type=number]")
        out.append((float(cells.nth(0).input_value()), float(cells.nth(1).input_value())))
    return out


def windows(page: Page) -> list[str]:
    """The time window ("min,max") each time plot shows."""
    return [
        str(page.get_attribute(f".plot[data-window] >> nth={i}", "data-window"))
        for i in range(page.locator(".plot[data-window]").count())
    ]


def post_plan(server: LiveServer, body: dict[str, Any]) -> httpx.Response:
    return httpx.post(f"{server.url}/v1/plan", json=body, timeout=120)


def test_page_serves_its_files_without_a_cdn(server: LiveServer) -> None:
    page = httpx.get(f"{server.url}/", timeout=10)
    assert page.status_code == 200
    assert page.headers["content-type"].startswith("text/html")
    assert "/static/js/main.js" in page.text
    assert "http://" not in page.text and "https://" not in page.text
    for path in ("/static/js/main.js", "/static/vendor/uplot/uPlot.esm.js"):
        r = httpx.get(f"{server.url}{path}", timeout=10)
        assert r.status_code == 200
        assert "javascript" in r.headers["content-type"]
    assert (ROOT / "app" / "static" / "vendor" / "uplot" / "LICENSE").is_file()


def test_scenarios_endpoint_lists_valid_requests(server: LiveServer) -> None:
    r = httpx.get(f"{server.url}/v1/scenarios", timeout=10)
    assert r.status_code == 200
    items = r.json()["scenarios"]
    names = [s["name"] for s in items]
    assert "square-4m" in names and names == sorted(names)
    for s in items:
        assert s["request"] == scenario(s["name"])


def test_clicked_plan_matches_the_api(run: PageRun, server: LiveServer, tmp_path: Path) -> None:
    page = run.page
    # four waypoints by clicking, a fifth one deleted by right-click, one moved by dragging
    for fx, fy in [(0.15, 0.75), (0.45, 0.8), (0.7, 0.45), (0.4, 0.25), (0.85, 0.2)]:
        click_plan_view(page, fx, fy)
    assert len(table_points(page)) == 5
    click_plan_view(page, 0.85, 0.2, button="right")
    points = table_points(page)
    assert len(points) == 4
    box = page.locator("#planview").bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + 0.4 * box["width"], box["y"] + 0.25 * box["height"])
    page.mouse.down()
    page.mouse.move(box["x"] + 0.35 * box["width"], box["y"] + 0.2 * box["height"], steps=5)
    page.mouse.up()
    moved = table_points(page)
    assert moved[:3] == points[:3] and moved[3] != points[3]
    run.shot("1-waypoints")

    run.plan(expect="done")
    page.wait_for_selector(".plot .uplot", timeout=10_000)
    assert page.locator(".plot .uplot").count() == 6  # v, omega, torque, motor speed, 2x currents
    page.wait_for_timeout(300)
    # the robot at the time under the cursor of a time plot shows on the plan view
    over = page.locator(".plot .u-over").first.bounding_box()
    assert over is not None
    page.mouse.move(over["x"] + 0.45 * over["width"], over["y"] + 0.5 * over["height"])
    page.wait_for_timeout(100)
    run.shot("2-plan")
    full = windows(page)
    assert len(set(full)) == 1
    # drag-zoom on the first plot, wheel on the torque plot: every plot follows
    page.mouse.down()
    page.mouse.move(over["x"] + 0.7 * over["width"], over["y"] + 0.5 * over["height"], steps=5)
    page.mouse.up()
    zoomed = windows(page)
    assert len(set(zoomed)) == 1 and zoomed[0] != full[0]
    page.locator(".plot .u-over").nth(2).scroll_into_view_if_needed()
    torque = page.locator(".plot .u-over").nth(2).bounding_box()
    assert torque is not None
    page.mouse.move(torque["x"] + 0.5 * torque["width"], torque["y"] + 0.5 * torque["height"])
    page.mouse.wheel(0, -200)
    page.wait_for_timeout(100)
    wheeled = windows(page)
    assert len(set(wheeled)) == 1 and wheeled[0] != zoomed[0]
    page.click("#reset-zoom")
    assert windows(page) == full
    page.locator("#content").evaluate("e => e.scrollTo(0, e.scrollHeight)")
    page.wait_for_timeout(200)
    run.shot("3-plots")

    assert len(run.plan_bodies) == 1
    body = run.plan_bodies[0]
    assert [(w["x"], w["y"]) for w in body["waypoints"]] == moved
    api = post_plan(server, body)
    assert api.status_code == 200, api.text
    expected = api.json()["duration"]
    shown = float(page.get_attribute("#sum-duration", "data-value") or "nan")
    assert shown == pytest.approx(expected, rel=1e-3)
    text = page.inner_text("#sum-duration")
    assert float(text.split()[0]) == pytest.approx(expected, abs=1e-3 + 1e-3 * expected)
    times = page.locator("#waypoints tbody td.time").all_inner_texts()
    assert len(times) == 4 and all(t.strip() for t in times)
    for item in ("#sum-solve", "#sum-torque-ratio", "#sum-peak-current", "#sum-energy"):
        assert page.inner_text(item).strip() not in ("", "—")

    # the CSV download has one row per trajectory sample
    with page.expect_download() as info:
        page.click("#download-csv")
    path = tmp_path / "plan.csv"
    info.value.save_as(path)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("t,x,y,heading,v,omega")
    assert len(lines) == 1 + len(api.json()["trajectory"]["t"])

    # the exports: a VDA 5050 order with a node per waypoint, the two ROS 2 messages
    with page.expect_download(timeout=120_000) as info:
        page.click("#download-vda5050")
    path = tmp_path / "order.json"
    info.value.save_as(path)
    order = json.loads(path.read_text())
    assert len(order["nodes"]) == 4 and len(order["edges"]) == 3
    assert all("trajectory" in e for e in order["edges"])
    with page.expect_download(timeout=120_000) as info:
        page.click("#download-ros2")
    path = tmp_path / "ros2.json"
    info.value.save_as(path)
    msgs = json.loads(path.read_text())
    assert len(msgs["path"]["poses"]) == len(msgs["joint_trajectory"]["points"]) > 0
    assert run.unexpected_errors() == []


def test_scenario_from_the_list_is_sent_as_in_the_file(run: PageRun) -> None:
    page = run.page
    page.select_option("#scenario", "docking")
    assert len(table_points(page)) == 3
    run.plan(expect="done")
    assert run.plan_bodies == [scenario("docking")]
    run.shot("4-docking")
    assert run.unexpected_errors() == []


def test_infeasible_request_shows_the_diagnosis(run: PageRun, server: LiveServer) -> None:
    page = run.page
    page.select_option("#scenario", "square-4m")
    page.fill("#duration", "0.5")  # the minimum time is about 11.6 s
    run.plan(expect="error")
    page.wait_for_selector("[data-field=duration] .field-error")
    run.shot("5-infeasible")
    api = post_plan(server, run.plan_bodies[-1])
    assert api.status_code == 422
    problem = api.json()
    assert problem["code"] == "infeasible"
    assert "duration" in problem["diagnosis"]["culprits"]
    assert page.get_attribute("#problem", "data-code") == "infeasible"
    assert problem["detail"] in page.inner_text("#problem")
    beside = page.inner_text("[data-field=duration] .field-error")
    assert beside == problem["diagnosis"]["suggestions"]["duration"]
    assert run.unexpected_errors(allowed_statuses=(422,)) == []


def test_invalid_request_names_the_field(run: PageRun, server: LiveServer) -> None:
    page = run.page
    page.select_option("#scenario", "straight-10m")
    page.fill("#limits\\.motor_torque", "-1")
    run.plan(expect="error")
    api = post_plan(server, run.plan_bodies[-1])
    assert api.status_code == 422
    errors = {e["field"]: e["message"] for e in api.json()["errors"]}
    beside = page.inner_text('[data-field="limits.motor_torque"] .field-error')
    assert beside == errors["limits.motor_torque"]
    run.shot("6-invalid")
    assert run.unexpected_errors(allowed_statuses=(422,)) == []


def test_busy_service_shows_the_retry_hint(run: PageRun, server: LiveServer) -> None:
    """Every worker busy and the queue full (sleep tasks): the page shows the 503's hint."""
    page = run.page
    page.select_option("#scenario", "straight-10m")
    ready = httpx.get(f"{server.url}/readyz", timeout=10).json()
    slots = int(ready["workers"]) + 2  # the shared server's queue_size is 2

    def hold() -> None:
        httpx.post(f"{server.url}/_test/sleep", params={"seconds": 8}, timeout=60)

    threads = [threading.Thread(target=hold) for _ in range(slots)]
    for t in threads:
        t.start()
    try:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            r = httpx.get(f"{server.url}/readyz", timeout=10).json()
            if r["busy"] + r["queued"] >= slots:
                break
            time.sleep(0.05)
        run.plan(expect="error")
        assert page.get_attribute("#problem", "data-code") == "overloaded"
        assert "retry" in page.inner_text("#problem").lower()
        run.shot("7-busy")
    finally:
        for t in threads:
            t.join()
    assert run.unexpected_errors(allowed_statuses=(503,)) == []


def plot_click(page: Page, fx: float, nth: int = 0) -> None:
    """Click (no drag) a time plot at a fraction of its width: picks that time."""
    over = page.locator(".plot .u-over").nth(nth).bounding_box()
    assert over is not None
    page.mouse.click(over["x"] + fx * over["width"], over["y"] + 0.5 * over["height"])


def state_at(plan: dict[str, Any], t: float) -> RobotState:
    """The plan's state at ``t`` [s], interpolated linearly between its samples."""
    traj, torques = plan["trajectory"], plan["torques"]
    states = np.column_stack([traj[k] for k in ("x", "y", "heading", "v", "omega")])
    pair = np.column_stack([torques["left"], torques["right"]])
    return RobotState.at(t, traj["t"], states, torques["t"], pair)


def test_replan_from_here_draws_old_and_new_plans(
    run: PageRun, server: LiveServer, tmp_path: Path
) -> None:
    page = run.page
    page.select_option("#scenario", "square-4m")
    page.uncheck("#currents")
    run.plan(expect="done")
    original = run.plan_bodies[-1]
    assert page.get_attribute("#planview", "data-plans") == "1"
    assert page.is_disabled("#replan")  # no time picked yet
    # the plan the page shows, as it received it (a second request for the same body is
    # solved again, and may differ from it within IPOPT's tolerance)
    assert run.plan_responses[-1].status == 200
    plan = run.plan_responses[-1].json()

    # pick a time mid-plan by clicking the speed plot, then replan from there
    page.wait_for_selector(".plot .uplot", timeout=10_000)
    plot_click(page, 0.45)
    t = float(page.input_value("#replan-time"))
    assert 0.3 * plan["duration"] < t < 0.6 * plan["duration"]
    assert page.is_enabled("#replan")
    run.shot("8-replan-time")
    run.plan(expect="done", button="#replan")
    run.shot("9-replan")
    assert len(run.plan_bodies) == 2
    sent = run.plan_bodies[-1]

    # the replan request: the plan's state at t (as the API's samples give it), the rest
    s = state_at(plan, t)
    start = sent["start"]
    assert start["v"] == pytest.approx(s.v, abs=1e-3)
    assert start["omega"] == pytest.approx(s.omega, abs=1e-3)
    assert start["torque_left"] == pytest.approx(s.torque_left, abs=1e-3)
    assert start["torque_right"] == pytest.approx(s.torque_right, abs=1e-3)
    assert abs(s.v) > 0.1  # mid-segment: moving
    first = sent["waypoints"][0]
    assert first["x"] == pytest.approx(s.x, abs=1e-3)
    assert first["y"] == pytest.approx(s.y, abs=1e-3)
    assert first["heading"] == pytest.approx(s.heading, abs=1e-3)
    times = plan["waypoint_times"]
    ahead = [w for w, wt in zip(original["waypoints"], times, strict=True) if wt > t]
    assert sent["waypoints"][1:] == ahead
    expected = replan_body(original, plan["waypoint_times"], t, s)  # planners' own replan
    assert set(sent) == set(expected)
    assert {k: v for k, v in sent.items() if k not in ("waypoints", "start")} == {
        k: v for k, v in expected.items() if k not in ("waypoints", "start")
    }

    # the new plan shown is the API's answer for that body; it finishes the old one's route
    assert len(run.plan_responses) == 2 and run.plan_responses[-1].status == 200
    replanned = run.plan_responses[-1].json()
    shown = float(page.get_attribute("#sum-duration", "data-value") or "nan")
    assert shown == pytest.approx(replanned["duration"], rel=1e-6)
    again = post_plan(server, sent)  # the same body through the API
    assert again.status_code == 200, again.text
    assert again.json()["duration"] == pytest.approx(replanned["duration"], rel=1e-4)
    assert replanned["duration"] == pytest.approx(plan["duration"] - t, rel=0.01)
    assert page.get_attribute("#planview", "data-plans") == "2"
    assert table_points(page) == [(w["x"], w["y"]) for w in sent["waypoints"]]
    assert float(page.input_value("#start\\.v")) == start["v"]
    assert page.input_value("#replan-time") == ""  # a new plan: no time picked on it
    assert page.is_disabled("#replan")

    # Request JSON gives the replan request; Plan sends it again and drops the old plan
    with page.expect_download() as info:
        page.click("#download-request")
    path = tmp_path / "request.json"
    info.value.save_as(path)
    assert json.loads(path.read_text()) == sent
    run.plan(expect="done")
    assert run.plan_bodies[-1] == sent
    assert page.get_attribute("#planview", "data-plans") == "1"
    assert run.unexpected_errors() == []


def test_lanes_are_drawn_and_a_bad_corridor_is_not_sent(run: PageRun, server: LiveServer) -> None:
    page = run.page
    page.select_option("#scenario", "square-4m")
    page.uncheck("#currents")
    lanes = [0.3, {"left": 0.05, "right": 0.3}, None, 0.2]
    page.fill("#corridor", json.dumps(lanes))
    assert page.get_attribute("#planview", "data-lanes") == "3"  # drawn while editing
    run.plan(expect="done")
    body = run.plan_bodies[-1]
    assert body["corridor"] == lanes
    assert page.get_attribute("#planview", "data-lanes") == "3"
    run.shot("10-lanes")
    # the duration shown is that of the page's answer; the same body again through the API
    # is solved again (on the mesh the first plan ended on), within IPOPT's tolerance of it
    assert run.plan_responses[-1].status == 200
    got = run.plan_responses[-1].json()["duration"]
    shown = float(page.get_attribute("#sum-duration", "data-value") or "nan")
    assert shown == pytest.approx(got, rel=1e-6)
    api = post_plan(server, body)
    assert api.status_code == 200, api.text
    assert api.json()["duration"] == pytest.approx(got, rel=1e-4)

    # a half-width draws a lane on every segment
    page.fill("#corridor", "0.4")
    assert page.get_attribute("#planview", "data-lanes") == "4"

    # text that is no corridor: a message beside the field, nothing sent
    bad = {
        '[0.3, {"left": 0.05}, null, 0.2]': "corridor[1].right",
        "[0.3, 0.2": "not a JSON list",
        "wide": "not a corridor",
        "[0.3, 0.2]": "one entry per segment",
    }
    for text, message in bad.items():
        page.fill("#corridor", text)
        run.plan(expect="error")
        beside = page.inner_text("[data-field=corridor] .field-error")
        assert message in beside, (text, beside)
        assert len(run.plan_bodies) == 1
    run.shot("11-bad-corridor")
    assert run.unexpected_errors() == []


def test_failed_replan_names_the_start_field(run: PageRun, server: LiveServer) -> None:
    """A replan the service rejects (its start speed made too fast on the way) shows the
    problem beside the start state; the editor holds the replan, the old plan is stale."""
    page = run.page
    page.select_option("#scenario", "straight-10m")
    page.uncheck("#currents")
    run.plan(expect="done")

    def too_fast(route: Any) -> None:
        body = json.loads(route.request.post_data or "{}")
        if "start" not in body:
            route.continue_()
            return
        body["start"]["v"] = 10.0  # limits.speed is 1.5
        route.continue_(post_data=json.dumps(body))

    page.route("**/v1/plan", too_fast)
    page.wait_for_selector(".plot .uplot", timeout=10_000)
    plot_click(page, 0.5)
    run.plan(expect="error", button="#replan")
    sent = run.plan_bodies[-1]
    sent["start"]["v"] = 10.0
    api = post_plan(server, sent)
    assert api.status_code == 422, api.text
    fields = {e["field"]: e["message"] for e in api.json()["errors"]}
    assert "start.v" in fields
    assert page.inner_text('[data-field="start.v"] .field-error') == fields["start.v"]
    assert page.is_visible('[data-field="start.v"]')  # the start state group opened
    assert table_points(page) == [(w["x"], w["y"]) for w in sent["waypoints"]]
    assert page.get_attribute("#planview", "data-plans") == "1"
    assert "stale" in (page.get_attribute("#summary", "class") or "")
    assert page.is_disabled("#replan")
    run.shot("12-replan-rejected")
    assert run.unexpected_errors(allowed_statuses=(422,)) == []

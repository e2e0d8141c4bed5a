// The plan designer page: wires the waypoint list, the form, the plan view, the plots and
// the summary together. State lives here (the waypoints, the selection, the last plan);
// the other modules draw it. `document.body.dataset.state` tells where the page is
// (loading, idle, busy, done, error), which the end-to-end test waits on.
//
// "Replan from here" plans the rest of the shown plan's route from its state at a picked
// time (replan.js): the editor takes the replan request (so Plan sends it again and Request
// JSON downloads it), and the old plan stays drawn under the new one until the next edit or
// plan.

import { getRobot, getScenarios, postExport, postPlan } from "./api.js";
import { planCsv, planJson } from "./export.js";
import { PlanView } from "./planview.js";
import { Plots } from "./plots.js";
import { clearProblems, showClientErrors, showProblem } from "./problems.js";
import { canReplanAt, replanRequest } from "./replan.js";
import { applyRequest, buildRequest, buildRobotFields, parseCorridor } from "./request.js";
import { markSummaryStale, renderSummary } from "./summary.js";
import { DEG, download, el, fixed, fmt } from "./util.js";

const $ = (id) => document.getElementById(id);

const state = {
  waypoints: [], // {x, y, heading: rad | null, stop}
  selected: -1,
  extras: {}, // parts of a loaded request the form does not edit
  robot: null, // GET /v1/robot
  scenarios: [], // GET /v1/scenarios
  name: "custom", // the loaded scenario, for download names
  result: null, // {response, request, stale, roundTrip}
  previous: null, // {response, request, at} of the plan a replan replaced, while drawn
  replanTime: null, // the picked time of the shown plan [s] (click a time plot), or null
  busy: null, // {controller, timer} while a plan request runs
};

function setPageState(name) {
  document.body.dataset.state = name;
}

// ---- waypoints ------------------------------------------------------------------------

/** The number shown in a heading input [deg] for a heading [rad] (empty: free). */
const headingText = (h) => (h === null ? "" : String(Number((h * DEG).toFixed(4))));

/** A number input bound to waypoint `i`'s key; editing it updates the state live. */
function waypointInput(i, key) {
  const w = state.waypoints[i];
  const value = key === "heading" ? headingText(w.heading) : String(w[key]);
  const input = el("input", {
    type: "number",
    step: key === "heading" ? "any" : "0.1",
    value,
    placeholder: key === "heading" ? "free" : "",
    "aria-label": `waypoint ${i} ${key}`,
  });
  input.addEventListener("input", () => {
    const text = input.value.trim();
    const n = Number(text);
    if (key === "heading") {
      if (text === "") w.heading = null;
      else if (Number.isFinite(n)) w.heading = n / DEG;
      else return;
    } else if (text !== "" && Number.isFinite(n)) {
      w[key] = n;
    } else {
      return;
    }
    edited();
  });
  input.addEventListener("focus", () => select(i, false));
  return el("td", { "data-field": `waypoints.${i}.${key}` }, input);
}

/** Rebuild the waypoint table from the state. */
function renderTable() {
  const times = currentTimes();
  const rows = state.waypoints.map((w, i) => {
    const stop = el("input", { type: "checkbox", "aria-label": `waypoint ${i} stop` });
    stop.checked = w.stop;
    stop.addEventListener("change", () => {
      w.stop = stop.checked;
      edited();
    });
    const del = el("button", { type: "button", class: "del", title: "delete this waypoint" }, "×");
    del.addEventListener("click", () => removeWaypoint(i));
    const idx = el(
      "td",
      { class: "idx", "data-field": `waypoints.${i}`, title: "select" },
      String(i),
    );
    idx.addEventListener("click", () => select(i));
    return el(
      "tr",
      { class: i === state.selected ? "selected" : null },
      idx,
      waypointInput(i, "x"),
      waypointInput(i, "y"),
      waypointInput(i, "heading"),
      el("td", { "data-field": `waypoints.${i}.stop` }, stop),
      el("td", { class: "time" }, times ? fixed(times[i], 2) : ""),
      el("td", {}, del),
    );
  });
  $("waypoints").tBodies[0].replaceChildren(...rows);
}

/** Arrival times of the last plan when it still matches the waypoints, else null. */
function currentTimes() {
  const r = state.result;
  if (!r || r.stale || r.response.waypoint_times.length !== state.waypoints.length) return null;
  return r.response.waypoint_times;
}

function select(i, rerender = true) {
  state.selected = i;
  if (rerender) renderTable();
  else {
    const rows = $("waypoints").tBodies[0].rows;
    for (let k = 0; k < rows.length; k++) rows[k].classList.toggle("selected", k === i);
  }
  redrawPlan();
}

function addWaypoint(x, y) {
  state.waypoints.push({ x, y, heading: null, stop: false });
  state.selected = state.waypoints.length - 1;
  edited(true);
}

function removeWaypoint(i) {
  if (i < 0 || i >= state.waypoints.length) return;
  state.waypoints.splice(i, 1);
  state.selected = Math.min(state.selected, state.waypoints.length - 1);
  edited(true);
}

/** A new waypoint 1 m past the last one, along the last leg (or +x). */
function appendStep() {
  const n = state.waypoints.length;
  if (n === 0) return addWaypoint(0, 0);
  const last = state.waypoints[n - 1];
  let dx = 1;
  let dy = 0;
  if (n > 1) {
    const prev = state.waypoints[n - 2];
    const len = Math.hypot(last.x - prev.x, last.y - prev.y) || 1;
    dx = (last.x - prev.x) / len;
    dy = (last.y - prev.y) / len;
  }
  addWaypoint(Number((last.x + dx).toFixed(3)), Number((last.y + dy).toFixed(3)));
}

// ---- edits and staleness --------------------------------------------------------------

/** Something the request depends on changed: the shown plan is stale. */
function edited(structural = false) {
  if (markStale()) structural = true; // the arrival-time column goes blank
  if (structural) renderTable();
  redrawPlan();
}

/** Dim the shown plan (the editor no longer holds its request); false if it already was. */
function markStale() {
  setPrevious(null);
  if (!state.result || state.result.stale) return false;
  state.result.stale = true;
  markSummaryStale($("summary"), true);
  planView.setResult(state.result);
  updateReplan();
  return true;
}

/** The corridor the form holds (a half-width or a lane list, for drawing), or null. */
function formCorridor() {
  return parseCorridor($("corridor").value).value ?? null;
}

function redrawPlan() {
  planView.setWaypoints(state.waypoints, state.selected, formCorridor());
}

// ---- planning -------------------------------------------------------------------------

function setBusy(busy) {
  $("plan").disabled = busy;
  $("cancel").hidden = !busy;
  $("progress").hidden = !busy;
  if (!busy && state.busy) {
    clearInterval(state.busy.timer);
    state.busy = null;
  }
  updateReplan();
}

/** The form's request, or null (and its errors shown) when the form cannot be sent. */
function formRequest() {
  const { body, errors } = buildRequest(state.waypoints, state.extras);
  if (!errors.length) return body;
  planView.setBadPoints(showClientErrors(errors));
  setPageState("error");
  return null;
}

/** POST the form's request; show the plan or the problem. */
async function runPlan() {
  if (state.busy) return;
  const body = formRequest();
  if (!body) return;
  setPrevious(null);
  await send(body, null, runPlan);
}

/**
 * POST `body` and show the plan (with `previous`, the plan it replaces, drawn under it) or
 * the problem; `retry` is what a busy service's Retry button runs. Returns whether it planned.
 */
async function send(body, previous, retry) {
  clearProblems();
  planView.setBadPoints([]);
  const controller = new AbortController();
  const started = performance.now();
  const tick = () => {
    const s = (performance.now() - started) / 1000;
    $("progress-text").textContent = `Solving… ${s.toFixed(1)} s`;
  };
  tick();
  state.busy = { controller, timer: setInterval(tick, 100) };
  setBusy(true);
  setPageState("busy");
  try {
    const response = await postPlan(body, controller.signal);
    const roundTrip = (performance.now() - started) / 1000;
    state.result = { response, request: body, stale: false, roundTrip };
    state.previous = previous;
    setBusy(false);
    showResult();
    setPageState("done");
    return true;
  } catch (err) {
    setBusy(false);
    if (err.name === "AbortError") {
      $("progress").hidden = false;
      $("progress-text").textContent = "Cancelled (the service may still finish the solve).";
      setTimeout(() => ($("progress").hidden = true), 4000);
      setPageState("idle");
      return false;
    }
    planView.setBadPoints(showProblem(err, retry));
    setPageState("error");
    return false;
  }
}

// ---- replan from here -----------------------------------------------------------------

/** The previous plan drawn under the shown one (null: none). */
function setPrevious(previous) {
  state.previous = previous;
  planView.setPrevious(previous);
}

/** Pick the replan time `t` [s] of the shown plan (null: none); the plots and view show it. */
function pickTime(t, fromInput = false) {
  state.replanTime = Number.isFinite(t) ? t : null;
  if (!fromInput) {
    $("replan-time").value = state.replanTime === null ? "" : String(state.replanTime);
  }
  plots.setPin(state.replanTime);
  planView.setPin(state.replanTime);
  updateReplan();
}

/** Why "Replan from here" cannot run now, or null when it can. */
function replanBlocker() {
  const r = state.result;
  if (!r) return "press Plan first";
  if (r.stale) return "the request changed since this plan: press Plan first";
  if (state.busy) return "a plan request is running";
  if (state.replanTime === null) return "pick a time: click a time plot, or type t";
  if (!canReplanAt(r.response, state.replanTime)) {
    return `t must be inside the plan (0 < t < ${r.response.duration.toFixed(3)} s)`;
  }
  return null;
}

const canReplan = () => replanBlocker() === null;

function updateReplan() {
  const button = $("replan");
  const blocker = replanBlocker();
  button.disabled = blocker !== null;
  button.title =
    "plan the rest of the route from the robot's state at time t of the shown plan " +
    `(position, heading, speeds, torques)${blocker ? `: ${blocker}` : ""}`;
}

/**
 * Plan the rest of the shown plan's route from its state at the picked time. The editor
 * takes the replan request first (a problem then names its fields, e.g. start.v), and the
 * shown plan stays drawn, dashed, under the new one.
 */
async function replanFromHere() {
  if (!canReplan()) return;
  const { response, request } = state.result;
  const { body: replan, at } = replanRequest(request, response, state.replanTime);
  const previous = { response, request, at };
  const { waypoints, extras } = applyRequest(replan);
  state.waypoints = waypoints;
  state.extras = extras;
  state.selected = -1;
  markStale();
  renderTable();
  redrawPlan();
  const body = formRequest();
  if (body) await send(body, previous, () => !state.busy && send(body, previous, runPlan));
}

/** The shown plan's request in another format (docs/exports.md), saved as a file. */
async function downloadExport(kind, extra) {
  if (!state.result) return;
  const { currents: _c, gains: _g, ...plan } = state.result.request;
  const button = $(`download-${kind}`);
  button.disabled = true;
  try {
    const out = await postExport(kind, { ...plan, ...extra });
    const body = kind === "vda5050" ? out.order : { path: out.path, joint_trajectory: out.joint_trajectory };
    download(`plan-${state.name}-${kind}.json`, `${JSON.stringify(body, null, 1)}\n`, "application/json");
  } catch (err) {
    showProblem(err, () => downloadExport(kind, extra));
  } finally {
    button.disabled = !state.result;
  }
}

function showResult() {
  const { response, request, roundTrip } = state.result;
  const half = request.robot?.half_track ?? state.robot?.robot?.parameters?.half_track?.value;
  planView.setHalfTrack(half);
  planView.setResult(state.result);
  planView.setPrevious(state.previous);
  planView.fit();
  plots.render(response, request, state.robot);
  pickTime(null);
  renderSummary($("summary"), response, request, roundTrip, false);
  renderTable();
  $("download-json").disabled = false;
  $("download-csv").disabled = false;
  $("download-vda5050").disabled = false;
  $("download-ros2").disabled = false;
}

/** Forget the shown plan (a scenario was loaded). */
function clearResult() {
  state.result = null;
  setPrevious(null);
  planView.setResult(null);
  plots.clear();
  pickTime(null);
  $("summary").classList.remove("stale");
  $("summary").replaceChildren(
    el("h2", {}, "Summary"),
    el("p", { class: "hint" }, "Press ", el("b", {}, "Plan"), " to solve this request."),
  );
  $("download-json").disabled = true;
  $("download-csv").disabled = true;
  $("download-vda5050").disabled = true;
  $("download-ros2").disabled = true;
}

// ---- scenarios ------------------------------------------------------------------------

function loadScenario(name) {
  clearProblems();
  planView.setBadPoints([]);
  const sc = state.scenarios.find((s) => s.name === name);
  const request = sc ? sc.request : { waypoints: [], limits: { motor_torque: 0.6, speed: 1.5 } };
  const { waypoints, extras } = applyRequest(request);
  state.waypoints = waypoints;
  state.extras = extras;
  state.selected = -1;
  state.name = sc ? sc.name : "custom";
  $("scenario").title = sc ? sc.description : "";
  clearResult();
  renderTable();
  redrawPlan();
  planView.fit();
}

// ---- start-up -------------------------------------------------------------------------

const planView = new PlanView(
  $("planview"),
  {
    onAdd: (x, y) => addWaypoint(x, y),
    onMove: (i, x, y, done) => {
      state.waypoints[i].x = x;
      state.waypoints[i].y = y;
      edited(done);
      if (!done) {
        // keep the table's inputs in step while dragging without rebuilding it
        const row = $("waypoints").tBodies[0].rows[i];
        if (row) {
          row.cells[1].firstChild.value = String(x);
          row.cells[2].firstChild.value = String(y);
        }
      }
    },
    onDelete: (i) => removeWaypoint(i),
    onSelect: (i) => select(i),
    onPointer: (x, y) => {
      $("cursor-pos").textContent = x === null ? "" : `x ${fmt(x, 3)} m, y ${fmt(y, 3)} m`;
    },
  },
  () => $("snap").checked,
);

const plots = new Plots(
  $("plots"),
  (t) => planView.setMarker(t),
  (t) => pickTime(Number(t.toFixed(3))),
);

function bindControls() {
  $("plan").addEventListener("click", runPlan);
  $("cancel").addEventListener("click", () => state.busy?.controller.abort());
  $("replan").addEventListener("click", replanFromHere);
  $("replan-time").addEventListener("input", (e) => {
    const text = e.target.value.trim();
    pickTime(text === "" ? null : Number(text), true);
  });
  $("fit").addEventListener("click", () => planView.fit());
  $("reset-zoom").addEventListener("click", () => plots.resetZoom());
  $("wp-add").addEventListener("click", appendStep);
  $("wp-delete").addEventListener("click", () => removeWaypoint(state.selected));
  $("wp-clear").addEventListener("click", () => {
    state.waypoints = [];
    state.selected = -1;
    edited(true);
  });
  $("scenario").addEventListener("change", (e) => loadScenario(e.target.value));
  $("form").addEventListener("input", () => edited());
  $("form").addEventListener("submit", (e) => e.preventDefault());
  $("download-json").addEventListener("click", () => {
    if (state.result)
      download(`plan-${state.name}.json`, planJson(state.result.response), "application/json");
  });
  $("download-csv").addEventListener("click", () => {
    if (state.result)
      download(`plan-${state.name}.csv`, planCsv(state.result.response), "text/csv");
  });
  $("download-vda5050").addEventListener("click", () =>
    downloadExport("vda5050", {
      order_id: `plan-${state.name}`,
      order_update_id: 0,
      map_id: "map",
    }),
  );
  $("download-ros2").addEventListener("click", () => downloadExport("ros2", {}));
  $("download-request").addEventListener("click", () => {
    const { body } = buildRequest(state.waypoints, state.extras);
    download(
      `request-${state.name}.json`,
      `${JSON.stringify(body, null, 1)}\n`,
      "application/json",
    );
  });
  document.addEventListener("keydown", (e) => {
    if (e.key === "Enter" && (e.ctrlKey || e.metaKey)) {
      e.preventDefault();
      runPlan();
      return;
    }
    const typing = e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement;
    if (!typing && (e.key === "Delete" || e.key === "Backspace") && state.selected >= 0) {
      e.preventDefault();
      removeWaypoint(state.selected);
    }
  });
}

async function init() {
  setPageState("loading");
  bindControls();
  renderTable();
  redrawPlan();
  const [robot, scenarios] = await Promise.allSettled([getRobot(), getScenarios()]);
  if (robot.status === "fulfilled") {
    state.robot = robot.value;
    buildRobotFields(robot.value);
  } else {
    showProblem(robot.reason);
  }
  if (scenarios.status === "fulfilled") {
    state.scenarios = scenarios.value.scenarios;
    $("scenario").append(
      ...state.scenarios.map((s) => el("option", { value: s.name, title: s.description }, s.name)),
    );
  } else if (robot.status === "fulfilled") {
    showProblem(scenarios.reason);
  }
  loadFromHash();
  window.addEventListener("hashchange", loadFromHash);
  setPageState("idle");
}

/** A link may name a scenario: /#scenario=square-4m. */
function loadFromHash() {
  const wanted = new URLSearchParams(location.hash.slice(1)).get("scenario");
  if (wanted && state.scenarios.some((s) => s.name === wanted) && !state.busy) {
    $("scenario").value = wanted;
    loadScenario(wanted);
    setPageState("idle");
  }
}

init();

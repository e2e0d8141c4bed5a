// The request form: reading a POST /v1/plan body out of the form and the waypoint list, and
// writing a scenario's request back into them. Every input's id is the dotted path of its
// field in the request body (e.g. "limits.speed", "start.v"), the same path a validation
// problem names. The corridor input takes a half-width or a JSON list of per-segment lanes.

import { el, fmt } from "./util.js";

/** Number fields of the form (id = dotted request path); empty means "leave out". */
const NUMBER_FIELDS = [
  "limits.motor_torque",
  "limits.motor_torque_rate",
  "limits.motor_speed",
  "limits.motor_power",
  "limits.speed",
  "limits.angular_speed",
  "limits.lateral_acceleration",
  "duration",
  "sample_period",
  "time_limit",
  "start.v",
  "start.omega",
  "start.torque_left",
  "start.torque_right",
];

/** Top-level request keys the form edits; any other key of a loaded request is kept as is. */
const FORM_KEYS = new Set([
  "waypoints",
  "limits",
  "objective",
  "duration",
  "allow_reverse",
  "corridor",
  "robot",
  "sample_period",
  "currents",
  "time_limit",
  "start",
]);

const byId = (id) => document.getElementById(id);

/** Set a dotted path in a nested object, creating the intermediate objects. */
function setPath(obj, path, value) {
  const parts = path.split(".");
  let node = obj;
  for (const part of parts.slice(0, -1)) node = node[part] ??= {};
  node[parts[parts.length - 1]] = value;
}

/** Get a dotted path of a nested object (undefined when absent). */
function getPath(obj, path) {
  return path.split(".").reduce((node, part) => (node == null ? undefined : node[part]), obj);
}

/**
 * The form's robot section: one number input per parameter of the default robot, with the
 * default value and unit of GET /v1/robot as placeholder and label.
 */
export function buildRobotFields(info) {
  const host = byId("robot-fields");
  host.replaceChildren();
  const params = info?.robot?.parameters ?? {};
  for (const [name, p] of Object.entries(params)) {
    if (typeof p.value !== "number") continue;
    const id = `robot.${name}`;
    host.append(
      el("label", { for: id, title: p.description }, name.replaceAll("_", " ")),
      el(
        "span",
        { class: "field-host", "data-field": id },
        el("input", {
          id,
          type: "number",
          step: "any",
          placeholder: fmt(p.value, 6),
          "data-robot": name,
        }),
        el("span", { class: "unit" }, p.unit || ""),
      ),
    );
  }
  byId("robot-name").textContent = info?.robot
    ? `${info.robot.name} (defaults of GET /v1/robot)`
    : "(GET /v1/robot unavailable)";
  const motor = info?.motor;
  if (motor) {
    const mp = motor.parameters;
    const val = (k) => (mp[k] ? `${fmt(mp[k].value)} ${mp[k].unit}` : "—");
    byId("motor-info").textContent =
      `Motor ${motor.name}: ${mp.phases?.value ?? "?"} phases, ` +
      `bus ${val("bus_voltage")}, phase current limit ${val("current_limit")}.`;
  }
}

/** Read a number input: {value} (undefined when empty) or {error} for text that is no number. */
function readNumber(input) {
  if (input.validity.badInput) return { error: "not a number" };
  const text = input.value.trim();
  if (text === "") return { value: undefined };
  const value = Number(text);
  return Number.isFinite(value) ? { value } : { error: "not a finite number" };
}

/** What the corridor input takes, for its messages. */
const CORRIDOR_FORMS =
  'a half-width [m] such as 0.3, or a JSON list with one entry per segment such as ' +
  '[0.5, {"left": 0.05, "right": 0.3}, null]';

/** Whether `v` is a usable width [m]: a finite number above zero. */
const isWidth = (v) => typeof v === "number" && Number.isFinite(v) && v > 0;

/**
 * One entry of a corridor list: a half-width [m], {left, right} [m] or null (no lane).
 * Returns an error {field, message} (field as a validation problem names it, e.g.
 * "corridor.1.left") or null when the entry is fine.
 */
function corridorEntryError(entry, k) {
  const field = `corridor.${k}`;
  if (entry === null || isWidth(entry)) return null;
  if (typeof entry !== "object" || Array.isArray(entry)) {
    return { field, message: `corridor[${k}]: a half-width [m], {"left", "right"} or null` };
  }
  const extra = Object.keys(entry).filter((key) => key !== "left" && key !== "right");
  if (extra.length) {
    return { field, message: `corridor[${k}]: unknown key ${extra.join(", ")} (left, right)` };
  }
  for (const side of ["left", "right"]) {
    if (!isWidth(entry[side])) {
      return {
        field: `${field}.${side}`,
        message: `corridor[${k}].${side}: a width above 0 [m] is needed`,
      };
    }
  }
  return null;
}

/**
 * The corridor input's text as a request value: undefined (empty: no corridor), a
 * half-width [m], or a list with one entry per segment (see corridorEntryError).
 * Returns {value} or {error: {field, message}}.
 */
export function parseCorridor(text) {
  const t = String(text ?? "").trim();
  if (t === "") return { value: undefined };
  if (!t.startsWith("[")) {
    const n = Number(t);
    if (isWidth(n)) return { value: n };
    return { error: { field: "corridor", message: `not a corridor: ${CORRIDOR_FORMS}` } };
  }
  let list;
  try {
    list = JSON.parse(t);
  } catch (err) {
    return { error: { field: "corridor", message: `not a JSON list (${err.message})` } };
  }
  if (!Array.isArray(list)) {
    return { error: { field: "corridor", message: `not a corridor: ${CORRIDOR_FORMS}` } };
  }
  for (let k = 0; k < list.length; k++) {
    const error = corridorEntryError(list[k], k);
    if (error) return { error };
  }
  return { value: list };
}

/** The corridor input's text of a request value (a number, a list, or none). */
export function corridorText(corridor) {
  if (typeof corridor === "number") return String(corridor);
  if (!Array.isArray(corridor)) return "";
  const entry = (e) =>
    e !== null && typeof e === "object"
      ? `{"left": ${e.left}, "right": ${e.right}}`
      : JSON.stringify(e);
  return `[${corridor.map(entry).join(", ")}]`;
}

/**
 * The POST /v1/plan body of the form and `waypoints` ({x, y, heading (rad) | null, stop}),
 * merged over `extras` (keys of a loaded request the form does not edit).
 * Returns {body, errors}: errors are [{field, message}] for inputs that hold no number and
 * for a corridor text that is no corridor (the body then must not be sent).
 */
export function buildRequest(waypoints, extras = {}) {
  const errors = [];
  const body = structuredClone(extras.top ?? {});
  body.waypoints = waypoints.map((w) => {
    const out = { x: w.x, y: w.y };
    if (w.heading !== null && w.heading !== undefined) out.heading = w.heading;
    if (w.stop) out.stop = true;
    return out;
  });
  body.limits = structuredClone(extras.limits ?? {});
  for (const id of NUMBER_FIELDS) {
    const { value, error } = readNumber(byId(id));
    if (error) errors.push({ field: id, message: error });
    else if (value !== undefined) setPath(body, id, value);
  }
  const corridor = parseCorridor(byId("corridor").value);
  const segments = waypoints.length - 1;
  if (corridor.error) {
    errors.push(corridor.error);
  } else if (Array.isArray(corridor.value) && segments > 0 && corridor.value.length !== segments) {
    errors.push({
      field: "corridor",
      message:
        `a corridor list needs one entry per segment: ${segments} for ` +
        `${waypoints.length} waypoints, not ${corridor.value.length}`,
    });
  } else if (corridor.value !== undefined) {
    body.corridor = corridor.value;
  }
  body.objective = byId("objective").value;
  if (body.objective === "energy" && body.duration === undefined) {
    errors.push({ field: "duration", message: "objective energy needs a duration" });
  }
  if (byId("allow_reverse").checked) body.allow_reverse = true;
  const robot = {};
  for (const input of document.querySelectorAll("#robot-fields input[data-robot]")) {
    const { value, error } = readNumber(input);
    if (error) errors.push({ field: input.id, message: error });
    else if (value !== undefined) robot[input.dataset.robot] = value;
  }
  if (Object.keys(robot).length) body.robot = { ...(extras.robot ?? {}), ...robot };
  else if (extras.robot) body.robot = structuredClone(extras.robot);
  // currents: false to skip the simulation; options only when one is set
  if (!byId("currents").checked) {
    body.currents = false;
  } else {
    const options = structuredClone(extras.currents ?? {});
    const { value, error } = readNumber(byId("currents.output_period"));
    if (error) errors.push({ field: "currents.output_period", message: error });
    else if (value !== undefined) options.output_period = value;
    if (Object.keys(options).length) body.currents = options;
  }
  return { body, errors };
}

/**
 * Write a request into the form; returns {waypoints, extras}: the waypoint list and the
 * parts of the request the form does not edit (kept and sent back unchanged).
 */
export function applyRequest(req) {
  for (const id of NUMBER_FIELDS) {
    const v = getPath(req, id);
    byId(id).value = typeof v === "number" ? String(v) : "";
  }
  byId("corridor").value = corridorText(req.corridor);
  // a request with a start state opens its group
  if (req.start !== null && typeof req.start === "object") byId("start-panel").open = true;
  const limitsExtras = {};
  for (const [k, v] of Object.entries(req.limits ?? {})) {
    if (!NUMBER_FIELDS.includes(`limits.${k}`)) limitsExtras[k] = v;
  }
  byId("objective").value = req.objective === "energy" ? "energy" : "time";
  byId("allow_reverse").checked = req.allow_reverse === true;
  const currents = req.currents ?? true;
  byId("currents").checked = currents !== false;
  const options = typeof currents === "object" && currents !== null ? { ...currents } : {};
  byId("currents.output_period").value =
    typeof options.output_period === "number" ? String(options.output_period) : "";
  delete options.output_period;
  const robotExtras = {};
  const known = new Set();
  for (const input of document.querySelectorAll("#robot-fields input[data-robot]")) {
    const v = req.robot?.[input.dataset.robot];
    input.value = typeof v === "number" ? String(v) : "";
    known.add(input.dataset.robot);
  }
  for (const [k, v] of Object.entries(req.robot ?? {})) if (!known.has(k)) robotExtras[k] = v;
  const top = {};
  for (const [k, v] of Object.entries(req)) if (!FORM_KEYS.has(k)) top[k] = v;
  const waypoints = (req.waypoints ?? []).map((w) => ({
    x: Number(w.x),
    y: Number(w.y),
    heading: typeof w.heading === "number" ? w.heading : null,
    stop: w.stop === true,
  }));
  const extras = {
    top,
    currents: Object.keys(options).length ? options : null,
    robot: Object.keys(robotExtras).length ? robotExtras : null,
    limits: Object.keys(limitsExtras).length ? limitsExtras : null,
  };
  return { waypoints, extras };
}

/** The limits of a request that the plots draw (undefined when not imposed). */
export function limitsOf(body) {
  return body?.limits ?? {};
}

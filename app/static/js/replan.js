// "Replan from here": the request that plans the rest of a shown plan's route from the
// robot's state at a time t of that plan, as planners/replan.py builds it. The first
// waypoint is the plan's position at t with its heading, then come the waypoints not yet
// reached (arrival time after t; the next one is dropped when the robot is as good as past
// it, see passed()), `start` is the speeds and motor torques at t, a corridor list
// keeps the entries of the segments left, a fixed duration becomes the time left, and
// everything else (limits, robot, options) is the original request's.

import { interp } from "./util.js";

/** The next waypoint is dropped when the robot is closer to it than this [m] ... */
export const REACHED_DISTANCE = 0.011;
/** ... or than it covers in this time [s] at its speed (planners/replan.py REACHED_TIME). */
export const REACHED_TIME = 0.05;

/**
 * Whether the robot in `at` (stateAt) is as good as past `waypoint`: closer than
 * REACHED_DISTANCE, or than |v| REACHED_TIME unless the waypoint asks for a stop or a
 * heading (as planners/replan.py `passed`).
 */
function passed(waypoint, at) {
  const near = Math.hypot(waypoint.x - at.x, waypoint.y - at.y);
  if (near < REACHED_DISTANCE) return true;
  if (waypoint.stop || (waypoint.heading !== undefined && waypoint.heading !== null)) return false;
  return near < Math.abs(at.v) * REACHED_TIME;
}

/**
 * The robot's state at `t` [s] of a POST /v1/plan answer, interpolated linearly between
 * samples: {t, x, y [m], heading [rad], v [m/s], omega [rad/s], torque_left,
 * torque_right [N m]}.
 */
export function stateAt(response, t) {
  const traj = response.trajectory;
  const tq = response.torques;
  const at = (column) => interp(traj.t, column, t);
  return {
    t,
    x: at(traj.x),
    y: at(traj.y),
    heading: at(traj.heading),
    v: at(traj.v),
    omega: at(traj.omega),
    torque_left: interp(tq.t, tq.left, t),
    torque_right: interp(tq.t, tq.right, t),
  };
}

/** Whether a plan can be replanned from `t` [s]: strictly inside it. */
export function canReplanAt(response, t) {
  return Number.isFinite(t) && t > 0 && t < response.duration;
}

/** Index of the first arrival time after `t` (times.length when none). */
function nextIndex(times, t) {
  let i = 0;
  while (i < times.length && times[i] <= t) i++;
  return i;
}

/**
 * The replan request of `request` (the body that produced `response`) from time `t` [s].
 * Returns {body, at}: `at` is the state at t (stateAt), the replan point to draw.
 */
export function replanRequest(request, response, t) {
  const at = stateAt(response, t);
  const waypoints = request.waypoints;
  const next = Math.max(1, Math.min(nextIndex(response.waypoint_times, t), waypoints.length - 1));
  let rest = waypoints.slice(next);
  if (rest.length > 1 && passed(rest[0], at)) rest = rest.slice(1);
  const { waypoints: _w, start: _s, ...body } = structuredClone(request);
  body.waypoints = [{ x: at.x, y: at.y, heading: at.heading }, ...structuredClone(rest)];
  if (Array.isArray(request.corridor)) {
    body.corridor = request.corridor.slice(request.corridor.length - rest.length);
  }
  if (typeof request.duration === "number") {
    body.duration = Math.max(request.duration - t, 0.01 * request.duration);
  }
  body.start = {
    v: at.v,
    omega: at.omega,
    torque_left: at.torque_left,
    torque_right: at.torque_right,
  };
  return { body, at };
}

// Downloads of a plan: the POST /v1/plan answer as JSON, and a CSV with one row per
// trajectory sample (trajectory columns, the torque references and, when simulated, the
// mean phase current of the output bucket that holds the sample).

import { interp, sampleIndex } from "./util.js";

const TRAJECTORY_COLUMNS = [
  "t",
  "x",
  "y",
  "heading",
  "v",
  "omega",
  "acceleration",
  "angular_acceleration",
  "wheel_speed_left",
  "wheel_speed_right",
  "motor_speed_left",
  "motor_speed_right",
];

/** Whether two columns hold the same numbers (the torques usually share the trajectory's t). */
function sameColumn(a, b) {
  if (a.length !== b.length) return false;
  for (let i = 0; i < a.length; i++) if (a[i] !== b[i]) return false;
  return true;
}

/** The CSV text of a plan: a header row, then one row per trajectory sample. */
export function planCsv(response) {
  const traj = response.trajectory;
  const torques = response.torques;
  const currents = response.currents;
  const header = [...TRAJECTORY_COLUMNS, "torque_left", "torque_right"];
  const shared = sameColumn(torques.t, traj.t);
  const phases = currents ? currents.left.length : 0;
  for (const side of ["left", "right"]) {
    for (let k = 1; k <= phases; k++) header.push(`current_${side}_${k}`);
  }
  const lines = [header.join(",")];
  for (let i = 0; i < traj.t.length; i++) {
    const t = traj.t[i];
    const cells = TRAJECTORY_COLUMNS.map((name) => traj[name][i]);
    if (shared) cells.push(torques.left[i], torques.right[i]);
    else cells.push(interp(torques.t, torques.left, t), interp(torques.t, torques.right, t));
    if (currents) {
      const b = sampleIndex(currents.t, t);
      for (const side of ["left", "right"]) {
        for (const column of currents[side]) cells.push(column[b]);
      }
    }
    lines.push(cells.map((v) => (Number.isFinite(v) ? String(v) : "")).join(","));
  }
  return `${lines.join("\n")}\n`;
}

/** The JSON text of a plan (the service's answer as it came, pretty-printed). */
export function planJson(response) {
  return `${JSON.stringify(response, null, 1)}\n`;
}

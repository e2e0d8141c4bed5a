// The summary of a plan: duration, solve time, peak torque ratio, peak phase current,
// energy and the verification errors, with every limit ratio of the verification.

import { DEG, el, fixed, fmt } from "./util.js";

/** Ratios above 1 by more than this are shown as violations (the planner's dense tolerance). */
const RATIO_TOLERANCE = 1e-3;

/** A definition-list row; `attrs` go on the value (ids and data-value for the tests). */
function row(label, value, attrs = {}, title = null) {
  return [el("dt", { title }, label), el("dd", attrs, value)];
}

function ratioText(r) {
  return `${fmt(r, 4)} ${r > 1 + RATIO_TOLERANCE ? "✗" : "✓"}`;
}

/** Sum of a per-motor pair {left, right}. */
const pairSum = (p) => (p ? p.left + p.right : NaN);

/**
 * Fill `host` with the summary of `response` (a POST /v1/plan answer) for `request`;
 * `roundTrip` is the wall time the page waited [s], `stale` whether the form changed since.
 */
export function renderSummary(host, response, request, roundTrip, stale) {
  const s = response.solver;
  const v = response.verification;
  const c = response.currents;
  const torqueRatio = v.limit_ratios.motor_torque;
  const peak = c ? Math.max(...c.peak.left, ...c.peak.right) : null;
  const rows = [
    row("status", `${response.status} · ${response.message}`, { id: "sum-status" }),
    row("duration", `${fixed(response.duration, 3)} s`, {
      id: "sum-duration",
      "data-value": String(response.duration),
    }),
    row(
      "solve time",
      `${fixed(s.solve_seconds, 3)} s`,
      { id: "sum-solve", title: `build ${fixed(s.build_seconds, 3)} s` },
      "time in IPOPT",
    ),
    row(
      "solver",
      `${s.return_status}, ${s.iterations} it., ${s.solves} solve(s), ${s.refinements} refinement(s)${s.cached ? ", cached" : ""}`,
    ),
    row(
      "service time",
      `plan ${fixed(response.timing.plan_seconds, 3)} s · currents ${fixed(response.timing.currents_seconds, 3)} s · round trip ${fixed(roundTrip, 3)} s`,
    ),
    row(
      "peak torque ratio",
      torqueRatio === undefined ? "—" : ratioText(torqueRatio),
      { id: "sum-torque-ratio" },
      "max |T| / motor_torque over the returned samples",
    ),
    row(
      "peak phase current",
      peak === null ? "— (no currents)" : `${fmt(peak, 4)} A`,
      { id: "sum-peak-current" },
      "largest phase current of either motor over the run",
    ),
  ];
  if (c) {
    rows.push(
      row(
        "energy (bus)",
        `${fmt(pairSum(c.energy.bus), 4)} J`,
        {
          id: "sum-energy",
          title: `left ${fmt(c.energy.bus.left, 4)} J, right ${fmt(c.energy.bus.right, 4)} J`,
        },
        "net energy drawn from the DC bus by both drives (negative: regenerated)",
      ),
      row("copper loss", `${fmt(pairSum(c.energy.copper), 4)} J`),
      row("mechanical", `${fmt(pairSum(c.energy.mechanical), 4)} J`),
      row(
        "torque error RMS",
        `L ${fmt(c.torque_error_rms.left, 3)} · R ${fmt(c.torque_error_rms.right, 3)} N m`,
      ),
    );
  } else {
    rows.push(row("energy", "— (no currents)", { id: "sum-energy" }));
  }
  if (response.objective_value !== null && request.objective === "energy") {
    rows.push(row("objective ∫T²dt / T_max²", `${fmt(response.objective_value, 5)} s`));
  }

  const verification = [
    row(
      "re-sim. goal error",
      `${fmt(v.resim_final_error, 3)} m`,
      { id: "sum-resim" },
      "open-loop re-simulation of the torques",
    ),
    row("re-sim. waypoint error", `${fmt(v.resim_max_waypoint_error, 3)} m`),
    row(
      "heading error",
      `${fmt(v.max_heading_error * DEG, 3)}°`,
      {},
      "at waypoints with a heading",
    ),
    row("stop speed", fmt(v.max_stop_speed, 3), {}, "max(|v|, |ω|) at stop waypoints"),
  ];
  const ratios = Object.keys(v.limit_ratios).map((name) => {
    const dense = v.dense_limit_ratios[name];
    const bad = v.limit_ratios[name] > 1 + RATIO_TOLERANCE || dense > 1 + RATIO_TOLERANCE;
    return row(
      name,
      `${fmt(v.limit_ratios[name], 4)} (dense ${fmt(dense, 4)})`,
      { class: bad ? "bad" : "good" },
      "max |value| / limit on the samples (and on a dense grid)",
    );
  });
  const untracked = c ? c.untracked.left.length + c.untracked.right.length : 0;

  host.classList.toggle("stale", stale);
  const parts = [
    el(
      "h2",
      {},
      "Summary",
      stale ? el("span", { class: "hint" }, " · edited since: press Plan") : null,
    ),
    el("dl", {}, rows),
    el("h3", {}, "Verification"),
    el("dl", { id: "sum-verification" }, verification),
    el("h3", {}, "Limit ratios"),
    el("dl", {}, ratios),
    untracked
      ? el(
          "p",
          { class: "hint" },
          `${untracked} short interval(s) where a drive missed its torque reference at its limit.`,
        )
      : null,
    response.warnings.length
      ? [
          el("h3", {}, "Warnings"),
          el(
            "ul",
            {},
            response.warnings.map((w) => el("li", {}, w)),
          ),
        ]
      : null,
  ];
  host.replaceChildren(...parts.flat().filter(Boolean));
}

/** Dim the summary (the form changed since the plan), or undim it. */
export function markSummaryStale(host, stale) {
  host.classList.toggle("stale", stale);
  const head = host.querySelector("h2");
  if (!head) return;
  head.querySelector(".hint")?.remove();
  if (stale) head.append(el("span", { class: "hint" }, " · edited since: press Plan"));
}

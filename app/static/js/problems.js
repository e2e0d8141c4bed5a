// Showing a failed plan request: the problem's title and detail in the panel above the form,
// and each named field's message next to that field (a validation error's `errors`, an
// infeasible plan's diagnosis `culprits`, the time limit of solver_time_limit). A busy
// service (503 overloaded) shows its retry hint with a Retry button that waits it out.

import { el } from "./util.js";

const panel = () => document.getElementById("problem");

/** The element that shows messages about a dotted request field (the nearest named parent). */
function hostOf(field) {
  // "corridor[3].left" (a diagnosis) is "corridor.3.left" (a validation error)
  const parts = String(field)
    .replace(/\[(\d+)\]/g, ".$1")
    .split(".");
  while (parts.length) {
    const host = document.querySelector(`[data-field="${CSS.escape(parts.join("."))}"]`);
    if (host) return host;
    parts.pop();
  }
  return null;
}

/** Put `message` next to `field`; returns whether the page has a place for that field. */
function annotate(field, message, kind = "error") {
  const host = hostOf(field);
  if (!host) return false;
  host.classList.add("invalid");
  host.append(
    el(
      "div",
      { class: `field-error${kind === "suggestion" ? " suggestion" : ""}`, role: "alert" },
      message,
    ),
  );
  // open the collapsed robot section when the message is inside it
  const details = host.closest("details");
  if (details) details.open = true;
  return true;
}

/** Remove every problem message from the page. */
export function clearProblems() {
  const p = panel();
  p.hidden = true;
  p.className = "problem";
  p.replaceChildren();
  for (const node of document.querySelectorAll(".field-error")) node.remove();
  for (const node of document.querySelectorAll(".invalid")) node.classList.remove("invalid");
}

/** Errors the page found itself before sending (inputs that hold no number). */
export function showClientErrors(errors) {
  clearProblems();
  const p = panel();
  p.hidden = false;
  p.append(el("h3", {}, "Fix the form first"));
  for (const e of errors) annotate(e.field, e.message);
  p.append(
    el(
      "ul",
      {},
      errors.map((e) => el("li", {}, `${e.field}: ${e.message}`)),
    ),
  );
  return waypointIndices(errors.map((e) => e.field));
}

/** Indices of the waypoints among dotted field names ("waypoints.3.x" -> 3). */
function waypointIndices(fields) {
  const out = [];
  for (const f of fields) {
    const m = /^waypoints\.(\d+)/.exec(f);
    if (m) out.push(Number(m[1]));
  }
  return out;
}

/**
 * Show an ApiProblem (see api.js). `onRetry` runs the request again (the Retry button of a
 * busy service). Returns the waypoint indices the problem names, for the plan view.
 */
export function showProblem(err, onRetry) {
  clearProblems();
  const problem = err.problem ?? { title: "Error", detail: String(err.message) };
  const p = panel();
  p.hidden = false;
  p.dataset.code = problem.code ?? "";
  p.append(
    el("h3", {}, problem.title ?? "Request failed"),
    el("p", { class: "detail" }, problem.detail ?? ""),
  );
  const fields = [];

  if (Array.isArray(problem.errors) && problem.errors.length) {
    const items = problem.errors.map((e) => {
      fields.push(e.field);
      const placed = annotate(e.field, e.message);
      return el(
        "li",
        {},
        el("code", {}, e.field),
        `: ${e.message}`,
        placed ? "" : " (not a form field)",
      );
    });
    p.append(el("ul", {}, items));
  }

  const diag = problem.diagnosis;
  if (diag) {
    if (diag.message !== problem.detail) p.append(el("p", { class: "diagnosis" }, diag.message));
    const culprits = diag.culprits ?? [];
    if (culprits.length) {
      p.append(
        el(
          "ul",
          {},
          culprits.map((c) => {
            const text = diag.suggestions?.[c] ?? `relaxing ${c} makes the request feasible`;
            fields.push(c);
            annotate(c, text, "suggestion");
            return el("li", {}, el("code", {}, c), `: ${text}`);
          }),
        ),
      );
    }
  }

  if (problem.code === "solver_time_limit" && problem.time_limit != null) {
    annotate(
      "time_limit",
      `the solver stopped at the limit of ${problem.time_limit} s`,
      "suggestion",
    );
  }

  if (err.status === 503) {
    p.classList.add("busy");
    const wait = Number.isFinite(err.retryAfter) ? err.retryAfter : 1;
    const button = el("button", { type: "button", disabled: wait > 0 }, "Retry");
    const hint = el("span", { class: "retry-hint" });
    let left = wait;
    const tick = () => {
      hint.textContent =
        left > 0 ? ` The service asks to retry in ${left} s.` : " You can retry now.";
      button.disabled = left > 0;
      if (left-- > 0) setTimeout(tick, 1000);
    };
    tick();
    button.addEventListener("click", () => onRetry?.());
    p.append(el("p", {}, button, hint));
  }

  const meta = [
    problem.code ? `code ${problem.code}` : null,
    err.status ? `HTTP ${err.status}` : null,
    problem.solver_status ? `solver ${problem.solver_status}` : null,
    problem.solver_return_status ? `IPOPT ${problem.solver_return_status}` : null,
    problem.request_id ? `request ${problem.request_id}` : null,
  ].filter(Boolean);
  p.append(el("p", { class: "meta" }, meta.join(" · ")));
  // bring the first field that got a message into view (the panel itself is at the top)
  document.querySelector(".field-error")?.scrollIntoView({ block: "nearest" });
  return waypointIndices(fields);
}

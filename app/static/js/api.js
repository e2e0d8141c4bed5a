// The service's HTTP API as the page uses it. Errors come back as RFC 9457 problems
// (application/problem+json with a stable `code`); they are thrown as ApiProblem.

/** A failed request: the problem object, the HTTP status and, for 503, the retry hint. */
export class ApiProblem extends Error {
  constructor(problem, status, retryAfter = null) {
    super(problem.detail || problem.title || `HTTP ${status}`);
    this.name = "ApiProblem";
    this.problem = problem;
    this.status = status;
    this.retryAfter = retryAfter;
  }
}

/** The seconds of a Retry-After header (an integer or an HTTP date), or null. */
function retryAfterSeconds(header) {
  if (!header) return null;
  const n = Number(header);
  if (Number.isFinite(n)) return Math.max(0, n);
  const date = Date.parse(header);
  return Number.isFinite(date) ? Math.max(0, Math.round((date - Date.now()) / 1000)) : null;
}

/** Fetch JSON; a non-2xx answer throws ApiProblem (a non-problem body becomes one). */
async function request(path, options = {}) {
  let response;
  try {
    response = await fetch(path, {
      ...options,
      headers: { Accept: "application/json, application/problem+json", ...(options.headers || {}) },
    });
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiProblem(
      {
        title: "Service unreachable",
        detail: `the request failed: ${err.message}`,
        code: "network",
      },
      0,
    );
  }
  const text = await response.text();
  let body = null;
  try {
    body = text ? JSON.parse(text) : null;
  } catch {
    body = null;
  }
  if (!response.ok) {
    const problem =
      body && typeof body === "object" && "code" in body
        ? body
        : { title: `HTTP ${response.status}`, detail: text.slice(0, 300), code: "http" };
    const retry = retryAfterSeconds(response.headers.get("Retry-After"));
    throw new ApiProblem(problem, response.status, retry ?? problem.retry_after ?? null);
  }
  return body;
}

/** GET /v1/robot: the default robot and motor profiles with units and descriptions. */
export function getRobot() {
  return request("/v1/robot");
}

/** GET /v1/scenarios: the example requests of examples/scenarios/. */
export function getScenarios() {
  return request("/v1/scenarios");
}

/** POST /v1/plan; `signal` (an AbortSignal) cancels the wait. */
export function postPlan(body, signal) {
  return request("/v1/plan", {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body),
    signal,
  });
}

/** POST /v1/plan/export/{kind} (kind "vda5050" or "ros2"): the plan in that format. */
export function postExport(kind, body, signal) {
  return request(`/v1/plan/export/${kind}`, {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body),
    signal,
  });
}

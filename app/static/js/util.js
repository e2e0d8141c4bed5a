// Small helpers shared by the page's modules: DOM creation, number formatting, the speed
// colour map and column arithmetic.

/**
 * Create an element: el("td", {class: "x", title: "…"}, child, "text", …).
 * Attributes whose value is null/undefined/false are left out; `true` sets an empty attribute.
 */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value === null || value === undefined || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      node.addEventListener(key.slice(2), value);
    } else {
      node.setAttribute(key, value === true ? "" : String(value));
    }
  }
  for (const child of children.flat(Infinity)) {
    if (child === null || child === undefined || child === false) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

/** A number with `digits` significant digits, without exponent for everyday magnitudes. */
export function fmt(value, digits = 4) {
  if (value === null || value === undefined || Number.isNaN(value)) return "—";
  if (!Number.isFinite(value)) return value > 0 ? "∞" : "−∞";
  if (value === 0) return "0";
  const mag = Math.abs(value);
  if (mag >= 1e6 || mag < 1e-4) return value.toExponential(digits - 1);
  return String(Number(value.toPrecision(digits)));
}

/** A number with a fixed count of decimals (durations and times). */
export function fixed(value, decimals = 3) {
  if (value === null || value === undefined || !Number.isFinite(value)) return "—";
  return value.toFixed(decimals);
}

/** Round to a multiple of `step` and drop the binary noise (0.30000000000000004 -> 0.3). */
export function roundTo(value, step) {
  const n = Math.round(value / step) * step;
  return Number(n.toFixed(6));
}

export const DEG = 180 / Math.PI;

/** Largest absolute value of a column (0 for an empty one). */
export function maxAbs(values) {
  let m = 0;
  for (const v of values) if (Math.abs(v) > m) m = Math.abs(v);
  return m;
}

/** [min, max] of a column, by a loop (spreading a long column into Math.min overflows). */
export function extent(values) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const v of values) {
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  return [lo, hi];
}

/** Index of the last sample with t[i] <= time in an increasing column (binary search). */
export function sampleIndex(t, time) {
  let lo = 0;
  let hi = t.length - 1;
  if (hi < 0) return -1;
  if (time <= t[0]) return 0;
  if (time >= t[hi]) return hi;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (t[mid] <= time) lo = mid;
    else hi = mid;
  }
  return lo;
}

/** Linear interpolation of column `y` (aligned with increasing `t`) at `time`. */
export function interp(t, y, time) {
  const i = sampleIndex(t, time);
  if (i < 0) return NaN;
  if (i >= t.length - 1 || t[i + 1] === t[i]) return y[i];
  const a = (time - t[i]) / (t[i + 1] - t[i]);
  return y[i] + a * (y[i + 1] - y[i]);
}

// A perceptually ordered colour scale for the speed along the path (dark blue -> teal ->
// green -> yellow), as RGB stops at equal spacing; colours between stops are interpolated.
const SPEED_STOPS = [
  [48, 18, 120],
  [42, 80, 160],
  [33, 140, 141],
  [60, 187, 117],
  [170, 215, 60],
  [250, 215, 40],
];

/** CSS colour of `value` on the speed scale from 0 to `max`. */
export function speedColor(value, max) {
  const f = max > 0 ? Math.min(1, Math.max(0, Math.abs(value) / max)) : 0;
  const x = f * (SPEED_STOPS.length - 1);
  const i = Math.min(SPEED_STOPS.length - 2, Math.floor(x));
  const a = x - i;
  const c = SPEED_STOPS[i].map((v, k) => Math.round(v + a * (SPEED_STOPS[i + 1][k] - v)));
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

/** Save `text` as a file named `name` through a temporary object URL. */
export function download(name, text, type) {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = el("a", { href: url, download: name });
  document.body.append(a);
  a.click();
  a.remove();
  // revoke on the next turn so that the browser has started the download
  setTimeout(() => URL.revokeObjectURL(url), 0);
}

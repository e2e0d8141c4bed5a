// The linked time plots of a plan (uPlot): speed and yaw rate against their limits, the
// motor torques against the torque limit, the motor speeds and the phase currents of each
// motor. The cursors are linked with uPlot's sync API; zoom and pan are linked through the
// charts' x scales (a setScale hook copies one chart's time window to the others), so
// drag-zoom, wheel zoom and Shift+drag pan move every plot together. A click (no drag)
// picks a time, drawn as a vertical line on every plot (the replan time of the page).

import uPlot from "../vendor/uplot/uPlot.esm.js";
import { el, extent, fmt } from "./util.js";

const SYNC_KEY = "srm-plan";
const HEIGHT = 180;
const LIMIT_STYLE = { stroke: "#d92d20", width: 1, dash: [6, 4] };
const PAIR_COLORS = { left: "#1f6fb4", right: "#e8710a" };
const PHASE_COLORS = ["#1f6fb4", "#e8710a", "#2a9d55", "#9b3fbf", "#c9184a", "#5e6c84"];
const PIN_COLOR = "#7a2ab8";
const CLICK_SLOP = 4; // px: a press that moves less than this is a click, not a drag

/** A column of `n` copies of `value` (a limit drawn as a series, so it sets the y range). */
const constant = (n, value) => new Array(n).fill(value);

export class Plots {
  /**
   * @param {HTMLElement} container  the grid the plot panels go into
   * @param {(time: number | null) => void} onCursor  the time under the cursor [s], or null
   * @param {(time: number) => void} onPick  the time [s] a click on a plot picked
   */
  constructor(container, onCursor, onPick = () => {}) {
    this.container = container;
    this.onCursor = onCursor;
    this.onPick = onPick;
    this.pin = null; // the picked time [s], drawn on every plot
    this.charts = [];
    this.range = [0, 1];
    this.syncing = false;
    new ResizeObserver(() => this._resize()).observe(container);
  }

  /** Draw a vertical line at `time` [s] on every plot (null: none). */
  setPin(time) {
    this.pin = Number.isFinite(time) ? time : null;
    for (const u of this.charts) u.redraw(false, false);
  }

  /** The picked time's line on one chart (a uPlot draw hook, canvas pixels). */
  _drawPin(u) {
    if (this.pin === null) return;
    const x = u.valToPos(this.pin, "x", true);
    const { left, top, width, height } = u.bbox;
    if (!(x >= left && x <= left + width)) return;
    const dpr = window.devicePixelRatio || 1;
    const ctx = u.ctx;
    ctx.save();
    ctx.strokeStyle = PIN_COLOR;
    ctx.lineWidth = 1.5 * dpr;
    ctx.setLineDash([4 * dpr, 3 * dpr]);
    ctx.beginPath();
    ctx.moveTo(x, top);
    ctx.lineTo(x, top + height);
    ctx.stroke();
    ctx.restore();
  }

  /** Remove every chart. */
  clear() {
    for (const u of this.charts) u.destroy();
    this.charts = [];
    this.container.replaceChildren();
  }

  /**
   * Draw the plots of `response` (a POST /v1/plan answer) for the request that produced it;
   * `robotInfo` (GET /v1/robot) gives the phase current limit.
   */
  render(response, request, robotInfo) {
    this.clear();
    const traj = response.trajectory;
    const torques = response.torques;
    const limits = request.limits ?? {};
    this.range = [0, response.duration];
    // draw the negative speed limit only when the robot may or does reverse
    const [vlo, vhi] = extent(traj.v);
    const reverse = request.allow_reverse === true || vlo < -1e-3 * Math.max(vhi, -vlo);
    const specs = [
      {
        title: "Speed v",
        unit: "m/s",
        t: traj.t,
        series: [{ label: "v", data: traj.v, stroke: PAIR_COLORS.left }],
        limit: limits.speed,
        limitName: "speed",
        negative: reverse,
      },
      {
        title: "Yaw rate ω",
        unit: "rad/s",
        t: traj.t,
        series: [{ label: "ω", data: traj.omega, stroke: PAIR_COLORS.left }],
        limit: limits.angular_speed,
        limitName: "angular_speed",
        negative: true,
      },
      {
        title: "Motor torque (motor side)",
        unit: "N m",
        t: torques.t,
        series: [
          { label: "left", data: torques.left, stroke: PAIR_COLORS.left },
          { label: "right", data: torques.right, stroke: PAIR_COLORS.right },
        ],
        limit: limits.motor_torque,
        limitName: "motor_torque",
        negative: true,
      },
      {
        title: "Motor speed",
        unit: "rad/s",
        t: traj.t,
        series: [
          { label: "left", data: traj.motor_speed_left, stroke: PAIR_COLORS.left },
          { label: "right", data: traj.motor_speed_right, stroke: PAIR_COLORS.right },
        ],
        limit: limits.motor_speed,
        limitName: "motor_speed",
        negative: true,
      },
    ];
    const currents = response.currents;
    const currentLimit = robotInfo?.motor?.parameters?.current_limit?.value;
    for (const side of ["left", "right"]) {
      if (!currents) {
        specs.push({
          title: `Phase currents, ${side} motor`,
          empty: this._noCurrents(request, response),
        });
        continue;
      }
      specs.push({
        title: `Phase currents, ${side} motor (mean per ${fmt(currents.output_period * 1e3, 3)} ms)`,
        unit: "A",
        t: currents.t,
        series: currents[side].map((col, k) => ({
          label: `phase ${k + 1}`,
          data: col,
          stroke: PHASE_COLORS[k % PHASE_COLORS.length],
          stepped: true,
        })),
        limit: typeof currentLimit === "number" ? currentLimit : undefined,
        limitName: "current_limit",
        negative: false,
      });
    }
    const width = this._chartWidth();
    for (const spec of specs) {
      const host = el("div", { class: "plot", "data-plot": spec.title });
      this.container.append(host);
      if (spec.empty) {
        host.append(el("div", { class: "empty" }, el("b", {}, spec.title), el("br"), spec.empty));
        continue;
      }
      this.charts.push(this._chart(host, spec, width));
    }
    this.resetZoom();
  }

  /** Why a plan has no phase currents. */
  _noCurrents(request, response) {
    if (request.currents === false) return "not simulated: the request turned phase currents off";
    const warn = (response.warnings ?? []).join(" ");
    return warn ? `not simulated: ${warn}` : "not simulated";
  }

  /** One uPlot chart for a spec. */
  _chart(host, spec, width) {
    const n = spec.t.length;
    const series = [{ label: "t [s]", value: (u, v) => (v == null ? "—" : v.toFixed(3)) }];
    const data = [spec.t];
    for (const s of spec.series) {
      series.push({
        label: s.label,
        stroke: s.stroke,
        width: 1.5,
        value: (u, v) => (v == null ? "—" : fmt(v, 4)),
        paths: s.stepped ? uPlot.paths.stepped({ align: 1 }) : undefined,
        points: { show: false },
      });
      data.push(s.data);
    }
    let title = `${spec.title} [${spec.unit}]`;
    if (Number.isFinite(spec.limit)) {
      series.push({ label: `+${spec.limitName}`, ...LIMIT_STYLE, points: { show: false } });
      data.push(constant(n, spec.limit));
      if (spec.negative) {
        series.push({ label: `−${spec.limitName}`, ...LIMIT_STYLE, points: { show: false } });
        data.push(constant(n, -spec.limit));
      }
    } else if (spec.limitName !== "current_limit") {
      title += ` · no ${spec.limitName} limit`;
    }
    const opts = {
      title,
      width,
      height: HEIGHT,
      scales: { x: { time: false } },
      series,
      axes: [
        { label: "t [s]", labelSize: 14, size: 36 },
        { size: 52, values: (u, ticks) => ticks.map((v) => fmt(v, 3)) },
      ],
      legend: { live: true },
      cursor: {
        y: false, // no horizontal crosshair: the y scales of the plots differ
        sync: { key: SYNC_KEY, scales: ["x", null] },
        drag: { x: true, y: false, setScale: true },
        // double-click: every plot back to the whole plan
        bind: {
          dblclick: () => (e) => {
            if (e.button === 0) this.resetZoom();
            return null;
          },
        },
      },
      hooks: {
        setScale: [(u, key) => this._syncScale(u, key)],
        setCursor: [(u) => this._cursor(u)],
        draw: [(u) => this._drawPin(u)],
      },
      plugins: [this._zoomPan()],
    };
    return new uPlot(opts, data, host);
  }

  /** Copy one chart's time window to the others. */
  _syncScale(u, key) {
    if (key !== "x") return;
    const { min, max } = u.scales.x;
    if (min == null || max == null) return;
    // the window each chart shows, on its panel (read by the end-to-end test)
    u.root.parentElement.dataset.window = `${min.toFixed(4)},${max.toFixed(4)}`;
    if (this.syncing) return;
    this.syncing = true;
    try {
      for (const other of this.charts) {
        if (other !== u) other.setScale("x", { min, max });
      }
    } finally {
      this.syncing = false;
    }
  }

  /** Report the time under the cursor (every linked chart reports the same time). */
  _cursor(u) {
    const left = u.cursor.left;
    this.onCursor(left == null || left < 0 ? null : u.posToVal(left, "x"));
  }

  /** Set a time window on every chart, kept inside the plan. */
  _setWindow(min, max) {
    const [t0, t1] = this.range;
    const span = Math.min(max - min, t1 - t0);
    if (min < t0) [min, max] = [t0, t0 + span];
    if (max > t1) [min, max] = [t1 - span, t1];
    if (this.charts.length) this.charts[0].setScale("x", { min, max });
  }

  /** Every plot back to the whole plan. */
  resetZoom() {
    const [t0, t1] = this.range;
    if (!this.charts.length) return;
    this.syncing = true;
    try {
      for (const u of this.charts) u.setScale("x", { min: t0, max: t1 });
    } finally {
      this.syncing = false;
    }
  }

  /** A uPlot plugin: the wheel zooms about the pointer, Shift+drag pans. */
  _zoomPan() {
    const plots = this;
    return {
      hooks: {
        ready(u) {
          const over = u.over;
          over.addEventListener(
            "wheel",
            (e) => {
              e.preventDefault();
              const { min, max } = u.scales.x;
              const x = e.clientX - over.getBoundingClientRect().left;
              const at = u.posToVal(x, "x");
              const f = e.deltaY < 0 ? 0.8 : 1.25;
              const span = Math.max((max - min) * f, 1e-3);
              const a = (at - min) / (max - min);
              plots._setWindow(at - a * span, at + (1 - a) * span);
            },
            { passive: false },
          );
          // a click without a drag picks the time under it
          let down = null;
          over.addEventListener("mousedown", (e) => {
            down = e.button === 0 && !e.shiftKey ? [e.clientX, e.clientY] : null;
          });
          over.addEventListener("mouseup", (e) => {
            if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) >= CLICK_SLOP) return;
            down = null;
            const t = u.posToVal(e.clientX - over.getBoundingClientRect().left, "x");
            const [t0, t1] = plots.range;
            if (Number.isFinite(t)) plots.onPick(Math.min(t1, Math.max(t0, t)));
          });
          // capture on the chart's root, before uPlot's own mousedown starts a selection
          u.root.addEventListener(
            "mousedown",
            (e) => {
              if (!e.shiftKey || e.button !== 0 || !over.contains(e.target)) return;
              e.preventDefault();
              e.stopPropagation();
              const start = e.clientX;
              const { min, max } = u.scales.x;
              const perPx = (max - min) / over.clientWidth;
              const move = (m) => {
                const shift = (m.clientX - start) * perPx;
                plots._setWindow(min - shift, max - shift);
              };
              const up = () => {
                window.removeEventListener("mousemove", move);
                window.removeEventListener("mouseup", up);
              };
              window.addEventListener("mousemove", move);
              window.addEventListener("mouseup", up);
            },
            true,
          );
        },
      },
    };
  }

  _chartWidth() {
    const first = this.container.querySelector(".plot");
    const columns = getComputedStyle(this.container).gridTemplateColumns.split(" ").length || 1;
    const total = this.container.clientWidth;
    const gap = 10 * (columns - 1);
    const w = first ? first.clientWidth - 8 : (total - gap) / columns - 10;
    return Math.max(240, Math.floor(w));
  }

  _resize() {
    if (!this.charts.length) return;
    const w = this._chartWidth();
    for (const u of this.charts)
      if (Math.abs(u.width - w) > 2) u.setSize({ width: w, height: HEIGHT });
  }
}

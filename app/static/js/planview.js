// The plan view: a canvas in metres with a grid, where waypoints are placed (click), moved
// (drag) and deleted (right-click), and where a plan is drawn: the path coloured by speed,
// heading chevrons, the corridor or per-segment lanes, the waypoint arrival times and,
// while the pointer is over a time plot (or at the picked time), the robot at that instant.
// After a replan the previous plan is drawn too (dimmed, dashed) with the replan point.
// Wheel zooms about the pointer; dragging the empty background pans. The canvas carries
// data-plans (plans drawn) and data-lanes (lanes drawn) for the end-to-end test.

import { extent, fixed, fmt, interp, maxAbs, speedColor } from "./util.js";

const HIT_RADIUS = 9; // px: how close a press must be to grab a waypoint
const CLICK_SLOP = 4; // px: a press that moves less than this is a click, not a pan
const PREVIOUS_COLOR = "#667085";
const REPLAN_COLOR = "#7a2ab8";
const NICE_STEPS = [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000];

export class PlanView {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {object} handlers  onAdd(x, y), onMove(i, x, y, done), onDelete(i), onSelect(i),
   *                           onPointer(x, y) (world position under the pointer, or null)
   * @param {() => boolean} snap  whether placing and dragging snap to the 0.1 m grid
   */
  constructor(canvas, handlers, snap) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.handlers = handlers;
    this.snap = snap;
    this.view = { cx: 5, cy: 3, scale: 60 }; // centre [m] and pixels per metre
    this.waypoints = [];
    this.selected = -1;
    this.badPoints = new Set();
    this.corridor = null;
    this.result = null; // {response, request, stale}
    this.previous = null; // {response, request, at: {t, x, y, heading}} after a replan
    this.markerTime = null;
    this.pinTime = null;
    this.halfTrack = 0.25;
    this.press = null; // the pointer press in progress
    this.width = 0;
    this.height = 0;
    this._bindEvents();
    new ResizeObserver(() => this._resize()).observe(canvas);
    this._resize();
  }

  // ---- state in ---------------------------------------------------------------------

  /**
   * The editable waypoints, the selected index and the form's corridor: a half-width [m],
   * a per-segment list (see lanesOf) or null.
   */
  setWaypoints(waypoints, selected, corridor) {
    this.waypoints = waypoints;
    this.selected = selected;
    this.corridor = corridor;
    this.draw();
  }

  /** Waypoint indices a problem names (drawn in red). */
  setBadPoints(indices) {
    this.badPoints = new Set(indices);
    this.draw();
  }

  /** The last plan: the response, the request that produced it, and whether edits since. */
  setResult(result) {
    this.result = result;
    this.draw();
  }

  /**
   * The plan a replan replaced, drawn dimmed and dashed under the shown one, and the replan
   * point `at` ({t [s], x, y [m], heading [rad]}); null: none.
   */
  setPrevious(previous) {
    this.previous = previous;
    this.draw();
  }

  /** Show the robot at `time` [s] on the plan (null hides it, or shows the picked time). */
  setMarker(time) {
    if (time === this.markerTime) return;
    this.markerTime = time;
    this.draw();
  }

  /** The picked time [s] (the replan time), where the robot shows while no plot is hovered. */
  setPin(time) {
    this.pinTime = Number.isFinite(time) ? time : null;
    this.draw();
  }

  setHalfTrack(value) {
    if (Number.isFinite(value) && value > 0) this.halfTrack = value;
  }

  /** Fit the view to the waypoints, the path and the corridor. */
  fit() {
    const xs = this.waypoints.map((w) => w.x);
    const ys = this.waypoints.map((w) => w.y);
    for (const traj of [this.result?.response?.trajectory, this.previous?.response?.trajectory]) {
      if (!traj) continue;
      xs.push(...extent(traj.x));
      ys.push(...extent(traj.y));
    }
    if (xs.length === 0) {
      this.view = { cx: 5, cy: 3, scale: this._scaleFor(12, 8) };
    } else {
      const corridor = this.result?.request?.corridor ?? this.corridor;
      const segments = Array.isArray(corridor) ? corridor.length : 1;
      const widths = lanesOf(corridor, segments).map((l) => (l ? Math.max(l.left, l.right) : 0));
      const pad = Math.max(0, ...widths) + 0.5;
      const x0 = Math.min(...xs) - pad;
      const x1 = Math.max(...xs) + pad;
      const y0 = Math.min(...ys) - pad;
      const y1 = Math.max(...ys) + pad;
      this.view = {
        cx: (x0 + x1) / 2,
        cy: (y0 + y1) / 2,
        scale: this._scaleFor(Math.max(x1 - x0, 1), Math.max(y1 - y0, 1)),
      };
    }
    this.draw();
  }

  _scaleFor(spanX, spanY) {
    const w = Math.max(this.width - 60, 100);
    const h = Math.max(this.height - 50, 100);
    return Math.min(w / spanX, h / spanY);
  }

  // ---- coordinates ------------------------------------------------------------------

  toScreen(x, y) {
    const { cx, cy, scale } = this.view;
    return [this.width / 2 + (x - cx) * scale, this.height / 2 - (y - cy) * scale];
  }

  toWorld(px, py) {
    const { cx, cy, scale } = this.view;
    return [cx + (px - this.width / 2) / scale, cy - (py - this.height / 2) / scale];
  }

  /** A world position rounded to the 0.1 m grid (unless snapping is off or Alt is held). */
  _place(px, py, event) {
    let [x, y] = this.toWorld(px, py);
    const step = this.snap() && !event.altKey ? 0.1 : 0.001;
    x = Number((Math.round(x / step) * step).toFixed(3));
    y = Number((Math.round(y / step) * step).toFixed(3));
    return [x, y];
  }

  /** Index of the waypoint under a screen position (the topmost), or -1. */
  _hit(px, py) {
    for (let i = this.waypoints.length - 1; i >= 0; i--) {
      const [sx, sy] = this.toScreen(this.waypoints[i].x, this.waypoints[i].y);
      if (Math.hypot(sx - px, sy - py) <= HIT_RADIUS) return i;
    }
    return -1;
  }

  _local(event) {
    const r = this.canvas.getBoundingClientRect();
    return [event.clientX - r.left, event.clientY - r.top];
  }

  // ---- events -----------------------------------------------------------------------

  _bindEvents() {
    const c = this.canvas;
    c.addEventListener("pointerdown", (e) => {
      if (e.button !== 0) return;
      const [px, py] = this._local(e);
      const index = this._hit(px, py);
      this.press = { px, py, index, moved: false, view: { ...this.view } };
      c.setPointerCapture(e.pointerId);
      if (index >= 0) this.handlers.onSelect(index);
    });
    c.addEventListener("pointermove", (e) => {
      const [px, py] = this._local(e);
      this.handlers.onPointer(...this.toWorld(px, py));
      const p = this.press;
      if (!p) {
        c.classList.toggle("over-point", this._hit(px, py) >= 0);
        return;
      }
      if (!p.moved && Math.hypot(px - p.px, py - p.py) < CLICK_SLOP) return;
      p.moved = true;
      c.classList.add("dragging");
      if (p.index >= 0) {
        const [x, y] = this._place(px, py, e);
        this.handlers.onMove(p.index, x, y, false);
      } else {
        // pan: keep the world point under the press under the pointer
        this.view.cx = p.view.cx - (px - p.px) / this.view.scale;
        this.view.cy = p.view.cy + (py - p.py) / this.view.scale;
        this.draw();
      }
    });
    const release = (e) => {
      const p = this.press;
      if (!p) return;
      this.press = null;
      c.classList.remove("dragging");
      if (e.type === "pointercancel") return;
      const [px, py] = this._local(e);
      if (p.index >= 0 && p.moved) {
        const [x, y] = this._place(px, py, e);
        this.handlers.onMove(p.index, x, y, true);
      } else if (p.index < 0 && !p.moved) {
        const [x, y] = this._place(px, py, e);
        this.handlers.onAdd(x, y);
      }
    };
    c.addEventListener("pointerup", release);
    c.addEventListener("pointercancel", release);
    c.addEventListener("pointerleave", () => {
      if (!this.press) this.handlers.onPointer(null, null);
    });
    c.addEventListener("contextmenu", (e) => {
      e.preventDefault();
      const [px, py] = this._local(e);
      const index = this._hit(px, py);
      if (index >= 0) this.handlers.onDelete(index);
    });
    c.addEventListener(
      "wheel",
      (e) => {
        e.preventDefault();
        const [px, py] = this._local(e);
        const [wx, wy] = this.toWorld(px, py);
        const factor = Math.exp(-e.deltaY * (e.deltaMode === 1 ? 0.05 : 0.0015));
        this.view.scale = Math.min(5000, Math.max(0.5, this.view.scale * factor));
        // keep the world point under the pointer where it is
        this.view.cx = wx - (px - this.width / 2) / this.view.scale;
        this.view.cy = wy + (py - this.height / 2) / this.view.scale;
        this.draw();
      },
      { passive: false },
    );
  }

  _resize() {
    const dpr = window.devicePixelRatio || 1;
    const w = this.canvas.clientWidth;
    const h = this.canvas.clientHeight;
    if (w === 0 || h === 0) return;
    const first = this.width === 0;
    this.width = w;
    this.height = h;
    this.canvas.width = Math.round(w * dpr);
    this.canvas.height = Math.round(h * dpr);
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    if (first) this.fit();
    else this.draw();
  }

  // ---- drawing ----------------------------------------------------------------------

  draw() {
    if (this.width === 0) return;
    const ctx = this.ctx;
    ctx.clearRect(0, 0, this.width, this.height);
    ctx.fillStyle = "#fbfcfd";
    ctx.fillRect(0, 0, this.width, this.height);
    this._drawGrid();
    const res = this.result;
    const planned = res?.request;
    // the corridor of the plan shown, or of the waypoints being edited
    let lanes = 0;
    if (planned && !res.stale && planned.corridor) {
      lanes = this._drawCorridor(planned.waypoints, planned.corridor);
    } else if (this.corridor) {
      lanes = this._drawCorridor(this.waypoints, this.corridor);
    }
    this._drawLegs();
    const previous = res?.response ? this.previous : null;
    if (previous) this._drawPrevious(previous.response.trajectory);
    if (res?.response) {
      ctx.save();
      if (res.stale) ctx.globalAlpha = 0.35;
      this._drawPath(res.response.trajectory, planned);
      this._drawChevrons(res.response.trajectory);
      this._drawArrivalTimes(planned.waypoints, res.response.waypoint_times);
      ctx.restore();
    }
    this._drawWaypoints();
    if (previous) this._drawReplanPoint(previous.at);
    const markerTime = this.markerTime ?? this.pinTime;
    if (res?.response && markerTime !== null) this._drawMarker(res.response.trajectory, markerTime);
    this.canvas.dataset.plans = String((res?.response ? 1 : 0) + (previous ? 1 : 0));
    this.canvas.dataset.lanes = String(lanes);
  }

  _drawGrid() {
    const ctx = this.ctx;
    const step = NICE_STEPS.find((s) => s * this.view.scale >= 45) ?? 1000;
    const [x0, y1] = this.toWorld(0, 0);
    const [x1, y0] = this.toWorld(this.width, this.height);
    ctx.lineWidth = 1;
    ctx.font = "11px system-ui, sans-serif";
    ctx.fillStyle = "#667085";
    const digits = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
    // vertical lines (x = const) with labels along the bottom
    for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
      const [sx] = this.toScreen(x, 0);
      ctx.strokeStyle = Math.abs(x) < step / 2 ? "#98a2b3" : "#e4e7ec";
      ctx.beginPath();
      ctx.moveTo(Math.round(sx) + 0.5, 0);
      ctx.lineTo(Math.round(sx) + 0.5, this.height);
      ctx.stroke();
      ctx.textAlign = "center";
      if (sx > 24) ctx.fillText(x.toFixed(digits), sx, this.height - 4);
    }
    // horizontal lines (y = const) with labels along the left edge
    for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) {
      const [, sy] = this.toScreen(0, y);
      ctx.strokeStyle = Math.abs(y) < step / 2 ? "#98a2b3" : "#e4e7ec";
      ctx.beginPath();
      ctx.moveTo(0, Math.round(sy) + 0.5);
      ctx.lineTo(this.width, Math.round(sy) + 0.5);
      ctx.stroke();
      ctx.textAlign = "left";
      if (sy < this.height - 18) ctx.fillText(y.toFixed(digits), 4, sy - 3);
    }
    ctx.textAlign = "right";
    ctx.fillText(`x, y [m] · grid ${step} m`, this.width - 8, this.height - 18);
  }

  /**
   * The lane of each leg W_k -> W_k+1 (unit direction e, length L) with its widths [m] to
   * the left (counter-clockwise) and right: the rectangle -right <= e x (P - W_k) <= left,
   * -m <= e . (P - W_k) <= L + m with m = max(left, right), as the planner imposes it.
   * `corridor` is a half-width or a per-segment list (lanesOf). Returns the lanes drawn.
   */
  _drawCorridor(points, corridor) {
    const ctx = this.ctx;
    const lanes = lanesOf(corridor, points.length - 1);
    let drawn = 0;
    ctx.save();
    ctx.fillStyle = "rgba(31, 78, 121, 0.08)";
    ctx.strokeStyle = "rgba(31, 78, 121, 0.35)";
    ctx.setLineDash([4, 3]);
    for (let k = 0; k + 1 < points.length; k++) {
      const lane = lanes[k];
      const a = points[k];
      const b = points[k + 1];
      const len = Math.hypot(b.x - a.x, b.y - a.y);
      if (!lane || len === 0) continue;
      const ex = (b.x - a.x) / len;
      const ey = (b.y - a.y) / len;
      const m = Math.max(lane.left, lane.right);
      const corners = [
        [-m, -lane.right],
        [len + m, -lane.right],
        [len + m, lane.left],
        [-m, lane.left],
      ].map(([s, n]) => this.toScreen(a.x + s * ex - n * ey, a.y + s * ey + n * ex));
      ctx.beginPath();
      corners.forEach(([sx, sy], i) => (i ? ctx.lineTo(sx, sy) : ctx.moveTo(sx, sy)));
      ctx.closePath();
      ctx.fill();
      ctx.stroke();
      drawn++;
    }
    ctx.restore();
    return drawn;
  }

  /** The plan a replan replaced: a thin dashed grey path with a legend "previous plan". */
  _drawPrevious(traj) {
    const ctx = this.ctx;
    ctx.save();
    ctx.globalAlpha = 0.7;
    ctx.strokeStyle = PREVIOUS_COLOR;
    ctx.lineWidth = 2;
    ctx.setLineDash([6, 4]);
    ctx.beginPath();
    for (let i = 0; i < traj.t.length; i++) {
      const [sx, sy] = this.toScreen(traj.x[i], traj.y[i]);
      if (i) ctx.lineTo(sx, sy);
      else ctx.moveTo(sx, sy);
    }
    ctx.stroke();
    ctx.restore();
    // the legend, in the top left corner
    ctx.save();
    ctx.fillStyle = "rgba(255,255,255,0.85)";
    ctx.fillRect(8, 6, 190, 38);
    ctx.font = "11px system-ui, sans-serif";
    ctx.textAlign = "left";
    ctx.textBaseline = "middle";
    ctx.strokeStyle = PREVIOUS_COLOR;
    ctx.lineWidth = 2;
    ctx.setLineDash([6, 4]);
    ctx.beginPath();
    ctx.moveTo(14, 16);
    ctx.lineTo(44, 16);
    ctx.stroke();
    ctx.fillStyle = "#344054";
    ctx.fillText("previous plan", 52, 16);
    ctx.setLineDash([]);
    ctx.strokeStyle = REPLAN_COLOR;
    ctx.beginPath();
    ctx.arc(29, 33, 5, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.fillText("replan point (new plan in colour)", 52, 33);
    ctx.restore();
  }

  /** Where the replan started: a ring with the heading and its time on the old plan. */
  _drawReplanPoint(at) {
    const ctx = this.ctx;
    const [sx, sy] = this.toScreen(at.x, at.y);
    const dx = Math.cos(at.heading);
    const dy = -Math.sin(at.heading);
    ctx.save();
    ctx.strokeStyle = ctx.fillStyle = REPLAN_COLOR;
    ctx.lineWidth = 2.5;
    ctx.beginPath();
    ctx.arc(sx, sy, 8, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.beginPath();
    ctx.moveTo(sx + 8 * dx, sy + 8 * dy);
    ctx.lineTo(sx + 20 * dx, sy + 20 * dy);
    ctx.stroke();
    ctx.font = "600 11px system-ui, sans-serif";
    ctx.textAlign = "left";
    ctx.lineWidth = 3;
    ctx.strokeStyle = "rgba(255,255,255,0.9)";
    const label = `replan at ${fixed(at.t, 2)} s`;
    ctx.strokeText(label, sx + 12, sy + 18);
    ctx.fillText(label, sx + 12, sy + 18);
    ctx.restore();
  }

  /** Straight dashed legs between the waypoints being edited. */
  _drawLegs() {
    const ctx = this.ctx;
    if (this.waypoints.length < 2) return;
    ctx.save();
    ctx.strokeStyle = "#98a2b3";
    ctx.setLineDash([5, 4]);
    ctx.lineWidth = 1;
    ctx.beginPath();
    this.waypoints.forEach((w, i) => {
      const [sx, sy] = this.toScreen(w.x, w.y);
      if (i) ctx.lineTo(sx, sy);
      else ctx.moveTo(sx, sy);
    });
    ctx.stroke();
    ctx.restore();
  }

  /** Speed scale of the path: the speed limit when given, else the largest speed. */
  _speedMax(traj, request) {
    const vmax = maxAbs(traj.v);
    const limit = request?.limits?.speed;
    return Number.isFinite(limit) ? Math.max(limit, vmax) : vmax || 1;
  }

  _drawPath(traj, request) {
    const ctx = this.ctx;
    const vmax = this._speedMax(traj, request);
    ctx.save();
    ctx.lineWidth = 3.5;
    ctx.lineCap = "round";
    let prev = this.toScreen(traj.x[0], traj.y[0]);
    for (let i = 1; i < traj.t.length; i++) {
      const cur = this.toScreen(traj.x[i], traj.y[i]);
      ctx.strokeStyle = speedColor((traj.v[i - 1] + traj.v[i]) / 2, vmax);
      ctx.beginPath();
      ctx.moveTo(prev[0], prev[1]);
      ctx.lineTo(cur[0], cur[1]);
      ctx.stroke();
      prev = cur;
    }
    ctx.restore();
    this._drawSpeedLegend(vmax);
  }

  /** Colour bar of the speed scale in the top right corner. */
  _drawSpeedLegend(vmax) {
    const ctx = this.ctx;
    const w = 140;
    const x = this.width - w - 14;
    const y = 10;
    ctx.save();
    ctx.fillStyle = "rgba(255,255,255,0.85)";
    ctx.fillRect(x - 6, y - 4, w + 12, 34);
    for (let i = 0; i < w; i++) {
      ctx.fillStyle = speedColor((i / (w - 1)) * vmax, vmax);
      ctx.fillRect(x + i, y, 1, 10);
    }
    ctx.fillStyle = "#344054";
    ctx.font = "11px system-ui, sans-serif";
    ctx.textAlign = "left";
    ctx.fillText("0", x, y + 24);
    ctx.textAlign = "center";
    ctx.fillText("|v| [m/s]", x + w / 2, y + 24);
    ctx.textAlign = "right";
    ctx.fillText(fmt(vmax, 3), x + w, y + 24);
    ctx.restore();
  }

  /** Chevrons pointing along the heading, about every 45 px of path on screen. */
  _drawChevrons(traj) {
    const ctx = this.ctx;
    ctx.save();
    ctx.strokeStyle = "#1d2330";
    ctx.lineWidth = 1.4;
    let run = 22;
    let prev = this.toScreen(traj.x[0], traj.y[0]);
    for (let i = 1; i < traj.t.length; i++) {
      const cur = this.toScreen(traj.x[i], traj.y[i]);
      run += Math.hypot(cur[0] - prev[0], cur[1] - prev[1]);
      prev = cur;
      if (run < 45) continue;
      run = 0;
      // screen y points down: the heading angle flips sign
      const h = traj.heading[i];
      const dx = Math.cos(h);
      const dy = -Math.sin(h);
      const s = 5;
      ctx.beginPath();
      ctx.moveTo(cur[0] - s * dx + s * 0.8 * dy, cur[1] - s * dy - s * 0.8 * dx);
      ctx.lineTo(cur[0] + s * dx * 0.6, cur[1] + s * dy * 0.6);
      ctx.lineTo(cur[0] - s * dx - s * 0.8 * dy, cur[1] - s * dy + s * 0.8 * dx);
      ctx.stroke();
    }
    ctx.restore();
  }

  /** "t = 3.08 s" beside each waypoint of the plan shown. */
  _drawArrivalTimes(points, times) {
    const ctx = this.ctx;
    ctx.save();
    ctx.font = "600 11px system-ui, sans-serif";
    ctx.textAlign = "left";
    ctx.lineWidth = 3;
    ctx.strokeStyle = "rgba(255,255,255,0.9)";
    ctx.fillStyle = "#1f4e79";
    // a closed route repeats its first point: write its two times on one label
    const labels = new Map();
    points.forEach((w, i) => {
      const key = `${w.x},${w.y}`;
      const text = `${fixed(times[i], 2)} s`;
      const entry = labels.get(key);
      if (entry) entry.texts.push(text);
      else labels.set(key, { w, texts: [text] });
    });
    for (const { w, texts } of labels.values()) {
      const [sx, sy] = this.toScreen(w.x, w.y);
      const label = `t = ${texts.join(" · ")}`;
      // to the right of the waypoint, or to its left near the right edge
      const right = sx + 10 + ctx.measureText(label).width < this.width - 4;
      ctx.textAlign = right ? "left" : "right";
      ctx.strokeText(label, right ? sx + 10 : sx - 10, sy - 10);
      ctx.fillText(label, right ? sx + 10 : sx - 10, sy - 10);
    }
    ctx.restore();
  }

  _drawWaypoints() {
    const ctx = this.ctx;
    ctx.save();
    ctx.font = "600 10px system-ui, sans-serif";
    ctx.textAlign = "center";
    ctx.textBaseline = "middle";
    this.waypoints.forEach((w, i) => {
      const [sx, sy] = this.toScreen(w.x, w.y);
      const bad = this.badPoints.has(i);
      if (w.heading !== null && w.heading !== undefined) {
        // the required heading as an arrow
        const dx = Math.cos(w.heading);
        const dy = -Math.sin(w.heading);
        ctx.strokeStyle = ctx.fillStyle = bad ? "#b42318" : "#c2410c";
        ctx.lineWidth = 2;
        ctx.beginPath();
        ctx.moveTo(sx, sy);
        ctx.lineTo(sx + 26 * dx, sy + 26 * dy);
        ctx.stroke();
        ctx.beginPath();
        ctx.moveTo(sx + 30 * dx, sy + 30 * dy);
        ctx.lineTo(sx + 22 * dx - 4 * dy, sy + 22 * dy + 4 * dx);
        ctx.lineTo(sx + 22 * dx + 4 * dy, sy + 22 * dy - 4 * dx);
        ctx.closePath();
        ctx.fill();
      }
      if (i === this.selected) {
        ctx.strokeStyle = "#f79009";
        ctx.lineWidth = 3;
        ctx.beginPath();
        ctx.arc(sx, sy, 11, 0, 2 * Math.PI);
        ctx.stroke();
      }
      // a waypoint on top of earlier ones (a closed route) carries all their numbers
      const same = [];
      this.waypoints.forEach((o, k) => k <= i && o.x === w.x && o.y === w.y && same.push(k));
      const label = same.join(",");
      const half = Math.max(7.5, ctx.measureText(label).width / 2 + 4);
      ctx.fillStyle = bad ? "#b42318" : same[0] === 0 ? "#067647" : "#1f4e79";
      ctx.strokeStyle = "#fff";
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      if (w.stop) ctx.rect(sx - half, sy - 7, 2 * half, 14);
      else ctx.roundRect(sx - half, sy - 7.5, 2 * half, 15, 7.5);
      ctx.fill();
      ctx.stroke();
      ctx.fillStyle = "#fff";
      ctx.fillText(label, sx, sy + 0.5);
    });
    ctx.restore();
  }

  /** The robot at time `t` [s]: wheel track to scale and its heading. */
  _drawMarker(traj, t) {
    const x = interp(traj.t, traj.x, t);
    const y = interp(traj.t, traj.y, t);
    const h = interp(traj.t, traj.heading, t);
    if (!Number.isFinite(x)) return;
    const ctx = this.ctx;
    const [sx, sy] = this.toScreen(x, y);
    const r = Math.max(6, this.halfTrack * this.view.scale);
    const dx = Math.cos(h);
    const dy = -Math.sin(h);
    ctx.save();
    ctx.strokeStyle = "#d92d20";
    ctx.fillStyle = "rgba(217, 45, 32, 0.15)";
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.arc(sx, sy, r, 0, 2 * Math.PI);
    ctx.fill();
    ctx.stroke();
    ctx.beginPath();
    ctx.moveTo(sx, sy);
    ctx.lineTo(sx + r * 1.4 * dx, sy + r * 1.4 * dy);
    ctx.stroke();
    ctx.font = "600 11px system-ui, sans-serif";
    ctx.fillStyle = "#d92d20";
    ctx.textAlign = "left";
    ctx.fillText(`${fixed(t, 2)} s`, sx + r + 4, sy + r + 10);
    ctx.restore();
  }
}

/**
 * The lane of each of `segments` segments of a corridor (a half-width [m] about every
 * segment, or a list with one entry per segment: a half-width, {left, right} [m] or null):
 * {left, right} [m], or null where the segment has no lane (or the list no entry).
 */
export function lanesOf(corridor, segments) {
  const lane = (entry) => {
    if (typeof entry === "number" && entry > 0) return { left: entry, right: entry };
    if (entry && typeof entry === "object" && entry.left > 0 && entry.right > 0) {
      return { left: entry.left, right: entry.right };
    }
    return null;
  };
  const out = [];
  for (let k = 0; k < Math.max(0, segments); k++) {
    out.push(lane(Array.isArray(corridor) ? corridor[k] : corridor));
  }
  return out;
}

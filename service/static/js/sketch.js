// A 2D sketch in an SVG: a grid in sketch units, editable points, and paths drawn from API results.
// Sketch coordinates: x in [0, 10], y in [0, 6.25], y up. SVG user units: 100 per sketch unit, y down.

import { hide, parsePoints, showMessage } from "./api.js";

const NS = "http://www.w3.org/2000/svg";
export const WORLD = { width: 10, height: 6.25 };
const SCALE = 100;
const VIEW_HEIGHT = WORLD.height * SCALE;
const POINT_RADIUS_PX = 7;
const COARSE_RADIUS_PX = 10;
const NUDGE = 0.05;

function el(name, attributes = {}, parent = null) {
  const node = document.createElementNS(NS, name);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
  if (parent) parent.appendChild(node);
  return node;
}

export function toUser([x, y]) {
  return [x * SCALE, VIEW_HEIGHT - y * SCALE];
}

export function pathData(points) {
  if (!points || points.length === 0) return "";
  let d = "";
  for (let i = 0; i < points.length; i++) {
    const [ux, uy] = toUser(points[i]);
    d += `${i ? " L" : "M"}${ux.toFixed(3)} ${uy.toFixed(3)}`;
  }
  return d;
}

export class Sketch {
  // options: prefix (data-testid prefix of the points), onAdd(xy), onMove(i, xy), onMoveEnd(i), onRemove(i), onSelect(i)
  constructor(svg, options) {
    this.svg = svg;
    this.options = options;
    this.points = [];
    this.circles = [];
    this.paths = new Map();
    this.markerLayers = new Map();
    this.drag = null;
    this.selected = -1;
    this.drawGrid();
    this.overlay = el("g", { class: "overlay" }, svg);
    this.markers = el("g", { class: "markers" }, svg);
    this.pointLayer = el("g", { class: "points" }, svg);
    this.hint = el("text", { class: "hint", x: 500, y: 312, "text-anchor": "middle" }, svg);
    this.listen();
    const resize = new ResizeObserver(() => this.updateRadii());
    resize.observe(svg);
  }

  drawGrid() {
    const grid = el("g", { class: "grid", "aria-hidden": "true" }, this.svg);
    for (let x = 0; x <= WORLD.width; x += 0.5) {
      const major = Number.isInteger(x);
      el("line", { x1: x * SCALE, y1: 0, x2: x * SCALE, y2: VIEW_HEIGHT, class: major ? "major" : "" }, grid);
      if (major && x > 0 && x < WORLD.width) el("text", { x: x * SCALE + 4, y: VIEW_HEIGHT - 6 }, grid).textContent = String(x);
    }
    for (let y = 0; y <= WORLD.height; y += 0.5) {
      const major = Number.isInteger(y);
      const uy = VIEW_HEIGHT - y * SCALE;
      el("line", { x1: 0, y1: uy, x2: WORLD.width * SCALE, y2: uy, class: major ? "major" : "" }, grid);
      if (major && y > 0) el("text", { x: 4, y: uy - 4 }, grid).textContent = String(y);
    }
  }

  // Pixels per user unit on screen right now.
  pixelScale() {
    const ctm = this.svg.getScreenCTM();
    return ctm ? Math.hypot(ctm.a, ctm.b) || 1 : 1;
  }

  radius() {
    const coarse = window.matchMedia && window.matchMedia("(pointer: coarse)").matches;
    return (coarse ? COARSE_RADIUS_PX : POINT_RADIUS_PX) / this.pixelScale();
  }

  updateRadii() {
    const r = this.radius().toFixed(3);
    for (const c of this.circles) c.setAttribute("r", r);
    for (const layer of this.markerLayers.values()) for (const c of layer.children) c.setAttribute("r", (0.8 * r).toFixed(3));
  }

  clientToWorld(clientX, clientY) {
    const ctm = this.svg.getScreenCTM();
    const p = new DOMPoint(clientX, clientY).matrixTransform(ctm.inverse());
    return [p.x / SCALE, (VIEW_HEIGHT - p.y) / SCALE];
  }

  listen() {
    const svg = this.svg;
    svg.addEventListener("pointerdown", (event) => {
      if (event.button !== 0) return;
      const index = this.indexOf(event.target);
      event.preventDefault();
      if (index >= 0) {
        // Keep the grab offset, so the point moves with the pointer instead of jumping under it.
        const [px, py] = this.clientToWorld(event.clientX, event.clientY);
        const [x, y] = this.points[index];
        this.drag = { index, pointer: event.pointerId, moved: false, offset: [px - x, py - y] };
        svg.setPointerCapture(event.pointerId);
        this.select(index);
        this.circles[index].focus({ preventScroll: true });
      } else if (this.options.onAdd) {
        this.options.onAdd(this.clientToWorld(event.clientX, event.clientY));
      }
    });
    svg.addEventListener("pointermove", (event) => {
      if (!this.drag || event.pointerId !== this.drag.pointer) return;
      this.drag.moved = true;
      const [px, py] = this.clientToWorld(event.clientX, event.clientY);
      const [ox, oy] = this.drag.offset;
      this.options.onMove?.(this.drag.index, [px - ox, py - oy]);
    });
    const end = (event) => {
      if (!this.drag || event.pointerId !== this.drag.pointer) return;
      const { index, moved } = this.drag;
      this.drag = null;
      if (svg.hasPointerCapture(event.pointerId)) svg.releasePointerCapture(event.pointerId);
      if (moved) this.options.onMoveEnd?.(index);
    };
    svg.addEventListener("pointerup", end);
    svg.addEventListener("pointercancel", end);
    svg.addEventListener("contextmenu", (event) => {
      event.preventDefault();
      const index = this.indexOf(event.target);
      if (index >= 0) this.options.onRemove?.(index);
    });
    svg.addEventListener("keydown", (event) => {
      const index = this.indexOf(event.target);
      if (index < 0) return;
      const step = event.shiftKey ? 10 * NUDGE : NUDGE;
      const moves = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
      if (moves[event.key]) {
        event.preventDefault();
        const [x, y] = this.points[index];
        this.options.onMove?.(index, [x + moves[event.key][0], y + moves[event.key][1]]);
        this.options.onMoveEnd?.(index);
      } else if (event.key === "Delete" || event.key === "Backspace") {
        event.preventDefault();
        this.options.onRemove?.(index);
        const next = Math.min(index, this.circles.length - 1);
        if (next >= 0) this.circles[next].focus();
      }
    });
    svg.addEventListener("focusin", (event) => {
      const index = this.indexOf(event.target);
      if (index >= 0) this.select(index);
    });
  }

  indexOf(target) {
    return target && target.dataset && target.dataset.index !== undefined && target.classList.contains("editable")
      ? Number(target.dataset.index)
      : -1;
  }

  select(index) {
    this.selected = index;
    this.circles.forEach((c, i) => c.classList.toggle("selected", i === index));
    this.options.onSelect?.(index);
  }

  // The editable points, updated in place (so focus and a drag in progress survive a redraw).
  setPoints(points, { classes = [] } = {}) {
    this.points = points.map((p) => [p[0], p[1]]);
    const r = this.radius().toFixed(3);
    while (this.circles.length > points.length) this.circles.pop().remove();
    while (this.circles.length < points.length) {
      const i = this.circles.length;
      const c = el("circle", {
        class: "point editable",
        tabindex: "0",
        "data-index": String(i),
        "data-testid": `${this.options.prefix}-${i}`,
        r,
      }, this.pointLayer);
      this.circles.push(c);
    }
    points.forEach((p, i) => {
      const [ux, uy] = toUser(p);
      const c = this.circles[i];
      c.setAttribute("cx", ux.toFixed(3));
      c.setAttribute("cy", uy.toFixed(3));
      c.setAttribute("class", ["point", "editable", ...(this.options.pointClasses || []), ...(classes[i] || [])].join(" ")
        + (i === this.selected ? " selected" : ""));
      c.setAttribute("aria-label", `${this.options.label || "point"} ${i}: x ${p[0].toFixed(3)}, y ${p[1].toFixed(3)}`);
    });
    if (this.selected >= points.length) this.selected = -1;
  }

  // A drawn path (curve, polygon): created on first use, identified by its data-testid.
  setPath(testid, points, className) {
    let path = this.paths.get(testid);
    if (!path) {
      path = el("path", { "data-testid": testid, class: className, fill: "none" }, this.overlay);
      this.paths.set(testid, path);
    }
    const d = pathData(points);
    if (d) path.setAttribute("d", d);
    else path.removeAttribute("d");
    path.setAttribute("class", className);
    return path;
  }

  // Several separate segments in one path element (e.g. error deviations).
  setSegments(testid, segments, className) {
    let path = this.paths.get(testid);
    if (!path) {
      path = el("path", { "data-testid": testid, class: className, fill: "none" }, this.overlay);
      this.paths.set(testid, path);
    }
    const d = segments.map((s) => pathData(s)).join(" ");
    if (d) path.setAttribute("d", d);
    else path.removeAttribute("d");
    return path;
  }

  // Non-editable markers (control points of a fitted curve), each with data-testid `${prefix}-${i}`.
  setMarkers(name, points, prefix, className) {
    let layer = this.markerLayers.get(name);
    if (!layer) {
      layer = el("g", { class: `markers-${name}` }, this.markers);
      this.markerLayers.set(name, layer);
    }
    const r = (0.8 * this.radius()).toFixed(3);
    while (layer.children.length > points.length) layer.lastChild.remove();
    while (layer.children.length < points.length) {
      const i = layer.children.length;
      el("circle", { class: className, "data-testid": `${prefix}-${i}`, r }, layer);
    }
    points.forEach((p, i) => {
      const [ux, uy] = toUser(p);
      const c = layer.children[i];
      c.setAttribute("cx", ux.toFixed(3));
      c.setAttribute("cy", uy.toFixed(3));
      c.setAttribute("class", className);
    });
  }

  setHint(text) {
    this.hint.textContent = text || "";
  }
}

// A sketch of data points kept in `state.points` (the caller may replace the array); `changed()` after every edit.
export function dataPointSketch(element, prefix, state, changed) {
  return new Sketch(element, {
    prefix,
    label: "data point",
    pointClasses: ["data"],
    onAdd: (xy) => {
      state.points.push(xy);
      changed();
    },
    onMove: (i, xy) => {
      state.points[i] = xy;
      changed();
    },
    onRemove: (i) => {
      state.points.splice(i, 1);
      changed();
    },
  });
}

// The pasted-points field `${tab}-points-text`: its apply button `${tab}-points-apply` replaces `state.points`
// (then `changed()`), or shows the parse error in `${tab}-text-error`. Returns the text field.
export function pastedPoints(tab, state, changed) {
  const text = document.getElementById(`${tab}-points-text`);
  document.getElementById(`${tab}-points-apply`).addEventListener("click", () => {
    hide(`${tab}-text-error`);
    try {
      state.points = parsePoints(text.value);
      text.removeAttribute("aria-invalid");
      changed();
    } catch (exc) {
      text.setAttribute("aria-invalid", "true");
      showMessage(`${tab}-text-error`, exc.message);
    }
  });
  return text;
}

// Evenly spaced parameters over [a, b] merged with `extra` ones (sorted, without duplicates).
export function sampleParameters(a, b, count, extra = []) {
  const values = [];
  for (let i = 0; i < count; i++) values.push(i === count - 1 ? b : a + ((b - a) * i) / (count - 1));
  for (const t of extra) if (t >= a && t <= b) values.push(t);
  values.sort((u, v) => u - v);
  return values.filter((t, i) => i === 0 || t !== values[i - 1]);
}

export function domainOf(curve) {
  const n = curve.control_points.length - 1;
  return [curve.knots[curve.degree], curve.knots[n + 1]];
}

export function degreeOptions(select, max, selected) {
  select.textContent = "";
  for (let p = 1; p <= max; p++) {
    const option = document.createElement("option");
    option.value = String(p);
    option.textContent = String(p);
    if (p === selected) option.selected = true;
    select.appendChild(option);
  }
}

// Tab "NURBS": control points, degree, knot vector, weights; the curve, its basis functions, knot insertion.
// Knot vectors, curve points and basis values all come from the API.

import { ApiError, Coalescer, ErrorBoard, fmt, hide, post, showMessage } from "./api.js";
import { drawBasis } from "./basis.js";
import { Sketch, degreeOptions } from "./sketch.js";
import { setCurve } from "./store.js";

const CURVE_SAMPLES = 400;
const BASIS_SAMPLES = 300;
const EXAMPLE = {
  degree: 3,
  points: [[2.0, 0.6], [4.2, 1.2], [1.6, 2.6], [3.8, 3.6], [2.4, 4.8], [3.2, 5.8]],
};

const $ = (id) => document.getElementById(id);

export function setupNurbs() {
  const state = {
    points: EXAMPLE.points.map((p) => [...p]),
    weights: EXAMPLE.points.map(() => 1),
    degree: EXAMPLE.degree,
    mode: "open_uniform",
    previous: null, // control polygon before the last knot insertion
    inserted: new Set(), // indices of the control points a knot insertion created
    curve: null,
    domain: null,
  };
  const degreeSelect = $("nurbs-degree");
  const knotsInput = $("nurbs-knots");
  const errors = new ErrorBoard(
    [
      [/^(curve\.)?knots/, "nurbs-knots-error", "nurbs-knots"],
      [/^(curve\.)?degree/, "nurbs-degree-error", "nurbs-degree"],
      [/^curve\.weights\[(\d+)\]/, "nurbs-weights-error", (f, m) => `nurbs-weight-${m[1]}`],
      [/^curve\.weights/, "nurbs-weights-error", null],
      [/^(curve\.control_points|n_control)/, "nurbs-sketch-error", null],
      [/^t$/, "nurbs-insert-error", "nurbs-insert-t"],
      [/^times$/, "nurbs-insert-error", "nurbs-insert-times"],
    ],
    "nurbs-error",
  );

  const sketch = new Sketch($("nurbs-sketch"), {
    prefix: "nurbs-control-point",
    label: "control point",
    onAdd: (xy) => {
      state.points.push(xy);
      state.weights.push(1);
      edited();
    },
    onMove: (i, xy) => {
      state.points[i] = xy;
      edited(false);
    },
    onRemove: (i) => {
      state.points.splice(i, 1);
      state.weights.splice(i, 1);
      edited();
    },
    onSelect: (i) => selectPoint(i),
  });
  let basisPaths = [];
  let rationalPaths = [];

  degreeOptions(degreeSelect, 9, state.degree);
  degreeSelect.addEventListener("change", () => {
    state.degree = Number(degreeSelect.value);
    edited();
  });
  for (const radio of document.querySelectorAll('input[name="nurbs-knot-mode"]')) {
    radio.addEventListener("change", () => {
      state.mode = radio.value;
      knotsInput.readOnly = state.mode !== "custom";
      edited();
    });
  }
  let typing = null;
  knotsInput.addEventListener("input", () => {
    clearTimeout(typing);
    typing = setTimeout(() => updater.run(), 150);
  });

  $("nurbs-add-point").addEventListener("click", () => {
    const last = state.points[state.points.length - 1] || [4.5, 2.5];
    state.points.push([Math.min(last[0] + 0.8, 9.5), Math.min(last[1] + 0.4, 6)]);
    state.weights.push(1);
    edited();
  });
  $("nurbs-example").addEventListener("click", () => {
    state.points = EXAMPLE.points.map((p) => [...p]);
    state.weights = EXAMPLE.points.map(() => 1);
    state.degree = EXAMPLE.degree;
    degreeSelect.value = String(state.degree);
    setMode("open_uniform");
    edited();
  });
  $("nurbs-clear").addEventListener("click", () => {
    state.points = [];
    state.weights = [];
    edited();
  });

  function setMode(mode) {
    state.mode = mode;
    for (const radio of document.querySelectorAll('input[name="nurbs-knot-mode"]')) radio.checked = radio.value === mode;
    knotsInput.readOnly = mode !== "custom";
  }

  // -- the table of control points and weights -------------------------------
  const body = $("nurbs-points-body");
  function renderTable() {
    const active = document.activeElement;
    const focusedId = active && body.contains(active) ? active.id : null;
    if (body.children.length !== state.points.length) {
      body.textContent = "";
      state.points.forEach((_, i) => {
        const row = document.createElement("tr");
        row.dataset.index = String(i);
        row.innerHTML = `<td>${i}</td>`
          + `<td><input type="number" step="0.1" id="nurbs-x-${i}" data-testid="nurbs-x-${i}" aria-label="x of point ${i}"></td>`
          + `<td><input type="number" step="0.1" id="nurbs-y-${i}" data-testid="nurbs-y-${i}" aria-label="y of point ${i}"></td>`
          + `<td><input type="number" step="0.1" min="0" id="nurbs-weight-${i}" data-testid="nurbs-weight-${i}" aria-label="weight of point ${i}" aria-describedby="nurbs-weights-error"></td>`
          + `<td><button type="button" class="action secondary" data-testid="nurbs-delete-${i}" aria-label="remove point ${i}">×</button></td>`;
        body.appendChild(row);
        const [xInput, yInput, wInput] = row.querySelectorAll("input");
        const coordinate = (input, axis) => input.addEventListener("input", () => {
          const value = input.valueAsNumber;
          if (Number.isFinite(value)) {
            input.removeAttribute("aria-invalid");
            state.points[i][axis] = value;
            edited(false);
          } else {
            input.setAttribute("aria-invalid", "true");
          }
        });
        coordinate(xInput, 0);
        coordinate(yInput, 1);
        wInput.addEventListener("input", () => {
          // Sent as typed (an empty field goes as null): the API says what is wrong with it.
          state.weights[i] = wInput.value.trim() === "" ? null : wInput.valueAsNumber;
          if (Number(slider.dataset.index) === i) selectPoint(i);
          edited(false);
        });
        wInput.addEventListener("focus", () => selectPoint(i));
        row.querySelector("button").addEventListener("click", () => {
          state.points.splice(i, 1);
          state.weights.splice(i, 1);
          edited();
        });
      });
    }
    state.points.forEach((p, i) => {
      const row = body.children[i];
      const [xInput, yInput, wInput] = row.querySelectorAll("input");
      if (xInput.id !== focusedId) xInput.value = fmt(p[0], 5);
      if (yInput.id !== focusedId) yInput.value = fmt(p[1], 5);
      if (wInput.id !== focusedId) wInput.value = state.weights[i] === null ? "" : fmt(state.weights[i], 5);
      row.classList.toggle("selected", i === sketch.selected);
    });
  }

  const slider = $("nurbs-weight-slider");
  function selectPoint(i) {
    const field = $("nurbs-weight-slider-field");
    field.hidden = i < 0 || i >= state.points.length;
    if (field.hidden) return;
    slider.dataset.index = String(i);
    const w = state.weights[i];
    slider.value = String(Number.isFinite(w) && w > 0 ? Math.log2(w) : 0);
    $("nurbs-weight-slider-value").textContent = `w${i} = ${fmt(w ?? NaN, 4)}`;
    for (const row of body.children) row.classList.toggle("selected", Number(row.dataset.index) === i);
    highlight(i);
  }
  slider.addEventListener("input", () => {
    const i = Number(slider.dataset.index);
    if (!(i >= 0 && i < state.weights.length)) return;
    state.weights[i] = Math.round(2 ** Number(slider.value) * 1000) / 1000;
    $("nurbs-weight-slider-value").textContent = `w${i} = ${fmt(state.weights[i], 4)}`;
    edited(false);
  });

  function highlight(i) {
    basisPaths.forEach((p, j) => p.classList.toggle("highlight", j === i));
    rationalPaths.forEach((p, j) => p.classList.toggle("highlight", j === i));
  }

  // -- knot insertion ---------------------------------------------------------
  $("nurbs-insert-knot").addEventListener("click", insertKnot);
  async function insertKnot() {
    hide("nurbs-insert-error");
    const result = $("nurbs-insert-result");
    result.textContent = "";
    if (!state.curve) {
      showMessage("nurbs-insert-error", "There is no curve yet: add control points first.");
      return;
    }
    const tInput = $("nurbs-insert-t");
    const timesInput = $("nurbs-insert-times");
    const t = tInput.value.trim() === "" ? null : tInput.valueAsNumber;
    const times = timesInput.value.trim() === "" ? null : timesInput.valueAsNumber;
    try {
      const response = await post("/v1/curves/insert-knot", { curve: state.curve, t, times });
      const curve = response.curve;
      const old = state.points.map((p) => [...p]);
      state.previous = old;
      state.inserted = new Set();
      curve.control_points.forEach((p, i) => {
        const kept = old.some((q) => Math.abs(q[0] - p[0]) <= 1e-9 * (1 + Math.abs(q[0])) && Math.abs(q[1] - p[1]) <= 1e-9 * (1 + Math.abs(q[1])));
        if (!kept) state.inserted.add(i);
      });
      state.points = curve.control_points.map((p) => [p[0], p[1]]);
      state.weights = curve.weights ? [...curve.weights] : curve.control_points.map(() => 1);
      setMode("custom");
      knotsInput.value = curve.knots.map((k) => fmt(k, 12)).join(" ");
      result.textContent = `Inserted t = ${fmt(t)} ${times} time${times > 1 ? "s" : ""}: ${old.length} → ${state.points.length} control points; `
        + `the new ones are drawn in gold, the old polygon dashed.`;
      edited(true, true);
    } catch (exc) {
      if (exc instanceof ApiError) errors.show(exc);
      else throw exc;
    }
  }

  // -- plots ------------------------------------------------------------------
  for (const button of document.querySelectorAll("[data-plot]")) {
    button.addEventListener("click", async () => {
      hide("nurbs-plot-error");
      if (!state.curve) {
        showMessage("nurbs-plot-error", "There is no curve yet: add control points first.");
        return;
      }
      const { plot, format } = button.dataset;
      try {
        const blob = await post(`/v1/plots/${plot}`, { curve: state.curve, format, width: 800, height: plot === "curve" ? 600 : 480 }, { as: "blob" });
        const url = URL.createObjectURL(blob);
        const link = document.createElement("a");
        link.href = url;
        link.download = `knotwork-${plot}.${format}`;
        document.body.appendChild(link);
        link.click();
        link.remove();
        setTimeout(() => URL.revokeObjectURL(url), 10_000);
      } catch (exc) {
        if (exc instanceof ApiError) showMessage("nurbs-plot-error", exc.message, exc.field);
        else throw exc;
      }
    });
  }

  // -- redraw -----------------------------------------------------------------
  function clearDrawing() {
    sketch.setPath("nurbs-curve", [], "curve");
    sketch.setPath("nurbs-control-polygon", [], "polygon");
    $("nurbs-basis").textContent = "";
    $("nurbs-rational").textContent = "";
    $("nurbs-rational-card").hidden = true;
    basisPaths = [];
    rationalPaths = [];
    state.curve = null;
    $("nurbs-domain").textContent = "";
  }

  function parseKnots(text) {
    const tokens = text.split(/[\s,;]+/).filter(Boolean);
    const knots = [];
    tokens.forEach((token, i) => {
      const value = Number(token);
      if (!Number.isFinite(value)) throw new ApiError(0, "parse", `knots[${i}]: "${token}" is not a number`, `knots[${i}]`);
      knots.push(value);
    });
    return knots;
  }

  async function update() {
    errors.clear();
    const n = state.points.length;
    sketch.setPoints(state.points, { classes: state.points.map((_, i) => (state.inserted.has(i) ? ["inserted"] : [])) });
    sketch.setPath("nurbs-previous-polygon", state.previous || [], "polygon previous");
    renderTable();
    const p = state.degree;
    if (n < p + 1) {
      clearDrawing();
      setCurve("nurbs", null);
      const text = n === 0
        ? "Click in the sketch to add control points."
        : `A degree ${p} curve needs at least ${p + 1} control points: add ${p + 1 - n} more (or lower the degree).`;
      sketch.setHint(n === 0 ? "Click to add control points" : "");
      $("nurbs-sketch-hint").textContent = text;
      return;
    }
    sketch.setHint("");
    $("nurbs-sketch-hint").textContent = `${n} control points, degree ${p}, ${n + p + 1} knots.`;
    try {
      let knots;
      if (state.mode === "custom") {
        if (!knotsInput.value.trim()) knotsInput.value = (await post("/v1/plots/knots", { degree: p, n_control: n, mode: "open_uniform" })).knots.map((k) => fmt(k, 12)).join(" ");
        knots = parseKnots(knotsInput.value);
      } else {
        knots = (await post("/v1/plots/knots", { degree: p, n_control: n, mode: state.mode })).knots;
        knotsInput.value = knots.map((k) => fmt(k, 12)).join(" ");
      }
      const rational = state.weights.some((w) => w !== 1);
      const curve = {
        type: "bspline_curve",
        degree: p,
        knots,
        control_points: state.points.map((q) => [q[0], q[1]]),
        weights: rational ? [...state.weights] : null,
      };
      const [evaluation, basis] = await Promise.all([
        post("/v1/curves/evaluate", { curve, params: { count: CURVE_SAMPLES } }),
        post("/v1/plots/basis/values", { curve, samples: BASIS_SAMPLES }),
      ]);
      state.curve = curve;
      state.domain = basis.domain;
      sketch.setPath("nurbs-control-polygon", state.points, "polygon");
      sketch.setPath("nurbs-curve", evaluation.points, "curve");
      basisPaths = drawBasis($("nurbs-basis"), basis, basis.basis, "N", "nurbs");
      const card = $("nurbs-rational-card");
      if (basis.rational) {
        card.hidden = false;
        rationalPaths = drawBasis($("nurbs-rational"), basis, basis.rational, "R", "nurbs");
      } else {
        card.hidden = true;
        $("nurbs-rational").textContent = "";
        rationalPaths = [];
      }
      highlight(sketch.selected);
      const [a, b] = basis.domain;
      $("nurbs-domain").textContent = `Domain [${fmt(a)}, ${fmt(b)}]: insert t strictly inside it.`;
      const tInput = $("nurbs-insert-t");
      const t = tInput.valueAsNumber;
      if (!(t > a && t < b)) tInput.value = fmt((a + b) / 2);
      setCurve("nurbs", curve);
    } catch (exc) {
      if (!(exc instanceof ApiError)) throw exc;
      clearDrawing();
      sketch.setPath("nurbs-control-polygon", state.points, "polygon");
      setCurve("nurbs", null);
      errors.show(exc);
    }
  }
  const updater = new Coalescer(update, $("panel-nurbs"));

  // structural: the set of points changed (forget the knot-insertion highlight)
  function edited(structural = true, keepInsertion = false) {
    if (structural && !keepInsertion) {
      state.previous = null;
      state.inserted = new Set();
      $("nurbs-insert-result").textContent = "";
    }
    updater.run();
  }

  updater.run();
  return { state, run: () => updater.run() };
}

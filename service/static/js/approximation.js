// Tab "Approximation": data points (clicked or pasted), degree, number of control points; the least-squares curve
// (POST /v1/curves/approximate) with its control points and the max and mean error the API reports.

import { ApiError, Coalescer, ErrorBoard, fmt, formatPoints, post } from "./api.js";
import { dataPointSketch, degreeOptions, domainOf, pastedPoints, sampleParameters } from "./sketch.js";
import { setCurve } from "./store.js";

const CURVE_SAMPLES = 400;
const $ = (id) => document.getElementById(id);

// A noisy wave to try the fit on (data, not geometry: the fit itself is the API's).
function exampleData() {
  const points = [];
  let seed = 7;
  const random = () => {
    seed = (seed * 16807) % 2147483647;
    return seed / 2147483647 - 0.5;
  };
  for (let i = 0; i < 24; i++) {
    const x = 0.6 + (8.8 * i) / 23;
    points.push([x, 3.1 + 1.7 * Math.sin(x * 0.9) + 0.35 * random()]);
  }
  return points;
}

export function setupApproximation() {
  const state = { points: [], degree: 3, nControl: 5, parametrization: "chord" };
  const nInput = $("approx-n-control");
  const errors = new ErrorBoard(
    [
      [/^points/, "approx-points-error", null],
      [/^degree/, "approx-degree-error", "approx-degree"],
      [/^n_control/, "approx-n-control-error", "approx-n-control"],
      [/^parametrization/, "approx-param-error", "approx-parametrization"],
    ],
    "approx-error",
  );
  const sketch = dataPointSketch($("approx-sketch"), "approx-point", state, () => updater.run());

  const degreeSelect = $("approx-degree");
  degreeOptions(degreeSelect, 7, state.degree);
  degreeSelect.addEventListener("change", () => {
    state.degree = Number(degreeSelect.value);
    updater.run();
  });
  nInput.addEventListener("input", () => {
    // Sent as typed (empty goes as null): the API names what is wrong.
    state.nControl = nInput.value.trim() === "" ? null : nInput.valueAsNumber;
    updater.run();
  });
  $("approx-parametrization").addEventListener("change", (event) => {
    state.parametrization = event.target.value;
    updater.run();
  });
  const text = pastedPoints("approx", state, () => updater.run());
  $("approx-example").addEventListener("click", () => {
    state.points = exampleData();
    text.value = formatPoints(state.points);
    updater.run();
  });
  $("approx-clear").addEventListener("click", () => {
    state.points = [];
    updater.run();
  });

  function clearResult() {
    sketch.setPath("approx-curve", [], "curve");
    sketch.setPath("approx-control-polygon", [], "polygon fit");
    sketch.setSegments("approx-deviations", [], "deviation");
    sketch.setMarkers("control", [], "approx-control-point", "point fit");
    $("approx-max-error").textContent = "–";
    $("approx-mean-error").textContent = "–";
  }

  async function update() {
    errors.clear();
    sketch.setPoints(state.points);
    if (document.activeElement !== text) text.value = formatPoints(state.points);
    const m = state.points.length;
    const p = state.degree;
    const wanted = Number.isInteger(state.nControl) ? state.nControl : null;
    const needed = Math.max(2, p + 1, wanted ?? 0);
    if (m < needed) {
      clearResult();
      setCurve("approximation", null);
      const hint = m === 0
        ? "Click in the sketch (or paste a list) to add data points."
        : `${wanted ?? p + 1} control points of degree ${p} need at least ${needed} data points: add ${needed - m} more.`;
      sketch.setHint(m === 0 ? "Click to add data points" : "");
      $("approx-sketch-hint").textContent = hint;
      return;
    }
    sketch.setHint("");
    $("approx-sketch-hint").textContent = `${m} data points, degree ${p}, ${state.nControl} control points.`;
    const points = state.points.map((q) => [q[0], q[1]]);
    try {
      const fit = await post("/v1/curves/approximate", {
        points,
        degree: p,
        n_control: state.nControl,
        parametrization: state.parametrization,
      });
      const [a, b] = domainOf(fit.curve);
      const params = sampleParameters(a, b, CURVE_SAMPLES, fit.parameters);
      const evaluation = await post("/v1/curves/evaluate", { curve: fit.curve, params });
      // Where each data point's parameter landed in the sampled list: its deviation segment.
      const index = new Map(evaluation.params.map((t, i) => [t, i]));
      const deviations = fit.parameters.map((u, k) => [points[k], evaluation.points[index.get(u)]]).filter((s) => s[1]);
      sketch.setPath("approx-curve", evaluation.points, "curve");
      sketch.setPath("approx-control-polygon", fit.curve.control_points, "polygon fit");
      sketch.setSegments("approx-deviations", deviations, "deviation");
      sketch.setMarkers("control", fit.curve.control_points, "approx-control-point", "point fit");
      $("approx-max-error").textContent = fmt(fit.max_error, 5);
      $("approx-mean-error").textContent = fmt(fit.mean_error, 5);
      setCurve("approximation", fit.curve);
    } catch (exc) {
      if (!(exc instanceof ApiError)) throw exc;
      clearResult();
      setCurve("approximation", null);
      errors.show(exc);
    }
  }
  const updater = new Coalescer(update, $("panel-approximation"));
  updater.run();
  return { state, run: () => updater.run() };
}

// Tab "Revolve": the current curve of a 2D tab as a profile in the XZ plane, revolved about an axis
// (POST /v1/surfaces/revolve), stored as a model (POST /v1/models), shown from its GLB mesh
// (GET /v1/models/{id}/mesh?format=glb&tolerance=...) and downloadable as STEP, IGES, STL and GLB.

import { ApiError, Coalescer, ErrorBoard, download, fmt, get, hasApiKey, post, showMessage } from "./api.js";
import { getCurve, latestTab, onCurve } from "./store.js";
import { Viewer } from "./viewer.js";

const TOLERANCES = [0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2];
const NAMES = { nurbs: "NURBS", interpolation: "Interpolation", approximation: "Approximation" };
const FORMATS = ["step", "iges", "stl", "glb"];
const $ = (id) => document.getElementById(id);

export function setupRevolve() {
  const state = { model: null, dirty: true, visible: false, userPickedProfile: false };
  const profileSelect = $("revolve-profile");
  const axisSelect = $("revolve-axis");
  const angleInput = $("revolve-angle");
  const slider = $("revolve-tolerance");
  const overlay = $("revolve-overlay");
  const viewer = new Viewer($("revolve-canvas"));
  const errors = new ErrorBoard(
    [
      [/^profile/, "revolve-profile-error", "revolve-profile"],
      [/^axis_origin/, "revolve-axis-error", "revolve-origin-x"],
      [/^axis_direction/, "revolve-axis-error", "revolve-direction-x"],
      [/^axis/, "revolve-axis-error", "revolve-axis"],
      [/^angle/, "revolve-angle-error", "revolve-angle"],
      [/^tolerance/, "revolve-tolerance-error", "revolve-tolerance"],
    ],
    "revolve-error",
  );

  const tolerance = () => TOLERANCES[Number(slider.value)] ?? 0.01;
  const showTolerance = () => {
    $("revolve-tolerance-value").textContent = fmt(tolerance());
  };
  showTolerance();

  function describeProfile() {
    const tab = profileSelect.value;
    const curve = getCurve(tab);
    $("revolve-profile-info").textContent = curve
      ? `${NAMES[tab]} curve: degree ${curve.degree}, ${curve.control_points.length} control points${curve.weights ? ", rational" : ""}.`
      : `The ${NAMES[tab]} tab has no curve yet.`;
  }

  onCurve((tab) => {
    if (!state.userPickedProfile && getCurve(latestTab())) profileSelect.value = latestTab();
    if (tab === profileSelect.value) state.dirty = true;
    describeProfile();
  });
  profileSelect.addEventListener("change", () => {
    state.userPickedProfile = true;
    state.dirty = true;
    describeProfile();
    schedule();
  });
  axisSelect.addEventListener("change", () => {
    $("revolve-custom-axis").hidden = axisSelect.value !== "custom";
    schedule();
  });
  for (const id of ["revolve-origin-x", "revolve-origin-y", "revolve-direction-x", "revolve-direction-y", "revolve-angle"]) {
    $(id).addEventListener("input", () => schedule());
  }
  slider.addEventListener("input", showTolerance);
  slider.addEventListener("change", () => {
    if (state.model) meshUpdater.run();
  });
  $("revolve-run").addEventListener("click", () => revolver.run());

  let timer = null;
  function schedule() {
    state.dirty = true;
    clearTimeout(timer);
    timer = setTimeout(() => revolver.run(), 250);
  }

  const number = (id) => {
    const input = $(id);
    return input.value.trim() === "" ? null : input.valueAsNumber;
  };

  function axis() {
    // The sketch plane is XZ: sketch (x, y) is (x, 0, y).
    if (axisSelect.value === "vertical") return { axis_origin: [0, 0, 0], axis_direction: [0, 0, 1] };
    if (axisSelect.value === "horizontal") return { axis_origin: [0, 0, 0], axis_direction: [1, 0, 0] };
    return {
      axis_origin: [number("revolve-origin-x"), 0, number("revolve-origin-y")],
      axis_direction: [number("revolve-direction-x"), 0, number("revolve-direction-y")],
    };
  }

  function setDownloads(model) {
    for (const format of FORMATS) {
      const link = document.querySelector(`[data-testid="download-${format}"]`);
      if (model) {
        link.href = model.links.export.replace("{format}", format);
        link.setAttribute("aria-disabled", "false");
        link.removeAttribute("tabindex");
      } else {
        link.removeAttribute("href");
        link.setAttribute("aria-disabled", "true");
        link.setAttribute("tabindex", "-1");
      }
    }
    $("revolve-model").textContent = model ? `Model ${model.id.slice(0, 12)}…` : "";
  }
  setDownloads(null);
  // A keyed server: a plain link cannot send X-API-Key, so the file is fetched with it instead.
  for (const format of FORMATS) {
    const link = document.querySelector(`[data-testid="download-${format}"]`);
    link.addEventListener("click", async (event) => {
      if (!hasApiKey() || !link.href) return;
      event.preventDefault();
      try {
        await download(link.href);
      } catch (exc) {
        if (exc instanceof ApiError) errors.show(exc);
        else throw exc;
      }
    });
  }

  async function revolve() {
    errors.clear();
    const tab = profileSelect.value;
    const curve = getCurve(tab);
    if (!curve) {
      state.model = null;
      setDownloads(null);
      showMessage("revolve-profile-error", `The ${NAMES[tab]} tab has no curve yet: draw one there first.`, "profile");
      overlay.hidden = false;
      overlay.textContent = "No profile.";
      return;
    }
    state.dirty = false;
    const profile = { ...curve, control_points: curve.control_points.map(([x, y]) => [x, 0, y]) };
    const degrees = number("revolve-angle");
    const angle = degrees === null || !Number.isFinite(degrees) ? null : (degrees * Math.PI) / 180;
    overlay.hidden = false;
    overlay.textContent = "Revolving…";
    try {
      const { surface } = await post("/v1/surfaces/revolve", { profile, ...axis(), angle });
      const model = await post("/v1/models", { geometry: surface, name: "knotwork-playground-revolve" });
      state.model = model;
      setDownloads(model);
      await loadMesh(true);
    } catch (exc) {
      if (!(exc instanceof ApiError)) throw exc;
      state.model = null;
      setDownloads(null);
      overlay.hidden = false;
      overlay.textContent = "No surface.";
      errors.show(exc);
    }
  }

  async function loadMesh(frame = false) {
    const model = state.model;
    if (!model) return;
    const url = `${model.links.mesh}?${new URLSearchParams({ format: "glb", tolerance: String(tolerance()) })}`;
    try {
      const glb = await get(url, { as: "arrayBuffer" });
      let triangles;
      try {
        triangles = await viewer.show(glb, { frame });
      } catch (exc) {
        showMessage("revolve-error", `The 3D view is not available: ${exc && exc.message ? exc.message : exc}`);
        overlay.hidden = false;
        overlay.textContent = "3D view unavailable (is three.js installed? run make install).";
        return;
      }
      overlay.hidden = true;
      $("revolve-mesh-info").textContent = `${triangles} triangles at tolerance ${fmt(tolerance())}.`;
      $("revolve-canvas").dataset.triangles = String(triangles);
    } catch (exc) {
      if (!(exc instanceof ApiError)) throw exc;
      errors.show(exc);
    }
  }

  const revolver = new Coalescer(revolve, $("panel-revolve"));
  const meshUpdater = new Coalescer(() => loadMesh(false), $("revolve-viewer"));
  describeProfile();

  return {
    activate() {
      state.visible = true;
      describeProfile();
      if (state.dirty) revolver.run();
      else viewer.resize?.();
    },
    deactivate() {
      state.visible = false;
    },
    run: () => revolver.run(),
  };
}

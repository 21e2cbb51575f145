// Tab "Convert": a CAD file dropped or chosen by the user is uploaded to POST /v1/conversions (target GLB), the
// job is watched (GET /v1/jobs/{id}: status, progress, stage) and its GLB (GET /v1/jobs/{id}/result) is shown in
// 3D beside the file's assembly tree; the model (GET /v1/models/{model_id}) gives the tree and the reports, and
// every export format downloads from GET /v1/models/{model_id}/export/{format} (?node=ID for one node).
// One file at a time: a new file, Cancel or Clear abandons the work in flight (upload, polling, download).

import { ApiError, download, fmt, get, hide, showMessage, upload } from "./api.js";
import { buildDocument, meshesByNode } from "./document.js";
import { fillReport } from "./report.js";
import { TreeView } from "./tree.js";
import { Viewer } from "./viewer.js";

// What POST /v1/conversions imports and what GET /v1/models/{id}/export/{format} writes (service/exchange's
// FORMATS table), with the file name endings that tell the format. An export is [key, label], or [key, label,
// format, query options] for a format with options (the Draco-compressed GLB: ?compression=draco).
const IMPORTS = [
  ["STEP", [".step", ".stp"]], ["IGES", [".iges", ".igs"]], ["BREP", [".brep"]], ["STL", [".stl"]],
  ["OBJ", [".obj"]], ["PLY", [".ply"]], ["GLB", [".glb"]], ["3MF", [".3mf"]], ["kernel JSON", [".json"]],
];
const EXPORTS = [
  ["step", "STEP"], ["iges", "IGES"], ["brep", "BREP"], ["stl", "STL"], ["obj", "OBJ"], ["ply", "PLY"],
  ["glb", "GLB"], ["glb-draco", "GLB (Draco)", "glb", { compression: "draco" }], ["3mf", "3MF"], ["amf", "AMF"],
  ["wrl", "VRML"], ["json", "JSON"],
];
// Job polling: quick at first (small files finish in well under a second), then at most once a second.
const POLL_FIRST_MS = 150;
const POLL_MAX_MS = 1000;
// A pointer that moves less than this (CSS px) between down and up is a click (select), not an orbit.
const CLICK_SLOP = 5;

const $ = (id) => document.getElementById(id);
const kB = (bytes) => (bytes < 1024 * 1024 ? `${Math.max(1, Math.round(bytes / 1024))} kB` : `${fmt(bytes / 1048576, 3)} MB`);
const percent = (fraction) => `${Math.round(fraction * 100)} %`;

function sleep(ms, signal) {
  return new Promise((resolve, reject) => {
    const timer = setTimeout(resolve, ms);
    signal.addEventListener("abort", () => {
      clearTimeout(timer);
      reject(new DOMException("cancelled", "AbortError"));
    }, { once: true });
  });
}

const isAbort = (exc) => exc && exc.name === "AbortError";

// The file's format from its name (null when no importable format ends it).
function importFormat(name) {
  const lower = name.toLowerCase();
  const found = IMPORTS.find(([, endings]) => endings.some((ending) => lower.endsWith(ending)));
  return found ? found[0] : null;
}

const formatList = () => {
  const names = IMPORTS.map(([label, endings]) => `${label} (${endings.join(", ")})`);
  return `${names.slice(0, -1).join(", ")} or ${names[names.length - 1]}`;
};

// A sentence for the user from an API error, a failed job or a network failure: what went wrong, in the page's
// words. `context`: "upload" (POST /v1/conversions), "job" (the job's own error) or "download" (an export).
function plainWords(exc, context) {
  const message = String(exc.message || exc).replace(/[.\s]+$/, "");
  if (exc.code === "network") {
    return context === "download" ? "the service cannot be reached (is it running?)." : "The service cannot be reached (is it running?): nothing was converted.";
  }
  if (exc.status === 401) {
    return context === "download" ? "this server wants an API key: enter it at the top of the page." : "This server wants an API key: enter it at the top of the page, then choose the file again.";
  }
  if (exc.status === 429 || exc.status === 503) return `${context === "download" ? "the" : "The"} server is busy (${message}): try again in a few seconds.`;
  if (context === "download") return `${message}.`;
  if (exc.status === 413) return `The file is too large for this server: ${message}.`;
  if (context === "job" && (exc.field === "file" || exc.code === "invalid_input")) return `This file cannot be read: ${message}.`;
  if (context === "job") return `The conversion failed: ${message}.`;
  if (exc.status === 422) return `The server refused the file: ${message}.`;
  return `${message.charAt(0).toUpperCase()}${message.slice(1)}.`;
}

export function setupConvert() {
  const panel = $("panel-convert");
  const drop = $("convert-drop");
  const input = $("convert-file");
  const viewerBox = $("convert-viewer");
  const overlay = $("convert-overlay");
  const statusText = $("convert-status");
  const canvas = $("convert-canvas");
  const tree = $("convert-tree");
  const report = $("convert-report");
  const viewer = new Viewer(canvas);
  // run: the current file's number (work of an older one is ignored); controller aborts its requests.
  const state = { run: 0, controller: null, phase: null, model: null, doc: null, meshes: new Map(), owner: new Map(),
    selected: null };

  $("convert-formats").textContent = `${formatList()}.`;
  input.accept = IMPORTS.flatMap(([, endings]) => endings).join(",");

  // -- panel state ------------------------------------------------------------------------------------------
  // panel[data-state]: idle | working | ready | failed | cancelled; panel[data-busy] while work is in flight.
  function setState(value) {
    panel.dataset.state = value;
    const working = value === "working";
    panel.dataset.busy = String(working);
    $("convert-cancel").hidden = !working;
    $("convert-clear").hidden = working || value === "idle";
  }

  function setView(view, text = "") {
    viewerBox.dataset.state = view;
    viewerBox.setAttribute("aria-busy", String(view === "loading"));
    overlay.hidden = view === "ready";
    statusText.textContent = text;
  }

  // One phase of the progress list: state pending | active | done | failed | cancelled, fraction in [0, 1], null
  // (not known: an indeterminate bar) or undefined (as it was), and what it is doing (undefined: as it was).
  function setPhase(name, phaseState, fraction, text) {
    const item = document.querySelector(`[data-testid="convert-phase-${name}"]`);
    const bar = document.querySelector(`[data-testid="convert-phase-${name}-progress"]`);
    item.dataset.state = phaseState;
    if (phaseState === "active") {
      item.setAttribute("aria-current", "step");
      state.phase = name;
    } else {
      item.removeAttribute("aria-current");
    }
    if (fraction === null) bar.removeAttribute("value");
    else if (fraction !== undefined) bar.value = Math.min(Math.max(fraction, 0), 1);
    if (text !== undefined) document.querySelector(`[data-testid="convert-phase-${name}-text"]`).textContent = text;
  }

  const phaseText = (name) => document.querySelector(`[data-testid="convert-phase-${name}-text"]`).textContent;

  function resetPhases() {
    for (const name of ["upload", "convert", "view"]) setPhase(name, "pending", 0, "");
    state.phase = null;
  }

  // Nothing on screen from a previous file: view, tree, report, downloads, messages.
  function reset(text = "Drop a CAD file to see it here.") {
    state.model = null;
    state.doc = null;
    state.meshes = new Map();
    state.owner = new Map();
    state.selected = null;
    viewer.clear();
    delete canvas.dataset.triangles;
    delete canvas.dataset.selected;
    delete canvas.dataset.highlighted;
    $("convert-mesh-info").textContent = "";
    treeView.clear();
    $("convert-tree-source").textContent = "No file yet.";
    showReport(null);
    setDownloads(false);
    hide("convert-drop-error");
    hide("convert-download-error");
    $("convert-download-status").textContent = "";
    setView("empty", text);
  }

  // -- choosing a file ----------------------------------------------------------------------------------------
  input.addEventListener("change", () => {
    const files = [...input.files];
    input.value = ""; // choosing the same file again is a new change
    if (files.length) start(files[0]);
  });
  // The whole panel takes a dropped file (a near miss of the drop zone must not open the file in the browser).
  let dragDepth = 0;
  panel.addEventListener("dragenter", (event) => {
    event.preventDefault();
    dragDepth += 1;
    drop.classList.add("dragging");
  });
  panel.addEventListener("dragover", (event) => {
    event.preventDefault();
    if (event.dataTransfer) event.dataTransfer.dropEffect = "copy";
  });
  panel.addEventListener("dragleave", () => {
    dragDepth = Math.max(0, dragDepth - 1);
    if (!dragDepth) drop.classList.remove("dragging");
  });
  panel.addEventListener("drop", (event) => {
    event.preventDefault();
    dragDepth = 0;
    drop.classList.remove("dragging");
    const files = event.dataTransfer ? [...event.dataTransfer.files] : [];
    if (files.length !== 1) {
      showMessage("convert-drop-error", files.length ? `Drop one file at a time (${files.length} were dropped).` : "Nothing to convert: drop a file, not a folder or a link.");
      return;
    }
    start(files[0]);
  });

  $("convert-cancel").addEventListener("click", cancel);
  $("convert-clear").addEventListener("click", () => {
    abandon();
    reset();
    resetPhases();
    $("convert-phases").hidden = true;
    $("convert-file-info").textContent = "";
    setState("idle");
    input.focus();
  });

  // Stops the current file's work: its requests are aborted and its answers ignored.
  function abandon() {
    state.run += 1;
    if (state.controller) state.controller.abort();
    state.controller = null;
  }

  function cancel() {
    if (panel.dataset.state !== "working") return;
    const phase = state.phase;
    abandon();
    if (phase) setPhase(phase, "cancelled", undefined, `${phaseText(phase)} · cancelled`);
    const why = {
      upload: "Cancelled: the upload stopped, nothing was converted.",
      convert: "Cancelled: this page no longer waits for the job (the server still finishes what it started).",
      view: "Cancelled before the 3D view was loaded.",
    }[phase] || "Cancelled.";
    reset(why);
    $("convert-file-info").textContent = why;
    setState("cancelled");
  }

  // A file that cannot be converted is refused here, before any byte is sent.
  function refusal(file) {
    if (!importFormat(file.name)) {
      return `“${file.name}” is not a file this service reads: the name must end like one of ${formatList()}.`;
    }
    if (file.size === 0) return `“${file.name}” is empty (0 bytes): there is nothing to convert.`;
    return null;
  }

  async function start(file) {
    if (panel.dataset.state === "working") abandon();
    reset("Converting…");
    resetPhases();
    const refused = refusal(file);
    $("convert-file-info").textContent = `${file.name} · ${kB(file.size)}${importFormat(file.name) ? ` · ${importFormat(file.name)}` : ""}`;
    if (refused) {
      $("convert-phases").hidden = true;
      setView("empty", "Nothing converted: the message under the drop zone says why.");
      showMessage("convert-drop-error", refused, "file");
      setState("failed");
      return;
    }
    const run = ++state.run;
    const controller = new AbortController();
    state.controller = controller;
    const { signal } = controller;
    $("convert-phases").hidden = false;
    setState("working");
    setView("loading", `Uploading ${file.name}…`);
    try {
      setPhase("upload", "active", 0, `0 of ${kB(file.size)}`);
      const form = new FormData();
      form.append("target", "glb");
      form.append("file", file, file.name);
      const { job } = await upload("/v1/conversions", form, {
        signal,
        onProgress: (sent, total) => setPhase("upload", "active", total ? sent / total : null,
          total ? `${kB(sent)} of ${kB(total)}` : kB(sent)),
      });
      setPhase("upload", "done", 1, `${kB(file.size)} sent`);
      const finished = await watch(job, signal);
      if (finished.status === "failed") {
        const error = finished.error || { message: "the job failed without saying why" };
        const failure = new ApiError(0, error.code, error.message, error.field);
        failure.job = true;
        throw failure;
      }
      setPhase("convert", "done", 1, `done · ${kB(finished.result.size)} of GLB`);
      await showResult(finished, run, signal);
    } catch (exc) {
      if (isAbort(exc) || run !== state.run) return;
      if (!(exc instanceof ApiError)) throw exc;
      if (state.phase) setPhase(state.phase, "failed", undefined, `${phaseText(state.phase)} · failed`);
      reset("Nothing converted: the message under the drop zone says why.");
      showMessage("convert-drop-error", plainWords(exc, exc.job ? "job" : "upload"), exc.field || "file");
      setState("failed");
    } finally {
      if (run === state.run) state.controller = null;
    }
  }

  // Polls the job until it ends; shows its status, stage, progress and how long it has taken.
  async function watch(job, signal) {
    const started = performance.now();
    let delay = POLL_FIRST_MS;
    for (;;) {
      const seconds = Math.round((performance.now() - started) / 1000);
      const took = seconds >= 2 ? ` · ${seconds} s` : "";
      if (job.status === "queued") {
        setPhase("convert", "active", null, `queued: waiting for a worker · ${percent(job.progress.fraction)}${took}`);
        statusText.textContent = "Waiting for a worker…";
      } else if (job.status === "running") {
        // progress: {phase: read | mesh | write..., fraction: the job's, 0..1}
        const fraction = job.progress.fraction;
        setPhase("convert", "active", fraction, `${job.progress.phase}: ${job.stage} · ${percent(fraction)}${took}`);
        statusText.textContent = `Converting: ${job.stage}…`;
      } else {
        return job;
      }
      await sleep(delay, signal);
      delay = Math.min(POLL_MAX_MS, delay * 1.5);
      job = await get(job.links.self, { signal });
    }
  }

  // The finished job's GLB in the view, the model's tree and reports beside it, and the downloads.
  async function showResult(job, run, signal) {
    setPhase("view", "active", null, "loading the GLB");
    setView("loading", "Loading the 3D view…");
    const [glb, model] = await Promise.all([
      get(job.result.download_url, {
        as: "arrayBuffer",
        signal,
        onProgress: (received, total) => setPhase("view", "active", total ? received / total : null,
          total ? `${kB(received)} of ${kB(total)}` : kB(received)),
      }),
      get(`/v1/models/${job.result.model_id}`, { signal }),
    ]);
    if (run !== state.run) return;
    setPhase("view", "active", null, "drawing");
    statusText.textContent = "Drawing…";
    let triangles;
    try {
      triangles = await viewer.show(glb);
    } catch (exc) {
      if (run !== state.run) {
        viewer.clear();
        return;
      }
      setPhase("view", "failed", undefined, "failed");
      setView("empty", "3D view unavailable (is three.js installed? run make install).");
      showMessage("convert-drop-error", `The file was converted, but the 3D view is not available: ${exc && exc.message ? exc.message : exc}`);
      state.model = model;
      setDownloads(true);
      setState("ready");
      return;
    }
    if (run !== state.run) {
      viewer.clear(); // cancelled while it was drawn: nothing of it stays on screen
      return;
    }
    state.model = model;
    state.doc = buildDocument(model, viewer.gltf.parser.json);
    ({ meshes: state.meshes, owner: state.owner } = meshesByNode(state.doc, viewer.gltf));
    canvas.dataset.triangles = String(triangles);
    const exported = (job.result.report && job.result.report.export) || {};
    const deviation = Number.isFinite(exported.deviation) ? `, measured deviation ${fmt(exported.deviation, 3)} mm` : "";
    const tolerance = Number.isFinite(exported.tolerance) ? ` (tolerance ${fmt(exported.tolerance)} mm)` : "";
    $("convert-mesh-info").textContent = `${triangles} triangles${deviation}${tolerance}.`;
    setPhase("view", "done", 1, `${triangles} triangles`);
    setView("ready");
    renderTree();
    showReport(null);
    setDownloads(true);
    setState("ready");
  }

  // -- the assembly tree, the selection and the report --------------------------------------------------------
  const treeView = new TreeView(tree, (id) => select(id));

  function renderTree() {
    const doc = state.doc;
    $("convert-tree-source").textContent = doc.source === "api"
      ? `${doc.nodes.size} nodes, ${doc.parts.size} parts: the file's assembly as the service read it.`
      : `${doc.nodes.size} node${doc.nodes.size === 1 ? "" : "s"}, from the 3D view's own node graph (this server's API gives no assembly tree yet).`;
    treeView.show(doc, (id) => Boolean(state.meshes.get(id)?.size));
  }

  // Selects a node (null: none): its meshes highlighted in the view, the others ghosted, its report shown.
  function select(id) {
    const doc = state.doc;
    if (!doc || (id !== null && !doc.nodes.has(id))) id = null;
    state.selected = id;
    treeView.mark(id);
    const meshes = id === null ? null : state.meshes.get(id) || new Set();
    viewer.highlight(meshes);
    if (id === null) {
      delete canvas.dataset.selected;
      delete canvas.dataset.highlighted;
    } else {
      canvas.dataset.selected = id;
      canvas.dataset.highlighted = String(meshes.size);
    }
    showReport(id);
    updateScope();
  }

  // A click (not a drag) in the view selects the part under the pointer, or nothing on the background.
  let press = null;
  canvas.addEventListener("pointerdown", (event) => {
    press = event.isPrimary ? { x: event.clientX, y: event.clientY, id: event.pointerId } : null;
  });
  canvas.addEventListener("pointerup", (event) => {
    const start = press;
    press = null;
    if (!start || start.id !== event.pointerId || !state.doc || event.button > 0) return;
    if (Math.hypot(event.clientX - start.x, event.clientY - start.y) > CLICK_SLOP) return;
    const mesh = viewer.pick(event.clientX, event.clientY);
    select(mesh ? state.owner.get(mesh) ?? null : null);
  });
  canvas.addEventListener("keydown", (event) => {
    if (event.key === "Escape" && state.selected !== null) select(null);
  });

  // The report of node `id`, or of the whole file (null).
  function showReport(id) {
    const title = $("convert-report-title");
    const note = $("convert-report-note");
    if (!state.doc) {
      report.replaceChildren();
      title.textContent = "";
      note.textContent = "The report of the file, or of the node you select, appears here.";
      return;
    }
    const shown = fillReport(report, state.doc, id, id === null ? 0 : state.meshes.get(id)?.size || 0);
    title.textContent = shown.title;
    note.textContent = shown.note;
  }

  // -- downloads ----------------------------------------------------------------------------------------------
  const buttons = new Map();
  for (const [key, label, format = key, options = {}] of EXPORTS) {
    const button = document.createElement("button");
    button.type = "button";
    button.className = "action secondary";
    button.dataset.testid = `convert-download-${key}`;
    button.dataset.format = format;
    button.textContent = label;
    button.addEventListener("click", () => save(format, label, button, options));
    $("convert-downloads").append(button);
    buttons.set(key, button);
  }

  function setDownloads(enabled) {
    for (const button of buttons.values()) button.disabled = !enabled;
    $("convert-scope").hidden = !(enabled && state.doc && state.doc.source === "api");
    if (!enabled) document.querySelector("[data-testid='convert-scope-all']").checked = true;
    updateScope();
  }

  // "Only the selected node" needs a selected node other than the root, and a tree from the API (only then does
  // the export understand ?node=ID).
  function updateScope() {
    const nodeOption = document.querySelector("[data-testid='convert-scope-node']");
    const usable = state.doc && state.doc.source === "api" && state.selected !== null && state.selected !== state.doc.rootId;
    nodeOption.disabled = !usable;
    if (!usable) document.querySelector("[data-testid='convert-scope-all']").checked = true;
    $("convert-scope-node-label").textContent = usable ? `only “${state.doc.nodes.get(state.selected).name}”` : "only the selected node (select one below the top)";
  }

  async function save(format, label, button, options) {
    const model = state.model;
    if (!model) return;
    const scoped = document.querySelector("[data-testid='convert-scope-node']").checked && state.selected !== null;
    const params = new URLSearchParams(options);
    if (scoped) params.set("node", state.selected);
    const query = params.toString() ? `?${params}` : "";
    const path = `${model.links.export.replace("{format}", format)}${query}`;
    hide("convert-download-error");
    button.disabled = true;
    button.setAttribute("aria-busy", "true");
    const status = $("convert-download-status");
    status.textContent = `Exporting ${label}…`;
    try {
      const { name, size } = await download(path);
      if (state.model === model) status.textContent = `Saved ${name} (${kB(size)}).`;
    } catch (exc) {
      if (!(exc instanceof ApiError)) throw exc;
      if (state.model !== model) return;
      status.textContent = "";
      showMessage("convert-download-error", `${label} could not be made: ${plainWords(exc, "download")}`, exc.field || format);
    } finally {
      button.removeAttribute("aria-busy");
      button.disabled = state.model === null;
    }
  }

  reset();
  resetPhases();
  setState("idle");

  return {
    activate() {
      viewer.resize?.();
    },
  };
}

// Calls to the Knotwork REST API and the error envelope {"error": {"code", "message", "field"}}.
// Every number the page shows comes through here.

export class ApiError extends Error {
  constructor(status, code, message, field) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.code = code;
    this.field = field ?? null;
  }
}

async function parseError(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    // not JSON: fall through to a generic message
  }
  const error = body && body.error;
  if (error && typeof error.message === "string") {
    return new ApiError(response.status, error.code, error.message, error.field);
  }
  return new ApiError(response.status, "http_error", `the server answered ${response.status} ${response.statusText}`, null);
}

// A server started with KNOTWORK_API_KEY wants the key on every API call. The page's files are served
// without it; the key the user types is kept for this tab only (sessionStorage) and sent as X-API-Key.
const KEY_STORAGE = "knotwork-api-key";

export function apiKey() {
  try {
    return sessionStorage.getItem(KEY_STORAGE) || "";
  } catch {
    return "";
  }
}

export function setApiKey(key) {
  try {
    if (key) sessionStorage.setItem(KEY_STORAGE, key);
    else sessionStorage.removeItem(KEY_STORAGE);
  } catch {
    // storage disabled: the key lasts as long as this page
  }
  memoryKey = key;
}

let memoryKey = "";

function headers(json) {
  const result = json ? { "Content-Type": "application/json" } : {};
  const key = apiKey() || memoryKey;
  if (key) result["X-API-Key"] = key;
  return result;
}

async function send(method, path, { body, signal, as = "json" } = {}) {
  let response;
  try {
    response = await fetch(path, {
      method,
      headers: headers(body !== undefined),
      body: body === undefined ? undefined : JSON.stringify(body),
      signal,
    });
  } catch (exc) {
    if (exc && exc.name === "AbortError") throw exc;
    throw new ApiError(0, "network", "the service cannot be reached", null);
  }
  if (response.status === 401) {
    // The page shows its API key field (main.js) and the caller shows the message where it belongs.
    document.dispatchEvent(new CustomEvent("knotwork:unauthorized"));
  }
  if (!response.ok) throw await parseError(response);
  if (as === "json") return response.json();
  if (as === "arrayBuffer") return response.arrayBuffer();
  if (as === "blob") return response.blob();
  return response.text();
}

export const post = (path, body, options = {}) => send("POST", path, { ...options, body });
export const get = (path, options = {}) => send("GET", path, options);

// True when API calls carry a key: plain download links cannot, so downloads then go through fetch.
export const hasApiKey = () => Boolean(apiKey() || memoryKey);

// Downloads `path` with the API key and saves it under the server's file name.
export async function download(path) {
  let response;
  try {
    response = await fetch(path, { headers: headers(false) });
  } catch {
    throw new ApiError(0, "network", "the service cannot be reached", null);
  }
  if (!response.ok) throw await parseError(response);
  const disposition = response.headers.get("Content-Disposition") || "";
  const match = disposition.match(/filename="?([^";]+)"?/);
  const url = URL.createObjectURL(await response.blob());
  const link = document.createElement("a");
  link.href = url;
  link.download = match ? match[1] : path.split("/").pop();
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

// Runs `task` so that at most one is in flight: changes made meanwhile (a drag) are coalesced into one more run.
// While it works, `element.dataset.busy` is "true" (tests and styles can wait for "false").
export class Coalescer {
  constructor(task, element = null) {
    this.task = task;
    this.element = element;
    this.running = null;
    this.again = false;
    if (element) element.dataset.busy = "false";
  }

  run() {
    if (this.running) {
      this.again = true;
      return this.running;
    }
    if (this.element) this.element.dataset.busy = "true";
    this.running = (async () => {
      try {
        do {
          this.again = false;
          await this.task();
        } while (this.again);
      } finally {
        this.running = null;
        if (this.element) this.element.dataset.busy = "false";
      }
    })();
    return this.running;
  }
}

// Shows API errors next to the control that caused them: `targets` maps a field pattern to an error element.
export class ErrorBoard {
  constructor(targets, fallback) {
    this.targets = targets; // [[RegExp, elementId, inputId | (field) => inputId | null], ...]
    this.fallback = fallback;
    this.marked = [];
  }

  clear() {
    for (const [, id] of this.targets) hide(id);
    hide(this.fallback);
    for (const el of this.marked) el.removeAttribute("aria-invalid");
    this.marked = [];
  }

  show(error) {
    const field = error.field || "";
    for (const [pattern, id, input] of this.targets) {
      const match = field.match(pattern);
      if (match) {
        showMessage(id, error.message, field);
        const inputId = typeof input === "function" ? input(field, match) : input;
        this.mark(inputId);
        return id;
      }
    }
    showMessage(this.fallback, error.message, field);
    return this.fallback;
  }

  mark(inputId) {
    const el = inputId ? document.getElementById(inputId) : null;
    if (el) {
      el.setAttribute("aria-invalid", "true");
      this.marked.push(el);
    }
  }
}

export function showMessage(id, message, field = "") {
  const el = document.getElementById(id);
  if (!el) return;
  el.textContent = message;
  if (field) el.dataset.field = field;
  else delete el.dataset.field;
  el.hidden = false;
}

export function hide(id) {
  const el = document.getElementById(id);
  if (el) {
    el.hidden = true;
    el.textContent = "";
    delete el.dataset.field;
  }
}

// Compact display of a number: six significant digits, no trailing zeros.
export function fmt(value, digits = 6) {
  if (!Number.isFinite(value)) return String(value);
  if (value === 0) return "0";
  const text = Math.abs(value) >= 1e-4 && Math.abs(value) < 1e7 ? value.toPrecision(digits) : value.toExponential(digits - 1);
  return text.includes("e") ? text.replace(/\.?0+e/, "e") : text.replace(/\.?0+$/, "");
}

// "x y" per line (commas, semicolons, tabs and spaces all separate); returns points or throws a message.
export function parsePoints(text) {
  const points = [];
  const lines = text.split(/\r?\n/);
  for (let i = 0; i < lines.length; i++) {
    const line = lines[i].trim();
    if (!line || line.startsWith("#")) continue;
    const parts = line.split(/[\s,;]+/).filter(Boolean);
    if (parts.length !== 2) throw new Error(`line ${i + 1}: expected two numbers "x y", got "${line}"`);
    const xy = parts.map(Number);
    if (!xy.every(Number.isFinite)) throw new Error(`line ${i + 1}: "${line}" is not two numbers`);
    points.push(xy);
  }
  return points;
}

export function formatPoints(points) {
  return points.map(([x, y]) => `${fmt(x)} ${fmt(y)}`).join("\n");
}

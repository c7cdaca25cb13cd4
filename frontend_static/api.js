// The REST client: the tab's session id, JSON/multipart requests, the server's error messages,
// the #status line and busy buttons.

const KEY = "studio-session";

function makeSession() {
  let id = null;
  try {
    id = sessionStorage.getItem(KEY);
  } catch (_) { /* storage disabled: a fresh id per load */ }
  if (!id || !/^[A-Za-z0-9_-]{1,64}$/.test(id)) {
    const uuid = (crypto.randomUUID ? crypto.randomUUID()
      : Array.from(crypto.getRandomValues(new Uint8Array(16)), (b) => b.toString(16).padStart(2, "0")).join(""));
    id = uuid.replace(/-/g, "").slice(0, 32);
    try { sessionStorage.setItem(KEY, id); } catch (_) { /* ignore */ }
  }
  return id;
}

export const session = makeSession();

/** An HTTP error with the server's message (the JSON `error` field). */
export class ApiError extends Error {
  constructor(message, status, body) {
    super(message);
    this.status = status;
    this.body = body;
  }
}

/**
 * Call the API. `json` sends a JSON body, `form` a FormData (multipart); GET otherwise.
 * Resolves to the parsed JSON; rejects with ApiError carrying the server's message.
 */
export async function api(path, { method, json, form } = {}) {
  const headers = { [KEY]: session };
  let body;
  if (json !== undefined) {
    headers["content-type"] = "application/json";
    body = JSON.stringify(json);
  } else if (form !== undefined) {
    body = form;
  }
  let resp;
  try {
    resp = await fetch(path, { method: method || (body ? "POST" : "GET"), headers, body });
  } catch (exc) {
    throw new ApiError(`cannot reach the server (${exc.message || exc})`, 0, null);
  }
  const text = await resp.text();
  let data = null;
  if (text) {
    try { data = JSON.parse(text); } catch (_) { data = null; }
  }
  if (!resp.ok) {
    const msg = (data && (data.error || data.detail)) || text.slice(0, 300) || resp.statusText;
    throw new ApiError(typeof msg === "string" ? msg : JSON.stringify(msg), resp.status, data);
  }
  return data;
}

// ------------------------------------------------------------------ the status line
const statusEl = () => document.getElementById("status");

/** Show a message in #status: kind "info" | "ok" | "busy" | "error". */
export function setStatus(message, kind = "info") {
  const el = statusEl();
  if (!el) return;
  el.textContent = message;
  el.className = `status ${kind}`;
  el.title = message;
}

/** Show an error (ApiError or any exception) in #status with class `error`. */
export function showError(exc, context = "") {
  const msg = exc instanceof ApiError ? exc.message : (exc && exc.message) || String(exc);
  const code = exc instanceof ApiError && exc.status ? ` [${exc.status}]` : "";
  setStatus(`${context ? context + ": " : ""}${msg}${code}`, "error");
  if (!(exc instanceof ApiError)) console.warn(exc); // a page bug: keep its stack for debugging
}

/**
 * Run `fn` with `button` disabled and marked busy; errors go to #status.
 * Returns fn's result, or undefined on error.
 */
export async function withBusy(button, context, fn) {
  if (button) {
    if (button.disabled) return undefined;
    button.disabled = true;
    button.classList.add("busy");
  }
  try {
    return await fn();
  } catch (exc) {
    showError(exc, context);
    return undefined;
  } finally {
    if (button) {
      button.disabled = false;
      button.classList.remove("busy");
    }
  }
}

/** Escape text for innerHTML. */
export function esc(s) {
  return String(s).replace(/[&<>"']/g, (ch) => ({
    "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;",
  })[ch]);
}

/** Fill a <select> with [value, text] pairs, keeping the value when still offered. */
export function fillSelect(select, pairs, keep = true) {
  const old = select.value;
  select.replaceChildren(...pairs.map(([value, text]) => new Option(text, value)));
  if (keep && pairs.some(([v]) => v === old)) select.value = old;
}

// Grasp Studio's page: start-up, the selection and slider controls, live refits (coalesced,
// latest wins), the summary, the library, and the window.studio hooks of docs/web_contract.md.

import { api, esc, fillSelect, session, setStatus, showError, withBusy } from "./api.js";
import { afterPaint, BORDER, PlotGrid, ReplayTimeline } from "./plots.js";
import { makeSource, Player, ViewerSocket } from "./player.js";
import { initClassify, initReplay, initSessions, initUpload } from "./panels.js";

const $ = (id) => document.getElementById(id);

// ------------------------------------------------------------------ the contract's hooks
const studio = {
  session,
  ready: false,
  redraws: 0,
  lastRedraw: null,
  player: { x: 1, t: 0, playing: false, direction: 1, speed: 1, mode: "model", frames: 0 },
  classify: null,
  // the session's grasp library as the page last learned it (a fit, fit all, a loaded session)
  library: { labels: [], params: null },
  viewerShown: null, // {clients, ms} once the viewer's iframe is shown
};
window.studio = studio;

// ------------------------------------------------------------------ shared page state
const ctx = {
  studio,
  config: null,
  recordings: new Map(), // id -> RecordingInfo
  labels: [],
  library: studio.library,
  grid: null,
  player: null,
  timeline: null,
  nSteps: 33,
  listeners: { library: [], recordings: [], selection: [] },
};

function sliderValue(id) {
  return Number($(id).value);
}

/** The model parameters of the sliders and the method select. */
ctx.params = () => ({
  c: Math.round(sliderValue("c")),
  m: sliderValue("m"),
  m_proj: sliderValue("m_proj"),
  method: $("method").value,
});

/** {grasp, recording}: the selected grasp label and recording id ('' = all demonstrations). */
ctx.selection = () => ({ grasp: $("grasp").value, recording: $("recording").value });

/** The recording the player and classify use: the selected one, else the grasp's first. */
ctx.focusRecording = () => {
  const { grasp, recording } = ctx.selection();
  if (recording) return { id: recording, chosen: true };
  for (const [id, info] of ctx.recordings) if (info.label === grasp) return { id, chosen: false };
  return { id: null, chosen: false };
};

function showSliderValues() {
  $("c-value").textContent = String(Math.round(sliderValue("c")));
  $("m-value").textContent = sliderValue("m").toFixed(2);
  $("m_proj-value").textContent = sliderValue("m_proj").toFixed(2);
}

// ------------------------------------------------------------------ library
function paramsText(p) {
  if (!p) return "";
  return `c=${p.c}, m=${Number(p.m).toFixed(2)}, m_proj=${Number(p.m_proj).toFixed(2)}, ${p.method}`;
}

/** Record the session's library (its grasp labels and the parameters they were fitted with). */
let libraryShown = "";
ctx.setLibrary = (labels, params, warning = "") => {
  ctx.library = { labels: [...labels], params: params || ctx.library.params };
  studio.library = ctx.library;
  const key = JSON.stringify([labels, ctx.library.params, warning]);
  if (key === libraryShown) return; // a refit that changed nothing here: no DOM work
  libraryShown = key;
  const el = $("library-note");
  const n = labels.length;
  el.classList.toggle("warn", Boolean(warning));
  el.innerHTML = n === 0
    ? "empty: fit a grasp, or <b>Fit all grasps</b> to classify"
    : `<b>${n}</b> grasp${n === 1 ? "" : "s"} · ${esc(paramsText(ctx.library.params))}`
      + (warning ? `<br><span class="warn-text">${esc(warning)}</span>` : "");
  el.title = labels.join(", ");
  for (const fn of ctx.listeners.library) fn(ctx.library);
};

// ------------------------------------------------------------------ recordings and selection
function fillSelection() {
  const gsel = $("grasp");
  const rsel = $("recording");
  const oldG = gsel.value;
  const oldR = rsel.value;
  fillSelect(gsel, ctx.labels.map((l) => [l, l]));
  if (ctx.labels.includes(oldG)) gsel.value = oldG;
  const groups = new Map();
  for (const [id, info] of ctx.recordings) {
    if (!groups.has(info.label)) groups.set(info.label, []);
    groups.get(info.label).push([id, info]);
  }
  const frag = document.createDocumentFragment();
  frag.appendChild(new Option("all demonstrations of the grasp", ""));
  for (const label of ctx.labels) {
    const og = document.createElement("optgroup");
    og.label = label;
    for (const [id, info] of groups.get(label) || []) {
      og.appendChild(new Option(`${id}  (${info.subject}, ${info.duration.toFixed(2)} s)`, id));
    }
    frag.appendChild(og);
  }
  rsel.replaceChildren(frag);
  rsel.value = ctx.recordings.has(oldR) ? oldR : "";
  gsel.disabled = rsel.disabled = ctx.labels.length === 0;
  selectionNote();
}

function selectionNote() {
  const { grasp, recording } = ctx.selection();
  let n = 0;
  for (const info of ctx.recordings.values()) if (info.label === grasp) n += 1;
  $("selection-note").textContent = !grasp ? "no recordings in the dataset"
    : recording ? `fitting 1 demonstration of ${grasp}` : `fitting ${n} demonstrations of ${grasp}`;
}

ctx.refreshRecordings = async () => {
  const data = await api("/api/recordings");
  ctx.recordings = new Map(data.recordings.map((r) => [r.id, r]));
  ctx.labels = data.labels;
  fillSelection();
  dropStaleRecordings();
  for (const fn of ctx.listeners.recordings) fn(ctx);
  const bad = Object.keys(data.load_errors || {});
  return { count: data.recordings.length, skipped: bad };
};

// ------------------------------------------------------------------ fitting (coalesced)
const fit = { inFlight: false, pending: null, drawnKey: null };

function selectionKey() {
  const { grasp, recording } = ctx.selection();
  return recording ? `rec:${recording}` : `label:${grasp}`;
}

/**
 * Refit now, or, while a fit is in flight, remember that one is wanted (latest wins).
 * t0 is the time of the user's event (the redraw latency is measured from the oldest
 * input that the next redraw serves).
 */
ctx.requestFit = (trigger, t0 = performance.now()) => {
  if (!ctx.selection().grasp) return;
  if (fit.inFlight) {
    fit.pending = { trigger, t0: fit.pending ? fit.pending.t0 : t0, tLatest: t0 };
    return;
  }
  runFit({ trigger, t0, tLatest: t0 });
};

/** Force the next fit to send the originals again (a reloaded session, a new dataset). */
ctx.invalidateOriginals = () => { fit.drawnKey = null; };

function eventTime(ev) {
  const now = performance.now();
  return ev && ev.timeStamp > 0 && ev.timeStamp <= now ? ev.timeStamp : now;
}

function fitBody(includeOriginals) {
  const { grasp, recording } = ctx.selection();
  const body = { ...ctx.params(), grid: 200 };
  if (recording) body.recording_ids = [recording]; else body.label = grasp;
  body.include_originals = includeOriginals;
  // a slider refit of a paused hand draws fingertips only: the joint-angle model is fitted
  // (GET /api/models/{grasp}/joints) when the sliders rest and the hand takes the model
  body.include_joints = includeOriginals || !studio.ready || studio.player.playing;
  return body;
}

async function runFit(job) {
  fit.inFlight = true;
  const spinner = $("fit-busy");
  if (spinner.hidden) spinner.hidden = false;
  const key = selectionKey();
  const includeOriginals = key !== fit.drawnKey;
  const body = fitBody(includeOriginals);
  const tSend = performance.now();
  let resp = null;
  try {
    resp = await api("/api/fit", { json: body });
  } catch (exc) {
    showError(exc, "fit");
  }
  const tRecv = performance.now();
  fit.inFlight = false;
  const pending = fit.pending;
  fit.pending = null;
  if (!resp) {
    $("fit-busy").hidden = pending === null;
    if (pending) runFit(pending);
    return;
  }
  // assign the new data (synchronously), then let the next fit go while this one paints
  const plot = resp.plot;
  if (plot.originals) {
    ctx.grid.setOriginals(plot);
    fit.drawnKey = key;
  }
  const counts = ctx.grid.setModel(plot);
  if (pending) runFit(pending);
  const tApplied = performance.now();
  // the page's own DOM changes wait for the paint (they would force a style recalc inside
  // Bokeh's paint otherwise); done = two animation frames after the data and BokehJS painted
  await Promise.all([afterPaint(), ctx.grid.painted(Boolean(plot.originals))]);
  const done = performance.now();
  ctx.grid.markCentres(counts);
  if ($("fit-busy").hidden === fit.inFlight) $("fit-busy").hidden = !fit.inFlight;
  // at once on the first fit, on a loaded session and on a new selection (new originals)
  scheduleHandUpdate(resp, !studio.ready || job.trigger === "load" || Boolean(plot.originals));
  showSummary(resp, body, tRecv - tSend);
  ctx.setLibrary(resp.library, { c: body.c, m: body.m, m_proj: body.m_proj, method: body.method },
    resp.library_reset ? `parameters changed: the library was restarted with ${resp.label} only`
      + " (Fit all grasps to refit the others)" : "");
  studio.redraws += 1;
  studio.lastRedraw = {
    c: body.c,
    centres: counts,
    ms: done - job.t0,
    ms_latest: done - job.tLatest,
    fetch_ms: tRecv - tSend,
    queue_ms: tSend - job.tLatest,
    apply_ms: tApplied - tRecv,
    paint_ms: done - tApplied,
    trigger: job.trigger,
  };
  $("fit-time").textContent = `fit ${Math.round(tRecv - tSend)} ms · redraw ${Math.round(done - job.t0)} ms`;
  if (plot.originals) ctx.grid.measure(); // new ranges: re-read the frames
  if (!studio.ready) {
    studio.ready = true;
    setStatus(`Ready: ${ctx.recordings.size} recordings of ${ctx.labels.length} grasps`, "ok");
  } else if ($("status").classList.contains("error") && job.trigger !== "load") {
    setStatus(`refit ${resp.label}: ${paramsText(body)}`, "ok");
  }
}

/** How long the sliders must rest before a paused hand takes the refitted model [ms]. */
const HAND_SETTLE_MS = 250;
const hand = { timer: 0, resp: null, seq: 0 };

/**
 * The plots redraw on every refit; the 3D hand takes the new model when the sliders rest
 * (at once while it plays, on the first fit, and on a fit of a new selection or session).
 * Its software-rendered WebGL frame would otherwise compete with the plots for the CPU on
 * every step of a slider drag.
 */
function scheduleHandUpdate(resp, now) {
  hand.resp = resp;
  clearTimeout(hand.timer);
  if (now || studio.player.playing) {
    updateHand(resp);
    return;
  }
  hand.timer = setTimeout(() => {
    if (!fit.inFlight && fit.pending === null) updateHand(hand.resp);
    else scheduleHandUpdate(hand.resp, false);
  }, HAND_SETTLE_MS);
}

/** The model's joint angles to the player, fetched first when the fit left them out. */
async function updateHand(resp) {
  const seq = ++hand.seq;
  const plot = resp.plot;
  if (!plot.joints) {
    try {
      const got = await api(
        `/api/models/${encodeURIComponent(resp.label)}/joints?grid=${plot.grid.length}`,
      );
      plot.joints = got.joints;
      plot.duration_s = got.duration_s;
    } catch (exc) {
      showError(exc, "3D hand");
      return;
    }
    if (seq !== hand.seq) return; // a newer model is on its way to the hand
  }
  updatePlayerModel(resp);
}

function updatePlayerModel(resp) {
  const plot = resp.plot;
  const n = plot.steps.length;
  ctx.nSteps = n;
  ctx.player.setSteps(n);
  if (!plot.joints) {
    ctx.player.setNote("model", "the server sent no joint angles");
    return;
  }
  const duration = plot.duration_s > 0 ? plot.duration_s : 1.5;
  ctx.player.setSource("model", makeSource({
    name: `${resp.label} (c=${plot.time_centers[0].length}, ${duration.toFixed(2)} s)`,
    label: resp.label,
    xs: plot.grid,
    rows: plot.joints,
    duration,
    tOf: (x) => ((x - 1) / (n - 1)) * duration,
  }));
}

function showSummary(resp, body, ms) {
  const s = resp.summary || {};
  const err = s.fingertip_rms_mm || {};
  const parts = Object.entries(err).map(([f, v]) => `${esc(f)} <b>${Number(v).toFixed(2)}</b>`);
  const demos = s.demonstrations !== undefined ? `${s.demonstrations} demo${s.demonstrations === 1 ? "" : "s"}` : "";
  $("summary-errors").innerHTML = `<span class="lbl">${esc(resp.label)}</span> ${demos} · `
    + `RMS error [mm] ${parts.join(" ")}`
    + `${s.converged === false ? ' · <span class="warn-text">not converged</span>' : ""}`;
  $("fit-time").textContent = `fit ${Math.round(ms)} ms`;
  const tc = s.time_centers || resp.plot.time_centers;
  if (tc && tc.length) {
    const c = tc[0].length;
    const mean = Array.from({ length: c }, (_, i) => tc.reduce((a, row) => a + row[i], 0) / tc.length);
    const el = $("summary-centres-text");
    el.textContent = `time centres (c=${c}, mean of fingers): ${mean.map((v) => v.toFixed(1)).join(" ")}`;
    el.title = tc.map((row, f) => `${(resp.plot.fingers || [])[f] || f}: ${row.map((v) => v.toFixed(2)).join(", ")}`).join("\n");
  }
}

// ------------------------------------------------------------------ fit all grasps
async function fitAll() {
  const btn = $("fit-all");
  const bar = $("fit-all-progress");
  const note = $("fit-all-note");
  const p = ctx.params();
  await withBusy(btn, "fit all", async () => {
    bar.hidden = false;
    note.textContent = `fitting every grasp with ${paramsText(p)}…`;
    setStatus("Fitting every grasp of the dataset…", "busy");
    try {
      const resp = await api("/api/fit/all", { json: p });
      ctx.setLibrary(resp.library, p);
      note.textContent = `${resp.fitted} grasps fitted in ${Number(resp.seconds).toFixed(2)} s`;
      setStatus(`Library: ${resp.library.length} grasps fitted in ${Number(resp.seconds).toFixed(2)} s`, "ok");
    } catch (exc) {
      note.textContent = "fitting failed";
      throw exc;
    } finally {
      bar.hidden = true;
    }
  });
}

// ------------------------------------------------------------------ page parameters (sessions)
ctx.pageParams = () => ({
  ...ctx.params(),
  grasp: $("grasp").value,
  recording: $("recording").value,
  norm: $("classify-norm").value,
  merge: $("classify-merge").value,
  speed: Number($("speed").value),
  mode: $("mode").value,
  replay_grasp: $("replay-grasp").value,
});

function setIfOffered(select, value) {
  if (value === undefined || value === null) return;
  const v = String(value);
  if ([...select.options].some((o) => o.value === v)) select.value = v;
}

/** The server's accepted range of a slider's parameter (/api/config `limits`), or null. */
function limitsOf(id) {
  const lim = ctx.config && ctx.config.limits ? ctx.config.limits[id] : null;
  return Array.isArray(lim) && lim.length === 2 ? [Number(lim[0]), Number(lim[1])] : null;
}

/**
 * Set a slider to a value. A value outside the slider's range widens the range to include
 * it (the server's limits still apply); a value outside the server's limits is clamped to
 * them. Returns a note for the user about what was done ("" when the value fitted).
 */
function setSlider(id, value) {
  const el = $(id);
  if (value === undefined || value === null || !Number.isFinite(Number(value))) return "";
  let v = id === "c" ? Math.round(Number(value)) : Number(value);
  let note = "";
  const lim = limitsOf(id);
  // m and m_proj must be strictly above their lower bound (1): a value at or below it
  // becomes one slider step above it
  const open = id !== "c";
  if (lim && (v < lim[0] || (open && v === lim[0]) || v > lim[1])) {
    const clamped = v > lim[1] ? lim[1] : open ? lim[0] + 0.05 : lim[0];
    const range = id === "c" ? `${lim[0]}..${lim[1]}` : `(${lim[0]}, ${lim[1]}]`;
    note = `${id}=${v} is outside the server's limits ${range}: using ${clamped}`;
    v = clamped;
  }
  const base = Number(el.min); // the slider's step grid: base + k * step
  if (v < Number(el.min) || v > Number(el.max)) {
    el.min = String(Math.min(v, Number(el.min)));
    el.max = String(Math.max(v, Number(el.max)));
    note = note || `${id}=${v} is beyond the slider's usual range: widened it to ${el.min}..${el.max}`;
  }
  // a range input snaps its value to min + k * step: a value off the grid needs a free step
  // (a widened min off the grid too, or every later value would snap to the new grid)
  const step = Number(el.step);
  const k = (v - base) / step;
  if (step > 0 && Math.abs(k - Math.round(k)) > 1e-6) el.step = "any";
  el.value = String(v);
  return note;
}

/**
 * Restore the page from saved parameters (a loaded session) and refit.
 * Returns notes about slider values that needed a wider range or were clamped.
 */
ctx.restore = (p, libraryLabels) => {
  const notes = ["c", "m", "m_proj"].map((id) => setSlider(id, p[id])).filter(Boolean);
  setIfOffered($("method"), p.method);
  showSliderValues();
  setIfOffered($("grasp"), p.grasp);
  if (p.recording && ctx.recordings.has(p.recording)) {
    $("recording").value = p.recording;
    $("grasp").value = ctx.recordings.get(p.recording).label;
  } else {
    $("recording").value = "";
  }
  selectionNote();
  for (const fn of ctx.listeners.selection) fn(ctx);
  setIfOffered($("classify-norm"), p.norm);
  setIfOffered($("classify-merge"), p.merge);
  setIfOffered($("speed"), p.speed);
  $("speed").dispatchEvent(new Event("change"));
  if (libraryLabels) ctx.setLibrary(libraryLabels, { c: p.c, m: p.m, m_proj: p.m_proj, method: p.method });
  setIfOffered($("replay-grasp"), p.replay_grasp);
  if (p.mode) ctx.player.setMode(["model", "recording", "replay"].includes(p.mode) ? p.mode : "model");
  ctx.invalidateOriginals();
  ctx.requestFit("load");
  return notes;
};

// ------------------------------------------------------------------ the recording player source
/** The recordings fetched for the player, least recently used first (at most RECORDING_CACHE). */
const RECORDING_CACHE = 8;
const recordingCache = new Map();

function cachedRecording(id) {
  const rec = recordingCache.get(id);
  if (rec) { recordingCache.delete(id); recordingCache.set(id, rec); } // now the most recent
  return rec;
}

function cacheRecording(id, rec) {
  recordingCache.delete(id);
  recordingCache.set(id, rec);
  while (recordingCache.size > RECORDING_CACHE) recordingCache.delete(recordingCache.keys().next().value);
}

/**
 * After the recordings list was reloaded: forget the fetched recordings that are gone or
 * changed (a delete and re-upload under the same id changes their sample count or duration),
 * and reload the player's recording if it was one of them.
 */
function dropStaleRecordings() {
  const stale = (id, rec) => {
    const info = ctx.recordings.get(id);
    return !info || info.samples !== rec.samples || Math.abs(info.duration - rec.duration) > 1e-9;
  };
  for (const [id, rec] of [...recordingCache]) if (stale(id, rec)) recordingCache.delete(id);
  const cur = ctx.player && ctx.player.sources.recording;
  if (cur && cur.id && (!ctx.recordings.has(cur.id) || stale(cur.id, cur.info))) {
    ctx.player.setSource("recording", null, "the recording changed: reloading");
    if (ctx.player.state.mode === "recording") loadRecordingSource();
  }
}

async function loadRecordingSource() {
  const { id, chosen } = ctx.focusRecording();
  if (!id) { ctx.player.setSource("recording", null, "no recording"); return; }
  const cur = ctx.player.sources.recording;
  if (cur && cur.id === id) return;
  ctx.player.setSource("recording", null, `loading ${id}…`);
  try {
    let rec = cachedRecording(id);
    if (!rec) {
      rec = await api(`/api/recordings/${encodeURIComponent(id)}?fingertips=false`);
      cacheRecording(id, rec);
    }
    if (ctx.focusRecording().id !== id) return; // the selection moved on meanwhile
    const n = ctx.nSteps;
    const t = rec.t || [];
    const t0 = t[0];
    const span = t.length >= 2 ? t[t.length - 1] - t0 : 0;
    if (!(span > 0)) {
      const why = t.length < 2 ? `${t.length} sample${t.length === 1 ? "" : "s"}` : "no time span";
      ctx.player.setSource("recording", null, `${id} has ${why}: nothing to play`);
      setStatus(`Cannot play recording ${id}: it has ${why}`, "error");
      return;
    }
    const xs = new Float64Array(t.length);
    for (let i = 0; i < t.length; i++) xs[i] = 1 + ((t[i] - t0) / span) * (n - 1);
    const src = makeSource({
      name: `${id}${chosen ? "" : " (first demo of the grasp)"} · ${span.toFixed(2)} s`,
      label: rec.label, xs, rows: rec.q, duration: span,
      tOf: (x) => ((x - 1) / (n - 1)) * span,
    });
    src.id = id;
    src.info = { samples: rec.samples, duration: rec.duration };
    ctx.player.setSource("recording", src);
  } catch (exc) {
    ctx.player.setSource("recording", null, "could not load the recording");
    showError(exc, `recording ${id}`);
  }
}

// ------------------------------------------------------------------ the viewer
const REVEAL_POLL_MS = 250;
const REVEAL_SETTLE_MS = 800; // the client applies its theme, panel and camera (~0.2-0.4 s here)
const REVEAL_GIVE_UP_MS = 20000;

/**
 * Uncover the iframe once this tab's viser client has connected (the server then sends it the
 * theme, the minimised panel and the framed camera), so viser's own start-up screen (server
 * controls, "Inactive") is not flashed. After REVEAL_GIVE_UP_MS it is shown whatever its state.
 * The iframe is covered by the note, not made transparent: Chromium stops rendering an
 * invisible iframe, and viser would apply its messages only once shown.
 */
async function revealWhenConnected(note) {
  const t0 = performance.now();
  let clients = 0;
  while (performance.now() - t0 < REVEAL_GIVE_UP_MS) {
    try {
      clients = (await api("/api/viewer")).clients;
      if (clients >= 1) break;
    } catch (_) { /* the server is busy or restarting: ask again */ }
    await new Promise((resolve) => setTimeout(resolve, REVEAL_POLL_MS));
  }
  await new Promise((resolve) => setTimeout(resolve, REVEAL_SETTLE_MS));
  note.classList.remove("cover");
  if (note.textContent === "Loading the 3D hand…") note.hidden = true;
  studio.viewerShown = { clients, ms: performance.now() - t0 };
}

async function initViewer() {
  const note = $("viewer-note");
  const frame = $("viewer");
  const wsState = $("ws-state");
  const enabled = ctx.config && ctx.config.viewer && ctx.config.viewer.enabled;
  if (!enabled) {
    note.innerHTML = "The 3D hand viewer is off on this server.<br>"
      + "<span class=\"muted\">The plots and the player still work; run <code>studio serve</code> without"
      + " <code>--no-viewer</code> to see the hand.</span>";
    note.hidden = false;
    frame.classList.add("off");
    wsState.title = "no viewer";
    return;
  }
  let info;
  try {
    info = await api("/api/viewer");
  } catch (exc) {
    note.textContent = `The 3D viewer is not available (${exc.message}).`;
    return;
  }
  if (!info.enabled || !info.url) {
    note.textContent = "The 3D hand viewer is off on this server.";
    frame.classList.add("off");
    return;
  }
  frame.classList.remove("off");
  note.textContent = "Loading the 3D hand…";
  note.classList.add("cover");
  note.hidden = false;
  frame.src = info.url;
  revealWhenConnected(note);
  $("viewer-link").innerHTML = `<a href="${esc(info.url)}" target="_blank" rel="noopener">open</a>`;
  const proto = location.protocol === "https:" ? "wss" : "ws";
  const url = `${proto}://${location.host}/api/viewer/ws?session=${encodeURIComponent(session)}`;
  const sock = new ViewerSocket(url, (state, detail) => {
    wsState.className = `ws-state ${state === "open" ? "on" : state === "connecting" ? "wait" : "off"}`;
    wsState.title = `viewer socket: ${state}${detail ? ` (${detail})` : ""}`;
    if (state === "refused") {
      note.textContent = `The 3D viewer refused the connection: ${detail}`;
      note.hidden = false;
    }
  });
  let lastWsError = "";
  sock.onError = (msg) => {
    if (msg !== lastWsError) setStatus(`3D viewer: ${msg}`, "error");
    lastWsError = msg;
  };
  ctx.player.attachSocket(sock);
  sock.connect();
}

// ------------------------------------------------------------------ layout
function plotSize() {
  const box = $("plots").getBoundingClientRect();
  const width = Math.max(box.width, 480);
  const height = Math.max(window.innerHeight - box.top - 12, 520);
  const fw = Math.floor((width - 26 - 3 * (BORDER.left + BORDER.right) - 3 * 4) / 3);
  const fh = Math.floor((height - 24 - 5 * (BORDER.top + BORDER.bottom + 8)) / 5);
  return { frameWidth: Math.min(Math.max(fw, 140), 340), frameHeight: Math.min(Math.max(fh, 78), 200) };
}

function initTabs() {
  for (const tab of document.querySelectorAll(".tab")) {
    tab.addEventListener("click", () => {
      for (const t of document.querySelectorAll(".tab")) t.classList.toggle("active", t === tab);
      for (const p of document.querySelectorAll(".panel")) {
        p.classList.toggle("active", p.dataset.panel === tab.dataset.tab);
      }
    });
  }
}

function initControls() {
  for (const id of ["c", "m", "m_proj"]) {
    $(id).addEventListener("input", (ev) => {
      const t0 = eventTime(ev);
      showSliderValues();
      ctx.requestFit(id, t0);
    });
  }
  $("method").addEventListener("change", (ev) => ctx.requestFit("method", eventTime(ev)));
  $("grasp").addEventListener("change", (ev) => {
    $("recording").value = "";
    selectionNote();
    ctx.requestFit("grasp", eventTime(ev));
    if (ctx.player.state.mode === "recording") loadRecordingSource();
  });
  $("recording").addEventListener("change", (ev) => {
    const id = $("recording").value;
    if (id && ctx.recordings.has(id)) $("grasp").value = ctx.recordings.get(id).label;
    selectionNote();
    ctx.requestFit("recording", eventTime(ev));
    if (ctx.player.state.mode === "recording") loadRecordingSource();
  });
  $("fit-all").addEventListener("click", fitAll);
}

/** The sliders' usual ranges (for a usable drag); a restored value may widen them. */
const SLIDER_RANGE = { c: [2, 20], m: [1.1, 4], m_proj: [1.1, 4] };

function applyConfig(cfg) {
  const d = cfg.defaults || {};
  for (const [id, [lo, hi]] of Object.entries(SLIDER_RANGE)) {
    const lim = limitsOf(id) || [lo, hi];
    const a = Math.max(lo, lim[0]);
    const b = Math.min(hi, lim[1]);
    const [min, max] = a < b ? [a, b] : lim; // the usual range within the server's limits
    $(id).min = String(min);
    $(id).max = String(max);
  }
  const notes = [setSlider("c", d.c ?? 10), setSlider("m", d.m ?? 2), setSlider("m_proj", d.m_proj ?? 2)];
  if (notes.some(Boolean)) console.warn(`/api/config defaults: ${notes.filter(Boolean).join("; ")}`);
  if (cfg.methods && cfg.methods.length) {
    const names = { fce: "fce (fuzzy c-elliptotypes)", gk: "gk (Gustafson-Kessel)", fcm: "fcm (fuzzy c-means)" };
    fillSelect($("method"), cfg.methods.map((m) => [m, names[m] || m]), false);
  }
  setIfOffered($("method"), d.method || "fce");
  if (d.n_steps) ctx.nSteps = d.n_steps;
  showSliderValues();
}

// ------------------------------------------------------------------ start-up
async function main() {
  setStatus("Loading…", "busy");
  initTabs();
  if (!window.Bokeh || !window.Bokeh.Plotting) {
    setStatus("BokehJS did not load (/vendor/bokeh.min.js, /vendor/bokeh-api.min.js): the plots cannot be drawn", "error");
    return;
  }
  if (Bokeh.set_log_level) Bokeh.set_log_level("warn");
  ctx.grid = new PlotGrid($("plots"), plotSize());
  ctx.timeline = new ReplayTimeline($("replay-plot"));
  ctx.player = new Player({
    state: studio.player,
    onCursor: (x) => ctx.grid.moveCursor(x),
    onReplayTime: (t) => ctx.timeline.moveCursor(t),
    els: {
      scrub: $("scrub"), marks: $("scrub-marks"), readout: $("player-readout"), source: $("player-source"),
      forward: $("play-forward"), backward: $("play-backward"), pause: $("pause"), speed: $("speed"), mode: $("mode"),
    },
  });
  ctx.player.onModeChange = (mode) => { if (mode === "recording") loadRecordingSource(); };
  initControls();

  let cfg;
  let models;
  try {
    [cfg, models] = await Promise.all([
      api("/api/config"),
      api("/api/models").catch(() => null),
      ctx.refreshRecordings(),
      ctx.grid.build(),
    ]);
  } catch (exc) {
    showError(exc, "start-up");
    $("plots").classList.remove("loading");
    return;
  }
  ctx.config = cfg;
  applyConfig(cfg);
  initClassify(ctx);
  initReplay(ctx);
  initUpload(ctx);
  initSessions(ctx);
  if (models && models.grasps) {
    const mp = models.params && models.params.model ? models.params.model : {};
    ctx.setLibrary(models.grasps.map((g) => g.label), mp.n_clusters
      ? { c: mp.n_clusters, m: mp.m, m_proj: mp.m_proj, method: mp.method } : null);
  } else {
    ctx.setLibrary([], null);
  }
  initViewer();
  if (!ctx.labels.length) {
    setStatus("The dataset has no recordings: upload some in the Upload tab", "info");
    return;
  }
  setStatus(`Fitting ${ctx.selection().grasp}…`, "busy");
  ctx.requestFit("start");
}

main().catch((exc) => showError(exc, "start-up"));

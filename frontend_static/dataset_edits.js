// Putting the data right: ask the label and subject of uploaded files that carry none (or read
// them from the file names by a rule), and relabel, rename or delete (with undo) a recording.

import { api, ApiError, setStatus, withBusy } from "./api.js";
import { CONTROL_HELP } from "./help.js";

const $ = (id) => document.getElementById(id);
const MAX_TEXT = 80; // characters of a label or subject, as the server allows
const MAX_INDEX = 9999; // the largest demonstration number the upload form takes
const CONTROL_RE = /[\u0000-\u001f\u007f]/;
const ID_RE = /^[A-Za-z0-9][A-Za-z0-9._-]{0,79}$/;
const RULE_PARTS = ["label", "subject", "n"];
const TOAST_MS = 60000; // the undo offer stays a minute (or until dismissed, or the next delete)

/** Why a label or subject is unusable ("" when fine); `needed`: an empty one is wrong too. */
export function textProblem(value, what, needed) {
  const v = String(value).trim();
  if (!v) return needed ? `${what} is empty` : "";
  if (v.length > MAX_TEXT) return `${what} has ${v.length} characters (at most ${MAX_TEXT})`;
  if (CONTROL_RE.test(v)) return `${what} holds a line break or a tab`;
  return "";
}

const escapeRe = (s) => s.replace(/[.*+?^${}()|[\]\\]/g, "\\$&");

/**
 * A file-name rule such as "{label}_{subject}_{n}" made ready to read names: {label} and
 * {subject} stand for any text, {n} for the demonstration's number; the rest must be as
 * written. Throws an Error saying what is wrong with the rule.
 */
export function parseRule(rule) {
  const parts = [];
  const names = [];
  const re = /\{([^{}]*)\}/g;
  let last = 0;
  let m;
  while ((m = re.exec(rule))) {
    parts.push(escapeRe(rule.slice(last, m.index)));
    const name = m[1].trim();
    if (!RULE_PARTS.includes(name)) throw new Error(`the rule has an unknown part {${m[1]}}: use {label}, {subject} and {n}`);
    if (names.includes(name)) throw new Error(`the rule names {${name}} twice`);
    names.push(name);
    parts.push(name === "n" ? "(\\d+)" : "(.+?)");
    last = re.lastIndex;
  }
  parts.push(escapeRe(rule.slice(last)));
  if (!names.includes("label") && !names.includes("subject")) {
    throw new Error("the rule names neither {label} nor {subject}, e.g. {label}_{subject}_{n}");
  }
  return { re: new RegExp(`^${parts.join("")}$`), names };
}

/** {label, subject, n} read from a file's name (without its extension), or null. */
export function readName(rule, fileName) {
  const stem = fileName.replace(/\.[^.]*$/, "");
  const m = rule.re.exec(stem);
  if (!m) return null;
  const out = {};
  rule.names.forEach((name, i) => { out[name] = m[i + 1]; });
  return out;
}

/**
 * Show the modal ``dlg`` until it is finished. ``setup({on, finish})`` wires its controls
 * (listeners added with ``on`` go when it finishes) and may return what to do once it is
 * shown (e.g. focus a field); Escape and the button ``cancelId`` finish it with null.
 * Resolves with the value passed to ``finish``.
 */
function runDialog(dlg, cancelId, setup) {
  return new Promise((resolve) => {
    const stop = new AbortController();
    const on = (el, type, fn) => el.addEventListener(type, fn, { signal: stop.signal });
    const finish = (value) => {
      stop.abort();
      if (dlg.open) dlg.close();
      resolve(value);
    };
    on(dlg, "cancel", (ev) => { ev.preventDefault(); finish(null); }); // Escape
    on($(cancelId), "click", () => finish(null));
    const shown = setup({ on, finish });
    dlg.showModal();
    if (shown) shown();
  });
}

function markInvalid(input, problem) {
  if (problem) input.setAttribute("aria-invalid", "true");
  else input.removeAttribute("aria-invalid");
}

/** One row of the ask dialog: the file's name and its label and subject boxes. */
function askRow(file, i, label, subject) {
  const tr = document.createElement("tr");
  const name = document.createElement("td");
  name.className = "file mono";
  name.textContent = file.name;
  const box = (kind, value, what) => {
    const input = document.createElement("input");
    Object.assign(input, { type: "text", maxLength: MAX_TEXT, autocomplete: "off", value, id: `upload-ask-${kind}-${i}` });
    input.setAttribute("aria-label", `${what} of ${file.name}`);
    input.title = kind === "label" ? "The grasp this file shows (needed)" : "Who made the recording (else 'unknown')";
    const td = document.createElement("td");
    td.append(input);
    return [td, input];
  };
  const [labelCell, labelBox] = box("label", label, "Grasp label");
  const [subjectCell, subjectBox] = box("subject", subject, "Subject");
  tr.append(name, labelCell, subjectCell);
  return { tr, name: file.name, label: labelBox, subject: subjectBox, n: null };
}

/**
 * Ask the grasp label and subject of `files` (Files that carry none) in the #upload-ask
 * dialog: per file, the same for all, or read from the names by a rule. `given` ({label,
 * subject}) fills every file first. Resolves to [{label, subject, n}] in the order of
 * `files` (n: the number a rule read, else null), or null when the user cancels.
 */
export function askUploadLabels(files, given = {}) {
  const dlg = $("upload-ask");
  const error = $("upload-ask-error");
  const rule = $("upload-ask-rule");
  const allLabel = $("upload-ask-all-label");
  const allSubject = $("upload-ask-all-subject");
  allLabel.value = given.label || "";
  allSubject.value = given.subject || "";
  const rows = files.map((f, i) => askRow(f, i, allLabel.value, allSubject.value));
  $("upload-ask-rows").replaceChildren(...rows.map((r) => r.tr));
  error.textContent = "";
  $("upload-ask-title").textContent = files.length === 1
    ? "Which grasp does this file show?" : `Which grasps do these ${files.length} files show?`;

  const applyRule = () => {
    const text = rule.value.trim();
    for (const r of rows) r.tr.classList.remove("nomatch");
    if (!text) { markInvalid(rule, ""); error.textContent = ""; return; }
    let parsed;
    try {
      parsed = parseRule(text);
    } catch (exc) {
      markInvalid(rule, exc.message);
      error.textContent = exc.message;
      return;
    }
    markInvalid(rule, "");
    const missed = [];
    for (const r of rows) {
      const got = readName(parsed, r.name);
      r.tr.classList.toggle("nomatch", !got);
      r.n = got && got.n !== undefined ? Number(got.n) : null;
      if (!got) { missed.push(r.name); continue; }
      if (got.label !== undefined) { r.label.value = got.label; markInvalid(r.label, ""); }
      if (got.subject !== undefined) { r.subject.value = got.subject; markInvalid(r.subject, ""); }
    }
    error.textContent = missed.length ? `${missed.length === 1 ? "1 file name does" : `${missed.length} file names do`} `
      + `not follow the rule (${missed.slice(0, 3).join(", ")}${missed.length > 3 ? ", …" : ""}): fill those in by hand` : "";
  };

  /** The answers, or null after marking the boxes that are wrong and saying why. */
  const validate = () => {
    const problems = [];
    let first = null;
    for (const r of rows) {
      const pl = textProblem(r.label.value, `${r.name}: the grasp label`, true);
      const ps = textProblem(r.subject.value, `${r.name}: the subject`, false);
      markInvalid(r.label, pl);
      markInvalid(r.subject, ps);
      if (r.n !== null && r.n > MAX_INDEX) problems.push(`${r.name}: demonstration number ${r.n} is over ${MAX_INDEX}`);
      for (const [p, box] of [[pl, r.label], [ps, r.subject]]) {
        if (!p) continue;
        problems.push(p);
        first = first || box;
      }
    }
    if (!problems.length) return rows.map((r) => ({ label: r.label.value.trim(), subject: r.subject.value.trim(), n: r.n }));
    error.textContent = problems.length === 1 ? problems[0] : `${problems[0]} (and ${problems.length - 1} more to put right)`;
    (first || rule).focus();
    return null;
  };

  return runDialog(dlg, "upload-ask-cancel", ({ on, finish }) => {
    on($("upload-ask-form"), "submit", (ev) => {
      ev.preventDefault();
      const got = validate();
      if (got) finish(got);
    });
    on(rule, "input", applyRule);
    const fillAll = (src, key) => on(src, "input", () => {
      for (const r of rows) { r[key].value = src.value; markInvalid(r[key], ""); }
    });
    fillAll(allLabel, "label");
    fillAll(allSubject, "subject");
    if (rule.value.trim()) applyRule();
    return () => (rows.find((r) => !r.label.value.trim()) || rows[0]).label.focus();
  });
}

// ------------------------------------------------------------------ relabel, rename, delete
/**
 * The #rec-dialog for one recording: mode "label" (label and subject) or "name". `send(body)`
 * makes the change; its error is shown in the dialog, which stays open to put it right.
 * Resolves to send's answer, or null when cancelled (or nothing changed).
 */
function recordingDialog(mode, id, info, taken, send) {
  const dlg = $("rec-dialog");
  const error = $("rec-dialog-error");
  const fields = { label: $("rec-label"), subject: $("rec-subject"), name: $("rec-name") };
  $("rec-fields-label").hidden = mode !== "label";
  $("rec-fields-name").hidden = mode !== "name";
  $("rec-dialog-title").textContent = mode === "label" ? "Relabel the recording" : "Rename the recording";
  $("rec-dialog-what").textContent = `${id} · now ${info.label} by ${info.subject}`;
  fields.label.value = info.label;
  fields.subject.value = info.subject;
  fields.name.value = id;
  for (const box of Object.values(fields)) markInvalid(box, "");
  error.textContent = "";

  const body = () => {
    if (mode === "name") {
      const name = fields.name.value.trim();
      const problem = !ID_RE.test(name) ? "the name may hold 1-80 letters, digits, '.', '_' and '-', starting with a letter or digit"
        : name !== id && taken(name) ? `a recording named ${name} is in the dataset already: choose another name` : "";
      markInvalid(fields.name, problem);
      if (problem) { error.textContent = problem; fields.name.focus(); return undefined; }
      return name === id ? null : { id: name };
    }
    const pl = textProblem(fields.label.value, "the grasp label", true);
    const ps = textProblem(fields.subject.value, "the subject", true);
    markInvalid(fields.label, pl);
    markInvalid(fields.subject, ps);
    if (pl || ps) { error.textContent = pl || ps; (pl ? fields.label : fields.subject).focus(); return undefined; }
    const label = fields.label.value.trim();
    const subject = fields.subject.value.trim();
    return label === info.label && subject === info.subject ? null : { label, subject };
  };

  return runDialog(dlg, "rec-dialog-cancel", ({ on, finish }) => {
    const ok = $("rec-dialog-ok");
    on($("rec-form"), "submit", async (ev) => {
      ev.preventDefault();
      const change = body();
      if (change === undefined || ok.disabled) return;
      if (change === null) { finish(null); return; }
      ok.disabled = true;
      try {
        finish(await send(change));
      } catch (exc) {
        error.textContent = exc instanceof ApiError ? exc.message : String(exc.message || exc);
        (mode === "name" ? fields.name : fields.label).focus();
      } finally {
        ok.disabled = false;
      }
    });
    return () => {
      const first = mode === "name" ? fields.name : fields.label;
      first.focus();
      first.select();
    };
  });
}

/** The Recording list's Relabel, Rename and Delete buttons, and the toast that undoes a delete. */
export function initRecordingEdits(ctx) {
  const buttons = [$("rec-relabel"), $("rec-rename"), $("rec-delete")];
  const toast = { el: $("toast"), text: $("toast-text"), undo: $("toast-undo"), timer: 0, pending: null };
  const studio = ctx.studio;
  studio.lastDataChange = null;

  const sync = () => {
    const id = ctx.selection().recording;
    for (const b of buttons) {
      b.disabled = !id;
      b.title = `${CONTROL_HELP[b.id]}${id ? ` (${id})` : ". Pick one recording under Recording first"}`;
    }
  };
  $("recording").addEventListener("change", sync);
  $("grasp").addEventListener("change", sync);
  ctx.listeners.recordings.push(sync);
  ctx.listeners.selection.push(sync);
  sync();

  /** The dataset changed: reload the lists, select `id` (else the grasp's demonstrations), refit. */
  const changed = async (action, id, grasp, extra = {}) => {
    await ctx.refreshRecordings();
    ctx.invalidateOriginals(); // the selected grasp's demonstrations may differ now
    ctx.selectRecording(id, grasp);
    studio.lastDataChange = { action, id, at: Date.now(), ...extra };
  };

  const edit = async (mode) => {
    const id = ctx.selection().recording;
    const info = id && ctx.recordings.get(id);
    if (!info) return;
    const res = await recordingDialog(mode, id, info, (name) => ctx.recordings.has(name),
      (body) => api(`/api/recordings/${encodeURIComponent(id)}`, { method: "PATCH", json: body }));
    if (!res) { $("recording").focus(); return; }
    const rec = res.recording;
    await changed(mode === "name" ? "rename" : "relabel", rec.id, rec.label, { from: id, changed: res.changed });
    const what = mode === "name" ? `Renamed ${id} to ${rec.id}`
      : `Relabelled ${rec.id}: ${res.previous.label} by ${res.previous.subject} → ${rec.label} by ${rec.subject}`;
    setStatus(`${what}${res.library_fitted_on.length ? ` · ${res.note}` : ""}`, "ok");
    $("recording").focus();
  };

  const hideToast = (refocus) => {
    clearTimeout(toast.timer);
    toast.el.hidden = true;
    toast.pending = null;
    if (refocus) $("recording").focus();
  };

  const remove = async () => {
    const id = ctx.selection().recording;
    const info = id && ctx.recordings.get(id);
    if (!info) return;
    const res = await api(`/api/recordings/${encodeURIComponent(id)}`, { method: "DELETE" });
    await changed("delete", "", info.label, { deleted: id });
    const fitted = res.library_fitted_on || [];
    toast.pending = { token: res.undo, id };
    toast.text.textContent = `Deleted ${id} (${info.label}).`;
    toast.undo.setAttribute("aria-label", `Undo: put ${id} back`);
    toast.el.hidden = false;
    clearTimeout(toast.timer);
    toast.timer = setTimeout(() => hideToast(false), TOAST_MS);
    setStatus(`Deleted ${id} from the dataset${fitted.length ? ` · the library's model of ${fitted.join(", ")} `
      + "was fitted on it and stays as it is until refitted" : ""} · Undo puts it back`, "ok");
    toast.undo.focus(); // the Delete button is gone with the selection: the next step is at hand
  };

  const undo = async () => {
    const pending = toast.pending;
    if (!pending) return;
    const res = await api(`/api/recordings/deleted/${encodeURIComponent(pending.token)}/restore`, { method: "POST" });
    hideToast(false);
    const rec = res.restored;
    await changed("restore", rec.id, rec.label);
    setStatus(`Put ${rec.id} (${rec.label}) back in the dataset, as it was`, "ok");
    $("recording").focus();
  };

  $("rec-relabel").addEventListener("click", () => withBusy($("rec-relabel"), "relabel", () => edit("label")).then(sync));
  $("rec-rename").addEventListener("click", () => withBusy($("rec-rename"), "rename", () => edit("name")).then(sync));
  $("rec-delete").addEventListener("click", () => withBusy($("rec-delete"), "delete", remove).then(sync));
  toast.undo.addEventListener("click", () => withBusy(toast.undo, "undo", undo));
  $("toast-close").addEventListener("click", () => hideToast(true));
  return { sync };
}

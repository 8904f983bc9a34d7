// Wheels flagged by the fleet's cross-calibration (issue 18), on the supervisor map: a
// panel listing them with their bias, gain and pairs and the correction accepted for each,
// and a mark on each flagged truck's marker and list entry. Admins accept the fleet's
// correction of a flagged wheel (over the panel's window) or withdraw it from here; the
// server checks the role again. map.js says when it has drawn the trucks ("fm:trucks-drawn").
import { api, config, qs } from "./api.js";
import { paths } from "./paths.js";
import { escapeHtml, fmtTime } from "./common.js";

/** The fit wants days of passes, not the map's shift: the last 7 days, every 5 minutes. */
const WINDOW_DAYS = 7;
const REFRESH_S = 300;

const $ = (id) => document.getElementById(id);
const isAdmin = config.user?.role === "admin";
let flagged = [];
/** The window the flags were fitted over: an accepted correction is the fit of the same. */
let fitted = null;
/** truck id → its active correction (server/services/wheel_corrections.py:active). */
let corrections = new Map();
/** truck id → the last message of an accept/withdraw there (kept across redraws). */
const notes = new Map();

function describe(w) {
  const sign = w.bias_mu >= 0 ? "+" : "−";
  return `bias ${sign}${Math.abs(w.bias_mu).toFixed(3)} μ · gain ${w.gain.toFixed(3)} · ${w.pairs} pairs`;
}

/** The active correction per truck: its newest one not withdrawn (history is newest first). */
function activeCorrections(history) {
  const active = new Map();
  for (const c of history) {
    if (!c.revoked_at && !active.has(c.truck_id)) active.set(c.truck_id, c);
  }
  return active;
}

function correctionText(w, c) {
  if (!c) return "No correction accepted.";
  const sign = c.offset_mu >= 0 ? "+" : "−";
  const what = `gain ${c.gain.toFixed(3)}, offset ${sign}${Math.abs(c.offset_mu).toFixed(3)} μ`;
  const who = `accepted by ${c.accepted_by}, ${fmtTime(c.accepted_at)}`;
  if (w.calibration_id === c.calibration_id) {
    return `Still drifts with correction ${c.calibration_id} applied (${what}; ${who}).`;
  }
  return `Correction accepted: calibration id ${c.calibration_id} (${what}; ${who}). ` +
    "The truck applies it with its next route package.";
}

function actionButton(label, cls, onClick) {
  const b = document.createElement("button");
  b.type = "button";
  b.className = cls;
  b.textContent = label;
  b.addEventListener("click", onClick);
  return b;
}

function drawPanel() {
  const list = $("wheel-flags");
  const none = $("wheel-flags-none");
  if (!list) return;
  list.innerHTML = "";
  for (const w of flagged) {
    const c = corrections.get(w.truck_id);
    const li = document.createElement("li");
    li.dataset.truck = String(w.truck_id);
    li.dataset.correction = c ? c.calibration_id : "";
    li.innerHTML = `<span class="title">${escapeHtml(w.truck_name)}</span>
      <span class="muted">${escapeHtml(describe(w))}</span>
      <span class="muted">${escapeHtml(w.reasons.join("; "))}</span>
      <span class="wheel-correction">${escapeHtml(correctionText(w, c))}</span>`;
    if (isAdmin) {
      const actions = document.createElement("span");
      actions.className = "wheel-actions";
      // a correction the truck has not applied yet is withdrawn, not stacked; one it has
      // applied may get another on top (the server composes them)
      if (!c || w.calibration_id === c.calibration_id) {
        actions.appendChild(actionButton("Accept correction", "primary", () => accept(w, li)));
      }
      if (c) actions.appendChild(actionButton("Withdraw", "danger", () => withdraw(w, li)));
      li.appendChild(actions);
    }
    const note = document.createElement("span");
    note.className = "wheel-note";
    note.setAttribute("role", "status");
    const [text, kind] = notes.get(w.truck_id) ?? ["", ""];
    note.textContent = text;
    note.dataset.kind = kind;
    li.appendChild(note);
    list.appendChild(li);
  }
  if (none) none.hidden = flagged.length > 0;
}

async function act(w, li, request, failure) {
  li.querySelectorAll("button").forEach((b) => { b.disabled = true; });
  try {
    notes.set(w.truck_id, [await request(), "ok"]);
    await loadCorrections();
  } catch (err) {
    notes.set(w.truck_id, [`${failure}: ${err.message}`, "error"]);
  }
  drawPanel();
}

function accept(w, li) {
  return act(w, li, async () => {
    const c = await api(paths.wheelAccept(w.truck_id), {
      method: "POST",
      body: { since: fitted.since.toISOString(), until: fitted.until.toISOString() },
    });
    return `Accepted: ${w.truck_name} gets calibration id ${c.calibration_id}.`;
  }, "Could not accept the correction");
}

function withdraw(w, li) {
  return act(w, li, async () => {
    await api(paths.wheelCorrection(w.truck_id), { method: "DELETE" });
    return `Withdrawn: ${w.truck_name} drops the correction.`;
  }, "Could not withdraw the correction");
}

async function loadCorrections() {
  corrections = activeCorrections(await api(paths.wheelCorrections));
  document.body.dataset.wheelCorrections = String(corrections.size);
}

/** Mark the flagged trucks' list entries and markers (they are redrawn on every refresh). */
function markTrucks() {
  const byId = new Map(flagged.map((w) => [String(w.truck_id), w]));
  const byName = new Map(flagged.map((w) => [w.truck_name, w]));
  document.querySelectorAll("#trucks button[data-truck]").forEach((btn) => {
    const w = byId.get(btn.dataset.truck);
    btn.classList.toggle("wheel-flagged", Boolean(w));
    btn.querySelector(".wheel-flag")?.remove();
    if (w) {
      const badge = document.createElement("span");
      badge.className = "wheel-flag";
      badge.textContent = `wheel flagged: ${describe(w)}`;
      btn.appendChild(badge);
    }
  });
  document.querySelectorAll(".leaflet-marker-icon.truck-icon").forEach((el) => {
    const w = byName.get(el.getAttribute("title"));
    el.classList.toggle("wheel-flagged", Boolean(w));
  });
}

async function load() {
  const until = new Date();
  const since = new Date(until.getTime() - WINDOW_DAYS * 86400e3);
  try {
    const [got] = await Promise.all([
      api(paths.wheelsFlagged + qs({ since: since.toISOString(), until: until.toISOString() })),
      loadCorrections(),
    ]);
    flagged = got;
    fitted = { since, until };
    document.body.dataset.wheelFlags = String(flagged.length);
  } catch (err) {
    const none = $("wheel-flags-none");
    if (none) { none.hidden = false; none.textContent = `Could not check the wheels: ${err.message}`; }
    return;
  }
  drawPanel();
  markTrucks();
}

document.addEventListener("fm:trucks-drawn", markTrucks);
load();
setInterval(load, REFRESH_S * 1000);

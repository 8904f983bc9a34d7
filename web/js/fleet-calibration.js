// Wheels flagged by the fleet's cross-calibration (issue 18), on the supervisor map: a
// panel listing them with their bias, gain and pairs, and a mark on each flagged truck's
// marker and list entry. map.js says when it has drawn the trucks ("fm:trucks-drawn").
import { api, qs } from "./api.js";
import { paths } from "./paths.js";
import { escapeHtml } from "./common.js";

/** The fit wants days of passes, not the map's shift: the last 7 days, every 5 minutes. */
const WINDOW_DAYS = 7;
const REFRESH_S = 300;

const $ = (id) => document.getElementById(id);
let flagged = [];

function describe(w) {
  const sign = w.bias_mu >= 0 ? "+" : "−";
  return `bias ${sign}${Math.abs(w.bias_mu).toFixed(3)} μ · gain ${w.gain.toFixed(3)} · ${w.pairs} pairs`;
}

function drawPanel() {
  const list = $("wheel-flags");
  const none = $("wheel-flags-none");
  if (!list) return;
  list.innerHTML = "";
  for (const w of flagged) {
    const li = document.createElement("li");
    li.dataset.truck = String(w.truck_id);
    li.innerHTML = `<span class="title">${escapeHtml(w.truck_name)}</span>
      <span class="muted">${escapeHtml(describe(w))}</span>
      <span class="muted">${escapeHtml(w.reasons.join("; "))}</span>`;
    list.appendChild(li);
  }
  if (none) none.hidden = flagged.length > 0;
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
    flagged = await api(paths.wheelsFlagged + qs({ since: since.toISOString(), until: until.toISOString() }));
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

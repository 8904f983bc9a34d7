// Operator screen: polls the agent's state and sends the operator's taps. No framework.
// Display constants (μ classes, units) come from the agent's /api/config (domain/display.py).
"use strict";

const REASONS = {
  friction: "LOW FRICTION",
  gis: "TREATMENT SEGMENT",
  lookahead: "LOOK-AHEAD SPOT",
  manual: "MANUAL",
};
const MODES = { auto: "Automatic control", stopped: "Stopped", map: "Map creation" };
/** Alarms shown full width, most serious first: [code, title]. */
const ALARMS = [
  ["sensor_stall", "CONTROLLER STOPPED"],
  ["applicator", "APPLICATOR BOARD NOT RESPONDING"],
  ["load_cell", "FRICTION SENSOR SILENT"],
  ["gps_lost", "GPS LOST"],
  ["gps_dead_reckoning", "GPS FIX STALE"],
];
const LOST_AFTER_MS = 1500;
const POLL_MS = 250;

const $ = (id) => document.getElementById(id);
let CONFIG = { mu_classes: [], units: { short: { unit: "m", m_per: 1 }, long: { unit: "km", m_per: 1000 }, long_from_m: 1000, speed: { unit: "km/h", mps_per: 1 / 3.6 } } };

async function post(path, body) {
  const r = await fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body),
  });
  const data = await r.json();
  if (!r.ok) throw new Error(data.detail || r.statusText);
  return data;
}

// ---- formatting ------------------------------------------------------------------------

function fmt(x, digits) {
  return x === null || x === undefined ? "–" : Number(x).toFixed(digits);
}
function fmtSpeed(mps) {
  const u = CONFIG.units.speed;
  return mps === null || mps === undefined ? "–" : `${Math.round(mps / u.mps_per)} ${u.unit}`;
}
function fmtLength(m) {
  const U = CONFIG.units;
  if (m === null || m === undefined) return "–";
  if (m >= U.long_from_m) return `${(m / U.long.m_per).toFixed(2)} ${U.long.unit}`;
  return `${Math.round(m / U.short.m_per)} ${U.short.unit}`;
}
function muClass(mu) {
  if (mu === null || mu === undefined) return null;
  return CONFIG.mu_classes.find((c) => c.min_mu === null || mu >= c.min_mu) ?? null;
}
function fmtCountdown(s) {
  const t = Math.max(0, Math.ceil(s));
  return `${Math.floor(t / 60)}:${String(t % 60).padStart(2, "0")}`;
}

// ---- the map: follows the truck, heading-up unless north-up ----------------------------

const map = L.map("map", { zoomControl: false, attributionControl: false });
map.setView([45.0, -93.2], 14);
const routeLayer = L.geoJSON(null, {
  style: (f) =>
    f.properties.kind === "route"
      ? { color: "#888", weight: 5 }
      : { color: "#f6e05e", weight: 9, opacity: 0.9 },
}).addTo(map);
const arrow = L.divIcon({ className: "", html: '<div class="truck-arrow" id="truck-arrow"></div>', iconSize: [20, 24], iconAnchor: [10, 12] });
const truck = L.marker([0, 0], { icon: arrow, interactive: false, keyboard: false });
const tracks = L.layerGroup().addTo(map);
let track = null;
const view = { placed: false, last: null, heading: 0, runId: null, routeStatus: null };
const JUMP_M = 150; // a jump this long (a restart, a lost fix) starts a new line, not a stray one

async function loadRoute() {
  try {
    const r = await fetch("/api/route");
    const gj = await r.json();
    routeLayer.clearLayers();
    routeLayer.addData(gj);
    document.body.dataset.routeFeatures = String(gj.features.length);
    if (gj.features.length && !view.placed) map.fitBounds(routeLayer.getBounds(), { padding: [20, 20] });
  } catch (e) {
    /* no package: the map stays empty */
  }
}

function bearing(a, b) {
  const r = Math.PI / 180;
  const y = Math.sin((b.lng - a.lng) * r) * Math.cos(b.lat * r);
  const x = Math.cos(a.lat * r) * Math.sin(b.lat * r) - Math.sin(a.lat * r) * Math.cos(b.lat * r) * Math.cos((b.lng - a.lng) * r);
  return ((Math.atan2(y, x) / r) + 360) % 360;
}

function follow(s) {
  if (s.lat === null || s.lon === null) return;
  const here = L.latLng(s.lat, s.lon);
  const newRun = view.runId !== null && s.run_id !== view.runId;
  if (!track || newRun || (view.last && map.distance(view.last, here) > JUMP_M)) {
    track = L.polyline([], { color: "#63b3ed", weight: 3 }).addTo(tracks);
    view.last = null;
  }
  view.runId = s.run_id;
  if (view.last && map.distance(view.last, here) > 3) view.heading = bearing(view.last, here);
  if (!view.last || map.distance(view.last, here) > 3) { track.addLatLng(here); view.last = here; }
  truck.setLatLng(here);
  if (!view.placed) { truck.addTo(map); map.setView(here, 17, { animate: false }); view.placed = true; }
  else map.setView(here, map.getZoom(), { animate: false });
  const northUp = document.body.classList.contains("north-up");
  $("map").style.transform = northUp ? "" : `rotate(${-view.heading}deg)`;
  const el = document.getElementById("truck-arrow");
  if (el) el.style.transform = northUp ? `rotate(${view.heading}deg)` : "";
  document.body.dataset.heading = String(Math.round(view.heading));
  document.body.dataset.tracks = String(tracks.getLayers().length);
}

// ---- the state -------------------------------------------------------------------------

function showAlarm(title, text) {
  $("alarm").hidden = !title;
  $("alarm-title").textContent = title || "";
  $("alarm-text").textContent = text || "";
  document.body.dataset.alarm = title || "";
}

function render(s) {
  const ind = $("indicator");
  ind.classList.remove("unknown");
  ind.classList.toggle("on", s.applicator_on);
  ind.classList.toggle("off", !s.applicator_on);
  ind.dataset.reason = s.applicator_on ? s.reason : "none";
  $("indicator-state").textContent = s.applicator_on ? "APPLICATOR ON" : "OFF";
  $("indicator-reason").textContent = s.applicator_on ? REASONS[s.reason] || s.reason : "";
  $("mode-label").textContent = MODES[s.mode] + (s.manual !== "auto" ? " · manual " + s.manual : "");
  for (const b of document.querySelectorAll("[data-mode]")) b.setAttribute("aria-pressed", String(b.dataset.mode === s.mode));
  for (const b of document.querySelectorAll("[data-manual]")) b.setAttribute("aria-pressed", String(b.dataset.manual === s.manual));
  const cls = muClass(s.mu);
  $("mu").textContent = fmt(s.mu, 2);
  $("mu-box").style.background = cls ? cls.color : "#444";
  $("mu-box").style.color = cls && ["good", "reduced"].includes(cls.key) ? "#000" : "#fff";
  $("mu-box").dataset.class = cls ? cls.key : "none";
  $("mu-class").textContent = cls ? (cls.short ?? cls.label) : "no reading";
  $("speed").textContent = fmtSpeed(s.speed_mps);
  $("backlog").textContent = `${s.backlog_observations + s.backlog_events} records` +
    (s.quarantined_batches ? `, ${s.quarantined_batches} refused` : "");
  $("untreated").textContent = `${fmtLength(s.untreated_m)}, ${s.patches} patch(es)`;
  $("package").textContent = s.route_package;
  $("upload").textContent = s.upload;
  const cd = $("countdown");
  cd.hidden = !(s.manual === "on" && s.force_on_remaining_s !== undefined);
  cd.textContent = cd.hidden ? "" : `Force ON ends in ${fmtCountdown(s.force_on_remaining_s)}`;
  const adv = $("advisory");
  adv.hidden = !s.advisory;
  adv.textContent = s.advisory || "";
  const alarms = s.alarms ?? [];
  const top = ALARMS.find(([code]) => alarms.includes(code));
  const byCode = {};
  (s.alarms ?? []).forEach((c, i) => { byCode[c] = (s.warnings ?? [])[i]; });
  showAlarm(top ? top[1] : "", top ? (byCode[top[0]] ?? "") : "");
  const ul = $("warnings");
  ul.replaceChildren(...s.warnings.map((w) => Object.assign(document.createElement("li"), { textContent: w })));
  $("mapping").hidden = s.mode !== "map";
  $("rec-points").textContent = s.recording_points;
  $("rec-marks").textContent = s.marks;
  if (s.route_package !== view.routeStatus) {
    if (view.routeStatus !== null) loadRoute(); // a newly published route, no reload needed
    view.routeStatus = s.route_package;
  }
  follow(s);
}

function lost() {
  const ind = $("indicator");
  ind.classList.remove("on", "off");
  ind.classList.add("unknown");
  $("indicator-state").textContent = "UNKNOWN";
  $("indicator-reason").textContent = "no contact";
  showAlarm("NO CONTACT WITH THE AGENT", "applicator state unknown; this screen is not updating");
  document.body.classList.add("offline");
}

let lastOk = performance.now();
async function poll() {
  const ctl = new AbortController();
  const timer = setTimeout(() => ctl.abort(), LOST_AFTER_MS);
  try {
    const r = await fetch("/api/state", { signal: ctl.signal });
    if (!r.ok) throw new Error(r.statusText);
    render(await r.json());
    lastOk = performance.now();
    document.body.classList.remove("offline");
  } catch (e) {
    if (performance.now() - lastOk >= LOST_AFTER_MS || e.name === "AbortError" || e instanceof TypeError) lost();
  } finally {
    clearTimeout(timer);
  }
  setTimeout(poll, POLL_MS);
}

// ---- taps --------------------------------------------------------------------------------

for (const b of document.querySelectorAll("[data-mode]")) {
  b.addEventListener("click", () => post("/api/mode", { mode: b.dataset.mode }).then(render));
}
for (const b of document.querySelectorAll("[data-manual]")) {
  b.addEventListener("click", () => post("/api/manual", { manual: b.dataset.manual }).then(render));
}
for (const b of document.querySelectorAll("[data-mark]")) {
  b.addEventListener("click", async () => {
    try {
      const res = await post("/api/mark", { kind: b.dataset.mark });
      L.circleMarker([res.mark.lat, res.mark.lon], { radius: 7, color: "#f6e05e" })
        .bindTooltip(b.textContent).addTo(map);
      $("save-result").textContent = `${b.textContent} marked`;
    } catch (e) {
      $("save-result").textContent = e.message;
    }
  });
}
$("save-draft").addEventListener("click", async () => {
  try {
    const res = await post("/api/map/save", {});
    $("save-result").textContent = res.detail;
  } catch (e) {
    $("save-result").textContent = e.message;
  }
});
$("night").addEventListener("click", () => {
  const on = document.body.classList.toggle("night");
  $("night").setAttribute("aria-pressed", String(on));
  try { localStorage.setItem("fm-night", on ? "1" : ""); } catch (e) { /* private mode */ }
});
$("north-up").addEventListener("click", () => {
  const on = document.body.classList.toggle("north-up");
  $("north-up").setAttribute("aria-pressed", String(on));
  $("north-up").textContent = on ? "North up" : "North up";
  if (view.last) follow({ lat: view.last.lat, lon: view.last.lng, run_id: view.runId });
});
try { if (localStorage.getItem("fm-night")) { document.body.classList.add("night"); $("night").setAttribute("aria-pressed", "true"); } } catch (e) { /* */ }

async function start() {
  try {
    CONFIG = await (await fetch("/api/config")).json();
  } catch (e) { /* keep the defaults */ }
  await loadRoute();
  poll();
}
start();

// Operator screen: polls the agent's state and sends the operator's taps. No framework.
"use strict";

const REASONS = {
  friction: "LOW FRICTION",
  gis: "TREATMENT SEGMENT",
  lookahead: "LOOK-AHEAD SPOT",
  manual: "MANUAL",
};
const MODES = { auto: "Automatic control", stopped: "Stopped", map: "Map creation" };

const $ = (id) => document.getElementById(id);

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

const map = L.map("map", { zoomControl: true, attributionControl: false });
map.setView([45.0, -93.2], 14);
const routeLayer = L.geoJSON(null, {
  style: (f) =>
    f.properties.kind === "route"
      ? { color: "#888", weight: 5 }
      : { color: "#f6e05e", weight: 9, opacity: 0.9 },
}).addTo(map);
const truck = L.circleMarker([0, 0], { radius: 9, color: "#fff", fillColor: "#2b6cb0",
                                       fillOpacity: 1 });
const track = L.polyline([], { color: "#63b3ed", weight: 3 }).addTo(map);
let placed = false;

async function loadRoute() {
  try {
    const r = await fetch("/api/route");
    const gj = await r.json();
    routeLayer.clearLayers();
    routeLayer.addData(gj);
    if (gj.features.length) map.fitBounds(routeLayer.getBounds(), { padding: [20, 20] });
  } catch (e) {
    /* no package: the map stays empty */
  }
}

function fmt(x, digits) {
  return x === null || x === undefined ? "–" : Number(x).toFixed(digits);
}

function render(s) {
  const ind = $("indicator");
  ind.classList.toggle("on", s.applicator_on);
  ind.classList.toggle("off", !s.applicator_on);
  ind.dataset.reason = s.applicator_on ? s.reason : "none";
  $("indicator-state").textContent = s.applicator_on ? "APPLICATOR ON" : "OFF";
  $("indicator-reason").textContent = s.applicator_on ? REASONS[s.reason] || s.reason : "";
  $("mode-label").textContent = MODES[s.mode] + (s.manual !== "auto" ? " · manual " + s.manual : "");
  for (const b of document.querySelectorAll("[data-mode]")) {
    b.classList.toggle("active", b.dataset.mode === s.mode);
  }
  for (const b of document.querySelectorAll("[data-manual]")) {
    b.classList.toggle("active", b.dataset.manual === s.manual);
  }
  $("mu").textContent = fmt(s.mu, 2);
  $("speed").textContent =
    s.speed_mps === null ? "–" : `${fmt(s.speed_mps / 0.44704, 0)} mph (${fmt(s.speed_mps * 3.6, 0)} km/h)`;
  $("backlog").textContent = `${s.backlog_observations + s.backlog_events} records` +
    (s.quarantined_batches ? `, ${s.quarantined_batches} refused` : "");
  $("untreated").textContent = `${fmt(s.untreated_m, 1)} m of ${s.patches} patch(es)`;
  $("package").textContent = s.route_package;
  $("upload").textContent = s.upload;
  const adv = $("advisory");
  adv.hidden = !s.advisory;
  adv.textContent = s.advisory || "";
  const ul = $("warnings");
  ul.replaceChildren(...s.warnings.map((w) => Object.assign(document.createElement("li"),
                                                            { textContent: w })));
  $("mapping").hidden = s.mode !== "map";
  $("rec-points").textContent = s.recording_points;
  $("rec-marks").textContent = s.marks;
  if (s.lat !== null && s.lon !== null) {
    truck.setLatLng([s.lat, s.lon]);
    if (!placed) { truck.addTo(map); map.setView([s.lat, s.lon], 16); placed = true; }
    track.addLatLng([s.lat, s.lon]);
  }
}

async function poll() {
  try {
    const r = await fetch("/api/state");
    render(await r.json());
    document.body.classList.remove("offline");
  } catch (e) {
    document.body.classList.add("offline");
  }
  setTimeout(poll, 250);
}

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

loadRoute();
poll();

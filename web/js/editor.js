// The operator's route editor (the report's map-creation software, §3.6, Figures 3.21-3.24):
// a route from a recorded run or drawn by hand, its automatic curve and grade segments to
// accept, remove or adjust, and manual segments marked by a click or a drag along the route.
import { api, config } from "./api.js";
import { paths } from "./paths.js";
import { SEGMENT_COLOR, escapeHtml, fmtTime, makeMap, renderHeader, say } from "./common.js";
import { RouteLine } from "./geom.js";
import { POINT_KINDS, SEGMENT_LABELS, SHORT_UNIT, fromShort, toShort } from "./display.js";

renderHeader("editor");
const $ = (id) => document.getElementById(id);
const statusEl = $("editor-status");
const canEdit = Boolean(config.can_edit_routes);

/** Segment kind labels, from the server's page config (domain/display.py). */
export const KIND_LABELS = SEGMENT_LABELS;
/** A distance along the route in the page's short unit (ft, or m with metric units). */
const d = (m) => Math.round(toShort(m));
const U = SHORT_UNIT;
document.querySelectorAll(".unit-len").forEach((el) => { el.textContent = U; });
/** Half-length of a segment marked with a single click, metres (the approach and the exit). */
const POINT_HALF_M = 15;
const SNAP_PX = 18;

// SVG, not canvas: few features, and each segment is a DOM path with its kind as a class
const map = makeMap("map", { preferCanvas: false });
map.setView([45.0, -93.2], 12);
const routeLayer = L.layerGroup().addTo(map);
const segLayer = L.layerGroup().addTo(map);
const draftLayer = L.layerGroup().addTo(map);
const handleLayer = L.layerGroup().addTo(map);

const state = {
  route: null, // {id, name, line: RouteLine}
  segments: [], // {key, id, kind, start_m, end_m, source, params, enabled, dirty, deleted}
  tool: null,
  selected: null,
  drawing: null, // [[lat, lon], ...] while drawing a route
  nextKey: 1,
  packageVersion: null,
};

// ---- API adapters -------------------------------------------------------------------------

function routeLatLngs(r) {
  const g = r.geometry ?? r.geom ?? r.line;
  const coords = g?.coordinates ?? [];
  return coords.map((c) => [c[1], c[0]]);
}
function routeFromApi(r) {
  const props = r.properties ?? r;
  return { id: r.id ?? props.id, name: props.name, line: new RouteLine(routeLatLngs(r)) };
}
function segmentFromApi(s) {
  const p = s.properties ? { ...s.properties, id: s.id ?? s.properties.id } : s;
  return {
    key: state.nextKey++, id: p.id, kind: p.kind, start_m: Number(p.start_m), end_m: Number(p.end_m),
    source: p.source ?? "manual", params: p.params ?? {}, enabled: p.enabled !== false, dirty: false, deleted: false,
  };
}
/** SegmentIn / SegmentPatch: located by distance along the route. */
function segmentToApi(seg) {
  return {
    kind: seg.kind,
    start_m: Math.round(seg.start_m * 10) / 10,
    end_m: Math.round(seg.end_m * 10) / 10,
    enabled: seg.enabled,
    params: seg.params,
  };
}
const listOf = (x) => x?.items ?? x?.features ?? x ?? [];

// ---- drawing ------------------------------------------------------------------------------

function drawRoute() {
  routeLayer.clearLayers();
  if (!state.route) return;
  const ll = state.route.line.latlngs;
  state.routeCasing = L.polyline(ll, { color: "#ffffff", weight: 10, opacity: 0.9, interactive: false }).addTo(routeLayer);
  state.routeLine = L.polyline(ll, { color: "#14324f", weight: 4, opacity: 0.95, interactive: false, className: "route-line" }).addTo(routeLayer);
  if (ll.length) {
    L.circleMarker(ll[0], { radius: 6, color: "#14324f", fillColor: "#fff", fillOpacity: 1 }).bindTooltip("start").addTo(routeLayer);
  }
}

function segLabel(seg) {
  const p = seg.params || {};
  let extra = "";
  if (seg.kind === "curve" && p.radius_m) extra = ` r ${d(p.radius_m)} ${U}`;
  if (seg.kind === "grade" && p.grade_pct !== undefined) extra = ` ${Number(p.grade_pct).toFixed(1)} %`;
  return `${KIND_LABELS[seg.kind] ?? seg.kind}${extra}`;
}

/** Point marks get an icon at the marked point, readable at whole-route zoom. */
const MARK_SVG = {
  stop_sign: '<svg viewBox="0 0 24 24" width="26" height="26"><polygon points="7,1 17,1 23,7 23,17 17,23 7,23 1,17 1,7" fill="#c8102e" stroke="#fff" stroke-width="1.6"/><text x="12" y="15.2" font-size="6.4" font-weight="700" text-anchor="middle" fill="#fff" font-family="sans-serif">STOP</text></svg>',
  traffic_light: '<svg viewBox="0 0 24 24" width="26" height="26"><rect x="6" y="1" width="12" height="22" rx="3" fill="#222" stroke="#fff" stroke-width="1.4"/><circle cx="12" cy="6" r="2.4" fill="#e53935"/><circle cx="12" cy="12" r="2.4" fill="#fdd835"/><circle cx="12" cy="18" r="2.4" fill="#43a047"/></svg>',
  bridge: '<svg viewBox="0 0 24 24" width="26" height="26"><rect x="1" y="1" width="22" height="22" rx="4" fill="#1f5fa8" stroke="#fff" stroke-width="1.4"/><path d="M3 11h18M3 11v7M21 11v7M6 18a6 6 0 0 1 12 0" fill="none" stroke="#fff" stroke-width="2"/></svg>',
  intersection: '<svg viewBox="0 0 24 24" width="26" height="26"><rect x="3.5" y="3.5" width="17" height="17" transform="rotate(45 12 12)" fill="#f2a900" stroke="#222" stroke-width="1.4"/><path d="M12 6v12M6 12h12" stroke="#222" stroke-width="2.6"/></svg>',
};
function markAt(seg) {
  const at = Number(seg.params?.marked_at_m);
  return Number.isFinite(at) ? at : (seg.start_m + seg.end_m) / 2;
}
function drawMark(seg) {
  const icon = L.divIcon({
    className: `mark-icon mark-${seg.kind}`, html: MARK_SVG[seg.kind], iconSize: [26, 26], iconAnchor: [13, 13],
  });
  const m = L.marker(state.route.line.pointAt(markAt(seg)), { icon, keyboard: false, title: segLabel(seg), opacity: seg.enabled ? 1 : 0.5 });
  m.on("click", () => { if (!state.tool) select(seg.key); });
  m.addTo(segLayer);
}

function drawSegments() {
  segLayer.clearLayers();
  handleLayer.clearLayers();
  if (!state.route) return;
  for (const seg of state.segments) {
    if (seg.deleted) continue;
    const ll = state.route.line.slice(seg.start_m, seg.end_m);
    const selected = state.selected === seg.key;
    const line = L.polyline(ll, {
      color: selected ? "#ff7f00" : SEGMENT_COLOR, weight: selected ? 20 : 16,
      opacity: seg.enabled ? 0.9 : 0.35, lineCap: "butt", className: `segment segment-${seg.kind}`,
    }).bindTooltip(`${segLabel(seg)} (${seg.source})${seg.enabled ? "" : " — not used"}`, { sticky: true });
    line.on("click", (e) => { if (!state.tool) { L.DomEvent.stop(e); select(seg.key); } });
    line.addTo(segLayer);
    if (POINT_KINDS.has(seg.kind)) drawMark(seg);
    if (selected && canEdit) addHandles(seg);
  }
  // the white casing under everything, the route's centre line over the yellow
  state.routeCasing?.bringToBack();
  state.routeLine?.bringToFront();
}

function handleIcon(label) {
  return L.divIcon({ className: "seg-handle", html: `<div style="width:16px;height:16px;border-radius:50%;background:#ff7f00;border:2px solid #fff;box-shadow:0 0 3px #000" aria-label="${label}"></div>`, iconSize: [16, 16], iconAnchor: [8, 8] });
}

function addHandles(seg) {
  for (const end of ["start_m", "end_m"]) {
    const m = L.marker(state.route.line.pointAt(seg[end]), {
      draggable: true, icon: handleIcon(end === "start_m" ? "segment start" : "segment end"), keyboard: false,
    });
    m.on("drag", (e) => {
      const p = state.route.line.project([e.latlng.lat, e.latlng.lng]);
      seg[end] = p.along_m;
      m.setLatLng(p.latlng);
    });
    m.on("dragend", () => {
      if (seg.start_m > seg.end_m) [seg.start_m, seg.end_m] = [seg.end_m, seg.start_m];
      markDirty(seg);
      render();
    });
    m.addTo(handleLayer);
  }
}

function render() {
  drawSegments();
  renderTable();
  renderEditBox();
  const dirty = isDirty();
  $("dirty").innerHTML = state.route ? (dirty ? '<span class="dirty-flag">Unsaved changes.</span>' : "All changes saved.") : "";
  $("segments-count").textContent = state.route ? `(${state.segments.filter((s) => !s.deleted).length})` : "";
  document.body.dataset.dirty = String(dirty);
}

function renderTable() {
  const tbody = $("segments").querySelector("tbody");
  tbody.innerHTML = "";
  const rows = state.segments.filter((s) => !s.deleted).sort((a, b) => a.start_m - b.start_m);
  for (const seg of rows) {
    const tr = document.createElement("tr");
    tr.dataset.kind = seg.kind;
    tr.dataset.source = seg.source;
    if (seg.id) tr.dataset.id = seg.id;
    tr.className = `${state.selected === seg.key ? "selected" : ""} ${seg.enabled ? "" : "disabled"}`;
    const dis = canEdit ? "" : " disabled";
    tr.innerHTML = `
      <td><span class="kind-chip ${seg.source}">${escapeHtml(segLabel(seg))}</span>${seg.source === "auto" ? '<br><span class="muted">automatic</span>' : ""}</td>
      <td>${d(seg.start_m)}–${d(seg.end_m)}</td>
      <td><input type="checkbox" class="seg-enabled" aria-label="Use this ${escapeHtml(segLabel(seg))} segment"${seg.enabled ? " checked" : ""}${dis}></td>
      <td class="actions"><button type="button" class="seg-select" aria-label="Adjust ${escapeHtml(segLabel(seg))} at ${d(seg.start_m)} ${U}">Adjust</button>
          <button type="button" class="seg-delete danger" aria-label="Remove ${escapeHtml(segLabel(seg))} at ${d(seg.start_m)} ${U}"${dis}>Remove</button></td>`;
    tr.querySelector(".seg-enabled").addEventListener("change", (e) => { seg.enabled = e.target.checked; markDirty(seg); render(); });
    tr.querySelector(".seg-select").addEventListener("click", () => select(seg.key, true));
    tr.querySelector(".seg-delete").addEventListener("click", () => {
      if (seg.id) seg.deleted = true; else state.segments = state.segments.filter((s) => s !== seg);
      if (state.selected === seg.key) state.selected = null;
      render();
    });
    tbody.appendChild(tr);
  }
  if (!rows.length) tbody.innerHTML = `<tr><td colspan="4" class="muted">${state.route ? "No segments yet." : "Open or create a route."}</td></tr>`;
}

function renderEditBox() {
  const seg = state.segments.find((s) => s.key === state.selected && !s.deleted);
  $("segment-edit").hidden = !seg;
  if (!seg) return;
  $("seg-start").value = d(seg.start_m);
  $("seg-end").value = d(seg.end_m);
  $("seg-note").value = seg.params?.note ?? "";
  for (const id of ["seg-start", "seg-end", "seg-note"]) $(id).disabled = !canEdit;
}

function select(key, zoom = false) {
  state.selected = state.selected === key && !zoom ? null : key;
  const seg = state.segments.find((s) => s.key === key);
  render();
  if (zoom && seg) map.fitBounds(L.latLngBounds(state.route.line.slice(seg.start_m, seg.end_m)).pad(1.5), { maxZoom: 17 });
}

function markDirty(seg) { seg.dirty = true; if (seg.source === "auto") seg.params = { ...seg.params, adjusted: true }; }

for (const [id, end] of [["seg-start", "start_m"], ["seg-end", "end_m"]]) {
  $(id).addEventListener("change", (e) => {
    const seg = state.segments.find((s) => s.key === state.selected);
    if (!seg) return;
    const v = fromShort(Number(e.target.value));
    if (!Number.isFinite(v) || v < 0 || v > state.route.line.length_m + 0.5) {
      say(statusEl, `Enter a distance between 0 and ${d(state.route.line.length_m)} ${U}.`, "error");
      renderEditBox();
      return;
    }
    seg[end] = Math.min(v, state.route.line.length_m);
    if (seg.start_m > seg.end_m) [seg.start_m, seg.end_m] = [seg.end_m, seg.start_m];
    markDirty(seg);
    render();
  });
}
$("seg-note").addEventListener("change", (e) => {
  const seg = state.segments.find((s) => s.key === state.selected);
  if (seg) { seg.params = { ...seg.params, note: e.target.value }; markDirty(seg); render(); }
});

// ---- marking with the tools (click = point, drag = stretch) --------------------------------

function metresPerPixel() {
  const c = map.getCenter();
  return (40075016.686 * Math.cos((c.lat * Math.PI) / 180)) / 2 ** (map.getZoom() + 8);
}

function setTool(kind) {
  state.tool = state.tool === kind ? null : kind;
  document.querySelectorAll("#tools button").forEach((b) => b.setAttribute("aria-pressed", String(b.dataset.kind === state.tool)));
  map.getContainer().style.cursor = state.tool ? "crosshair" : "";
  if (state.tool) say(statusEl, `${KIND_LABELS[state.tool]}: click the route for a point, or press and drag along it for a stretch.`, "info");
  else say(statusEl, "", "info");
}
document.querySelectorAll("#tools button").forEach((b) => b.addEventListener("click", () => setTool(b.dataset.kind)));

let press = null;
map.on("mousedown", (e) => {
  if (!state.tool || !state.route || !canEdit) return;
  const p = state.route.line.project([e.latlng.lat, e.latlng.lng]);
  if (p.offset_m > SNAP_PX * metresPerPixel()) return;
  press = { start: p.along_m };
  map.dragging.disable();
});
map.on("mousemove", (e) => {
  if (!press) return;
  const p = state.route.line.project([e.latlng.lat, e.latlng.lng]);
  press.end = p.along_m;
  draftLayer.clearLayers();
  L.polyline(state.route.line.slice(press.start, press.end), { color: "#ff7f00", weight: 14, opacity: 0.7 }).addTo(draftLayer);
});
map.on("mouseup", (e) => {
  if (!press) return;
  map.dragging.enable();
  draftLayer.clearLayers();
  const p = state.route.line.project([e.latlng.lat, e.latlng.lng]);
  let a = Math.min(press.start, p.along_m);
  let b = Math.max(press.start, p.along_m);
  press = null;
  if (b - a < 5) { // a click: a point feature with its approach
    const c = (a + b) / 2;
    a = Math.max(0, c - POINT_HALF_M);
    b = Math.min(state.route.line.length_m, c + POINT_HALF_M);
  }
  addSegment(state.tool, a, b);
});
map.on("click", (e) => {
  if (state.drawing) {
    state.drawing.push([e.latlng.lat, e.latlng.lng]);
    drawDraft();
  }
});

function addSegment(kind, start_m, end_m) {
  const seg = { key: state.nextKey++, id: null, kind, start_m, end_m, source: "manual", params: {}, enabled: true, dirty: true, deleted: false };
  state.segments.push(seg);
  state.selected = seg.key;
  render();
  say(statusEl, `${KIND_LABELS[kind]} marked from ${d(start_m)} to ${d(end_m)} ${U}. Save to keep it.`, "ok");
  return seg;
}

// ---- routes: open, create from a run, draw ------------------------------------------------

async function loadRouteList(selectId) {
  const routes = listOf(await api(paths.routes));
  const sel = $("route-select");
  sel.innerHTML = '<option value="">— choose a route —</option>' +
    routes.map((r) => { const p = r.properties ?? r; return `<option value="${r.id ?? p.id}">${escapeHtml(p.name)}</option>`; }).join("");
  if (selectId) sel.value = String(selectId);
}

async function openRoute(id) {
  if (!id) { state.route = null; state.segments = []; drawRoute(); render(); return; }
  const route = await api(paths.route(id)); // RouteOut, with its segments
  state.route = routeFromApi(route);
  state.route.truck_ids = route.truck_ids ?? [];
  state.segments = listOf(route.segments ?? (await api(paths.segments(id)))).map(segmentFromApi);
  state.selected = null;
  state.packageVersion = route.package_version ?? null;
  state.published = route.published ?? null;
  state.changes = route.unpublished_changes ?? [];
  renderTrucks();
  renderPublication();
  drawRoute();
  render();
  showVersion();
  if (state.route.line.latlngs.length) map.fitBounds(L.latLngBounds(state.route.line.latlngs).pad(0.1));
  history.replaceState(null, "", `/editor?route=${id}`);
  document.body.dataset.routeId = String(id);
}

const CHANGE_WORDS = { added: "added", changed: "changed", removed: "removed" };
function changeText(c) {
  if (c.change === "unpublished") return "Never published: no truck has this route yet.";
  if (c.change === "renamed") return `Renamed (${c.detail}).`;
  if (c.change === "line") return "The route line was re-drawn.";
  const where = `${d(c.start_m)}–${d(c.end_m)} ${U}`;
  const detail = (c.detail || "").replace("moved", c.was_start_m !== null && c.was_start_m !== undefined ? `moved from ${d(c.was_start_m)}–${d(c.was_end_m)} ${U}` : "moved");
  return `${KIND_LABELS[c.kind] ?? c.kind} at ${where} ${CHANGE_WORDS[c.change]}${detail ? ` (${detail})` : ""}.`;
}

/** What the trucks have: the published version, when and by whom, who fetched it; and what
 * publishing now would change. */
function renderPublication() {
  const pub = state.published;
  const box = $("changes-box");
  document.body.dataset.unpublished = String(Boolean(state.route && state.changes.length));
  if (!state.route) { $("published-info").textContent = ""; $("fetched-info").textContent = ""; box.hidden = true; return; }
  $("published-info").textContent = pub
    ? `Version ${pub.version}, published ${fmtTime(pub.published_at)} by ${pub.published_by}.`
    : "Not published: trucks do not have this route.";
  const names = new Map(allTrucks.map((t) => [t.id, t.name]));
  const fetched = pub?.fetched_by ?? [];
  const have = new Set(fetched.map((f) => f.truck_id));
  const waiting = state.route.truck_ids.filter((t) => !have.has(t)).map((t) => names.get(t) ?? `truck ${t}`);
  $("fetched-info").innerHTML = pub
    ? (fetched.length ? `Fetched by ${fetched.map((f) => `<strong>${escapeHtml(f.truck_name)}</strong> (${escapeHtml(fmtTime(f.first_fetched_at))})`).join(", ")}.` : "No truck has fetched it yet.") +
      (waiting.length ? ` Not yet fetched by ${waiting.map(escapeHtml).join(", ")}.` : "")
    : "";
  box.hidden = !state.changes.length;
  $("changes-count").textContent = `(${state.changes.length})`;
  $("changes").innerHTML = state.changes.map((c) => `<li data-change="${c.change}">${escapeHtml(changeText(c))}</li>`).join("");
}

function showVersion(v = state.packageVersion) {
  $("package-version").textContent = state.route
    ? (v === null || v === undefined ? "Not yet published to any truck." : `Route package version: ${v}`)
    : "";
  document.body.dataset.packageVersion = v ?? "";
}

// ---- the trucks that drive the route --------------------------------------------------------

let allTrucks = [];
async function loadTrucks() {
  allTrucks = listOf(await api(paths.trucks));
}
function renderTrucks() {
  const box = $("route-trucks");
  if (!state.route) { box.innerHTML = '<p class="muted">Open a route first.</p>'; return; }
  box.innerHTML = allTrucks.map((t) => `<div class="row"><input type="checkbox" id="rt-${t.id}" value="${t.id}"${state.route.truck_ids.includes(t.id) ? " checked" : ""}${canEdit ? "" : " disabled"}>
      <label for="rt-${t.id}">${escapeHtml(t.name)}</label></div>`).join("") || '<p class="muted">No trucks yet.</p>';
  box.querySelectorAll("input").forEach((i) => i.addEventListener("change", saveTrucks));
}
async function saveTrucks() {
  const ids = [...$("route-trucks").querySelectorAll("input:checked")].map((i) => Number(i.value));
  try {
    await api(paths.routeTrucks(state.route.id), { method: "PUT", body: { truck_ids: ids } });
    state.route.truck_ids = ids;
    say(statusEl, ids.length ? `The route is assigned to ${ids.length} truck${ids.length === 1 ? "" : "s"}. Publish to send it.` : "No truck drives this route now.", "ok");
  } catch (err) {
    say(statusEl, `Could not change the trucks: ${err.message}`, "error");
    renderTrucks();
  }
}

async function loadRuns() {
  const runs = listOf(await api(paths.runs + "?limit=50"));
  $("run-select").innerHTML = '<option value="">— choose a run —</option>' + runs.map((r) =>
    `<option value="${r.id}">${escapeHtml(r.truck_name ?? `truck ${r.truck_id}`)} · ${escapeHtml(r.client_run_id ?? r.id)} · ${fmtTime(r.started_at)}</option>`).join("");
}

$("run-select").addEventListener("change", async (e) => {
  draftLayer.clearLayers();
  if (!e.target.value) return;
  try {
    const track = await api(paths.runTrack(e.target.value));
    const ll = [];
    for (const f of track.features ?? [track]) {
      const g = f.geometry;
      if (g?.type === "Point") ll.push([g.coordinates[1], g.coordinates[0]]);
      else if (g?.type === "LineString") g.coordinates.forEach((c) => ll.push([c[1], c[0]]));
    }
    if (ll.length) {
      L.polyline(ll, { color: "#6a3d9a", weight: 4, dashArray: "6 5", className: "run-preview" }).addTo(draftLayer);
      map.fitBounds(L.latLngBounds(ll).pad(0.1));
    }
    if (!$("new-name").value) $("new-name").value = `Route from run ${e.target.selectedOptions[0].textContent.split(" · ").slice(0, 2).join(" ")}`;
  } catch (err) { say(statusEl, `Could not show that run: ${err.message}`, "error"); }
});

$("create-from-run").addEventListener("click", async () => {
  const runId = Number($("run-select").value);
  const name = $("new-name").value.trim();
  if (!runId) { say(statusEl, "Choose a recorded run first.", "error"); $("run-select").focus(); return; }
  if (!name) { say(statusEl, "Give the new route a name.", "error"); $("new-name").focus(); return; }
  try {
    const created = await api(paths.routeFromRun, { method: "POST", body: { run_id: runId, name } });
    draftLayer.clearLayers();
    const id = created.id ?? created.route?.id ?? created.properties?.id;
    await loadRouteList(id);
    await openRoute(id);
    const auto = state.segments.filter((s) => s.source === "auto").length;
    say(statusEl, `Route “${name}” created with ${auto} automatic segment${auto === 1 ? "" : "s"} (curves and grades). Accept, remove or adjust them, then save.`, "ok");
  } catch (err) { say(statusEl, `Could not create the route: ${err.message}`, "error"); }
});

function drawDraft() {
  draftLayer.clearLayers();
  if (state.drawing?.length) {
    L.polyline(state.drawing, { color: "#6a3d9a", weight: 4 }).addTo(draftLayer);
    state.drawing.forEach((p) => L.circleMarker(p, { radius: 4, color: "#6a3d9a" }).addTo(draftLayer));
  }
}
$("draw-route").addEventListener("click", () => {
  const on = !state.drawing;
  state.drawing = on ? [] : null;
  $("draw-route").setAttribute("aria-pressed", String(on));
  $("finish-draw").hidden = !on;
  drawDraft();
  say(statusEl, on ? "Click along the road to place the route's points, then choose “Finish drawing”." : "", "info");
});
$("finish-draw").addEventListener("click", async () => {
  const name = $("new-name").value.trim();
  if (!state.drawing || state.drawing.length < 2) { say(statusEl, "Place at least two points on the map.", "error"); return; }
  if (!name) { say(statusEl, "Give the new route a name.", "error"); $("new-name").focus(); return; }
  try {
    const created = await api(paths.routes, {
      method: "POST",
      body: { name, auto_segments: false, geometry: { type: "LineString", coordinates: state.drawing.map(([lat, lon]) => [lon, lat]) } },
    });
    state.drawing = null;
    $("finish-draw").hidden = true;
    $("draw-route").setAttribute("aria-pressed", "false");
    draftLayer.clearLayers();
    await loadRouteList(created.id);
    await openRoute(created.id);
    say(statusEl, `Route “${name}” created.`, "ok");
  } catch (err) { say(statusEl, `Could not create the route: ${err.message}`, "error"); }
});

// Import a route file a DOT already has (POST /routes/import: GPX, GeoJSON, KML, zipped Shapefile).
async function importRouteFile() {
  const file = $("import-file").files[0];
  const name = $("new-name").value.trim();
  if (!file) { say(statusEl, "Choose a route file first.", "error"); $("import-file").focus(); return; }
  if (!name) { say(statusEl, "Give the new route a name.", "error"); $("new-name").focus(); return; }
  const form = new FormData();
  form.append("file", file);
  form.append("name", name);
  try {
    const created = await api(paths.routeImport, { method: "POST", body: form });
    $("import-file").value = "";
    await loadRouteList(created.id);
    await openRoute(created.id);
    const auto = state.segments.filter((s) => s.source === "auto").length;
    say(statusEl, `Route “${name}” imported from ${file.name} with ${auto} automatic segment${auto === 1 ? "" : "s"}.`, "ok");
  } catch (err) { say(statusEl, `Could not import ${file.name}: ${err.message}`, "error"); }
}
$("import-route").addEventListener("click", importRouteFile);


function isDirty() { return state.segments.some((s) => s.dirty || s.deleted || !s.id); }

/** What to do with unsaved marks before opening another route: "save", "discard" or "stay". */
function askUnsaved(nextName) {
  const dlg = $("unsaved-dialog");
  const n = state.segments.filter((s) => s.dirty || s.deleted || !s.id).length;
  $("unsaved-text").textContent = `“${state.route.name}” has ${n} unsaved change${n === 1 ? "" : "s"}. Save ${n === 1 ? "it" : "them"} before opening “${nextName}”?`;
  return new Promise((resolve) => {
    const done = (answer) => { dlg.close(); resolve(answer); };
    $("unsaved-save").onclick = () => done("save");
    $("unsaved-discard").onclick = () => done("discard");
    $("unsaved-stay").onclick = () => done("stay");
    dlg.oncancel = (e) => { e.preventDefault(); done("stay"); };
    dlg.showModal();
    $("unsaved-save").focus();
  });
}

async function switchRoute(sel) {
  const id = sel.value;
  if (state.route && canEdit && isDirty()) {
    const answer = await askUnsaved(sel.selectedOptions[0]?.textContent ?? "another route");
    if (answer === "stay") { sel.value = String(state.route.id); return; }
    if (answer === "save" && !(await save())) { sel.value = String(state.route.id); return; }
  }
  await openRoute(id);
}
$("route-select").addEventListener("change", (e) => switchRoute(e.target).catch((err) => say(statusEl, `Could not open the route: ${err.message}`, "error")));

// ---- save, publish, delete ----------------------------------------------------------------

/** Save the marks; true when everything was saved. */
async function save() {
  if (!state.route) return false;
  const rid = state.route.id;
  const jobs = [];
  for (const seg of state.segments) {
    let call = null;
    if (seg.deleted && seg.id) call = api(paths.segment(rid, seg.id), { method: "DELETE" });
    else if (!seg.deleted && !seg.id) call = api(paths.segments(rid), { method: "POST", body: segmentToApi(seg) });
    else if (!seg.deleted && seg.dirty) call = api(paths.segment(rid, seg.id), { method: "PATCH", body: segmentToApi(seg) });
    if (call) jobs.push(call.then((res) => ({ seg, res })));
  }
  $("save").disabled = true;
  try {
    const results = await Promise.allSettled(jobs);
    const failed = results.filter((r) => r.status === "rejected");
    if (!failed.length) {
      await openRoute(rid);
      say(statusEl, jobs.length ? `Saved ${jobs.length} change${jobs.length === 1 ? "" : "s"}.` : "Nothing to save.", "ok");
      return true;
    }
    // keep what did not save on the page, so nothing the operator did is lost
    for (const r of results) {
      if (r.status !== "fulfilled") continue;
      const { seg, res } = r.value;
      if (seg.deleted) state.segments = state.segments.filter((x) => x !== seg);
      else { seg.id = seg.id ?? res?.id ?? res?.properties?.id; seg.dirty = false; }
    }
    render();
    say(statusEl, `${failed.length} of ${jobs.length} changes were not saved. ${failed[0].reason.message}`, "error");
    return false;
  } finally {
    $("save").disabled = !canEdit;
  }
}
$("save").addEventListener("click", () => save().catch((err) => say(statusEl, `Could not save: ${err.message}`, "error")));

$("publish").addEventListener("click", async () => {
  if (!state.route) return;
  if (state.segments.some((s) => s.dirty || s.deleted || !s.id)) { say(statusEl, "Save your changes before publishing.", "error"); return; }
  if (!state.route.truck_ids.length) { say(statusEl, "Choose the trucks that drive this route first.", "error"); $("route-trucks").querySelector("input")?.focus(); return; }
  try {
    const res = await api(paths.publish(state.route.id), { method: "POST" }); // PublishOut
    state.packageVersion = res.version ?? state.packageVersion;
    state.published = res.published;
    state.changes = [];
    showVersion();
    renderPublication();
    const n = res.trucks?.length ?? 0;
    say(statusEl, res.changed
      ? `Published to trucks (${n}): route version ${res.published.version}, route package version ${state.packageVersion}.`
      : `Published to trucks (${n}): nothing changed since version ${res.published.version}.`, "ok");
  } catch (err) { say(statusEl, `Could not publish: ${err.message}`, "error"); }
});

$("delete-route").addEventListener("click", async () => {
  if (!state.route || !confirm(`Delete the route “${state.route.name}” and its segments?`)) return;
  try {
    await api(paths.route(state.route.id), { method: "DELETE" });
    history.replaceState(null, "", "/editor");
    await loadRouteList();
    await openRoute(null);
    say(statusEl, "Route deleted.", "ok");
  } catch (err) { say(statusEl, `Could not delete the route: ${err.message}`, "error"); }
});

window.addEventListener("beforeunload", (e) => { if (document.body.dataset.dirty === "true" && canEdit) e.preventDefault(); });

// ---- start --------------------------------------------------------------------------------

if (!canEdit) {
  $("readonly").hidden = false;
  for (const el of document.querySelectorAll("#tools button, #save, #publish, #delete-route, #create-from-run, #draw-route, #new-name, #run-select")) el.disabled = true;
  $("tool-help").textContent = "Only operators can mark segments.";
}

async function start() {
  try {
    await Promise.all([loadRouteList(), loadRuns(), loadTrucks()]);
    const id = new URLSearchParams(location.search).get("route");
    if (id) { $("route-select").value = id; await openRoute(id); }
    render();
  } catch (err) { say(statusEl, `Could not load routes: ${err.message}`, "error"); }
  document.body.dataset.ready = "true";
}
start();
window.fmEditor = { state, map, save, addSegment, openRoute };

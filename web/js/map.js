// The supervisor's fleet friction map: pieces coloured by μ, observations up close, vector
// tiles far out, trucks, untreated slippery spots, treatment segments, live refresh.
import { api, qs, config } from "./api.js";
import { paths } from "./paths.js";
import { SEGMENT_COLOR, age, escapeHtml, fmtTime, makeMap, renderHeader, say } from "./common.js";
import {
  LONG_UNIT, MU_CLASSES, MU_THRESHOLD, fmtLength, fmtSpeed, legendControl, muColor, toLong,
} from "./display.js";
import { windowRange, toLocalInput } from "./timewindow.js";
import { drawMaterial, materialLinks } from "./material.js";

const ZOOM_TILES_BELOW = 12; // vector tiles under this zoom, GeoJSON pieces from it
const ZOOM_OBSERVATIONS = 16; // raw observations from this zoom
/** Live refresh period; `?refresh_s=` overrides it (at least 2 s), e.g. for a wall screen. */
const LIVE_EVERY_S = Math.max(2, Number(new URLSearchParams(location.search).get("refresh_s")) || 30);

renderHeader("map");
const $ = (id) => document.getElementById(id);
const statusEl = $("map-status");
document.querySelectorAll(".thr").forEach((el) => (el.textContent = MU_THRESHOLD.toFixed(2)));
document.querySelectorAll(".unit-long").forEach((el) => (el.textContent = LONG_UNIT));
$("live-every").textContent = String(LIVE_EVERY_S);

const map = makeMap("map");
map.setView([45.0, -93.2], 11);
legendControl({ treated: true }).addTo(map);
const renderer = L.canvas({ padding: 0.3 });

const layers = {
  treated: L.layerGroup().addTo(map),
  segments: L.layerGroup().addTo(map),
  pieces: L.layerGroup().addTo(map),
  tiles: null,
  observations: L.layerGroup().addTo(map),
  spots: L.layerGroup().addTo(map),
  trail: L.layerGroup().addTo(map),
  trucks: L.layerGroup().addTo(map),
};
L.control.layers(null, {
  "Where material landed": layers.treated,
  "Treatment segments": layers.segments,
  "Road pieces (μ)": layers.pieces,
  "Observations": layers.observations,
  "Slippery spots": layers.spots,
  "Trucks": layers.trucks,
  "Truck trail": layers.trail,
}, { collapsed: true }).addTo(map);

// the window can be given in the URL: ?window=hour|shift|day|storm[&from=...&to=...]
const urlParams = new URLSearchParams(location.search);
if (["hour", "shift", "day", "storm"].includes(urlParams.get("window"))) $("window").value = urlParams.get("window");
const state = {
  range: windowRange($("window").value, urlParams.get("from"), urlParams.get("to")),
  spots: [],
  trucks: [],
  selectedTruck: null,
  tileDrawn: { pieces: 0, treated: 0 }, // features styled in the tiles, for tests
  fitted: false,
  timer: null,
  inflight: null,
  loads: 0,
};

function windowParams() {
  const { since, until } = state.range;
  return { since: since.toISOString(), until: until ? until.toISOString() : undefined };
}
function bboxParam() {
  const b = map.getBounds().pad(0.1);
  return [b.getWest(), b.getSouth(), b.getEast(), b.getNorth()].map((v) => v.toFixed(6)).join(",");
}
function describeWindow() {
  const { since, until } = state.range;
  $("window-text").textContent = `From ${fmtTime(since)} to ${until ? fmtTime(until) : "now"}.`;
}

// ---- layers -------------------------------------------------------------------------------

function drawPieces(fc) {
  layers.pieces.clearLayers();
  const features = fc?.features ?? [];
  L.geoJSON(fc, {
    renderer,
    style: (f) => ({ color: muColor(f.properties.latest_mu ?? f.properties.mu), weight: pieceWeight(f.properties.latest_mu, 5), opacity: ageOpacity(f.properties.last_observed_at) }),
    onEachFeature: (f, layer) => {
      const p = f.properties;
      layer.bindTooltip(() => pieceTooltip(p, layer), { sticky: true });
    },
  }).addTo(layers.pieces);
  return features.length;
}
/** A piece's words on treatment agree with the spot list: a piece inside a listed spot says
 * what the spot says; elsewhere whether material landed on it. */
function pieceTooltip(p, layer) {
  const head = `μ ${fmt(p.latest_mu)} (lowest ${fmt(p.min_mu)})<br>seen ${age(p.last_observed_at)}` +
    `${p.last_truck ? ` by ${escapeHtml(p.last_truck)}` : ""}`;
  if (!p.observations) return `${head}<br>no data in this window`;
  const ll = layer.getLatLngs();
  const mid = ll[Math.floor(ll.length / 2)];
  const i = mid ? state.spots.findIndex((f) => f.properties.status === "open" && nearLine(mid, spotLatLngs(f), 12)) : -1;
  if (i >= 0) return `${head}<br>in slippery spot ${i + 1}: ${treatmentWords(state.spots[i].properties)}`;
  return `${head}<br>${p.treated ? "material landed here" : "no material landed"}`;
}
function nearLine(latlng, line, metres) {
  const p = map.latLngToLayerPoint(latlng);
  for (let k = 1; k < line.length; k++) {
    const a = map.latLngToLayerPoint(line[k - 1]);
    const b = map.latLngToLayerPoint(line[k]);
    const c = L.LineUtil.closestPointOnSegment(p, a, b);
    if (map.distance(latlng, map.layerPointToLatLng(c)) <= metres) return true;
  }
  return false;
}
function treatmentWords(p) {
  if (p.treatment === "partly") return `partly treated, ${fmtLength(p.untreated_m)} untreated`;
  if (p.treatment === "fully") return "treated";
  return "not treated";
}

function drawTreated(fc) {
  layers.treated.clearLayers();
  L.geoJSON(fc, {
    renderer,
    style: () => ({ color: TREATED_COLOR, weight: 14, opacity: 0.55, lineCap: "butt" }),
    onEachFeature: (f, layer) => {
      const p = f.properties;
      layer.bindTooltip(`Material landed: ${fmtLength(p.length_m)} by ${escapeHtml(p.truck ?? "?")}, ${fmtTime(p.t_start)}`, { sticky: true });
    },
  }).addTo(layers.treated);
  document.body.dataset.treated = String(fc?.features?.length ?? 0);
}
const TREATED_COLOR = "#2b8cbe";

const ICE_KEY = MU_CLASSES.at(-1)?.key;
/** Ice and slippery road drawn wider, so that they show at fleet zoom over good road. */
function pieceWeight(mu, base) {
  const key = MU_CLASSES.find((c) => mu !== null && mu !== undefined && mu >= c.min)?.key;
  if (key === ICE_KEY) return base * 2.2;
  if (mu !== null && mu !== undefined && mu < MU_THRESHOLD) return base * 1.6;
  return base;
}
/** Readings fade with age: full strength when fresh, 0.35 from FADE_H hours on. */
const FADE_H = 6;
function ageOpacity(ts) {
  if (!ts) return 0.9;
  // GeoJSON gives ISO 8601 text, the vector tiles Unix seconds
  const ms = typeof ts === "number" ? ts * 1000 : new Date(ts).getTime();
  const h = (Date.now() - ms) / 3600e3;
  return Math.max(0.35, Math.min(0.95, 0.95 - (0.6 * h) / FADE_H));
}

const fmt = (mu) => (mu === null || mu === undefined ? "–" : Number(mu).toFixed(2));

function drawObservations(fc) {
  layers.observations.clearLayers();
  for (const f of fc?.features ?? []) {
    const [lon, lat] = f.geometry.coordinates;
    L.circleMarker([lat, lon], {
      renderer, radius: 3, weight: 0, fillOpacity: 0.9, fillColor: muColor(f.properties.mu),
    }).bindTooltip(`μ ${fmt(f.properties.mu)} · ${fmtTime(f.properties.t)}`).addTo(layers.observations);
  }
}

/** Far out, the tiles carry where material landed too (drawn under the pieces, as the GeoJSON
 * layer is close up); the "Where material landed" switch hides it in the tiles as well. */
function treatedTileStyle() {
  if (!map.hasLayer(layers.treated)) return [];
  state.tileDrawn.treated += 1;
  return { color: TREATED_COLOR, weight: 8, opacity: 0.55, lineCap: "butt" };
}
map.on("overlayadd overlayremove", (e) => { if (e.layer === layers.treated) layers.tiles?.redraw(); });

function ensureTiles(on) {
  if (on && !layers.tiles && L.vectorGrid) {
    state.tileDrawn = { pieces: 0, treated: 0 };
    layers.tiles = L.vectorGrid.protobuf(paths.tiles + qs({ ...windowParams(), layers: "treated,pieces" }), {
      rendererFactory: L.canvas.tile,
      interactive: false,
      maxNativeZoom: 14,
      vectorTileLayerStyles: {
        treated: treatedTileStyle,
        observations: (p) => ({ radius: 2, fill: true, fillColor: muColor(p.mu), fillOpacity: 0.9, stroke: false }),
        pieces: (p) => {
          const opacity = ageOpacity(p.last_observed_at ?? p.last_t);
          state.tileDrawn.pieces += 1;
          state.tileDrawn.maxOpacity = Math.max(state.tileDrawn.maxOpacity ?? 0, opacity);
          return { color: muColor(p.latest_mu ?? p.mu), weight: pieceWeight(p.latest_mu ?? p.mu, 3), opacity };
        },
      },
    }).on("load", () => {
      if (!performance.getEntriesByName("fm-tiles-loaded").length) performance.mark("fm-tiles-loaded");
      document.body.dataset.tilesLoaded = "true";
    }).addTo(map);
  } else if (!on && layers.tiles) {
    map.removeLayer(layers.tiles);
    layers.tiles = null;
  }
}

/** online: reported within ONLINE_S; stale: within OFFLINE_S; offline beyond. */
const ONLINE_S = 120;
const OFFLINE_S = 900;
function liveness(t) {
  if (t.age_s === null || t.age_s === undefined) return "offline";
  if (t.age_s <= ONLINE_S) return "online";
  return t.age_s <= OFFLINE_S ? "stale" : "offline";
}
function truckIcon(t) {
  const heading = t.heading_deg ?? 0;
  const live = liveness(t);
  const icon = L.divIcon({
    className: "truck-icon",
    iconSize: [30, 30],
    iconAnchor: [15, 15],
    html: `<div class="body ${t.applicator_on ? "on" : "off"}${live === "online" ? "" : " stale"}" aria-hidden="true">▲</div><span class="truck-label">${escapeHtml(t.name)}</span>`,
  });
  return icon;
}
function rotateArrow(marker, heading) {
  const el = marker.getElement()?.querySelector(".body");
  if (el) el.style.transform = `rotate(${heading ?? 0}deg)`;
}

function drawTrucks(trucks) {
  layers.trucks.clearLayers();
  const list = $("trucks");
  list.innerHTML = "";
  let shown = 0;
  for (const t of trucks) {
    const li = document.createElement("li");
    const where = t.lat !== null ? "" : " · no position yet";
    const live = liveness(t);
    const routeId = t.route_id ?? state.routeOfTruck?.get(t.id) ?? null;
    const route = routeId ? (state.routeNames?.get(routeId) ?? `route ${routeId}`) : "no route";
    li.innerHTML = `<button type="button" class="item" data-truck="${t.id}" data-live="${live}">
      <span class="title">${escapeHtml(t.name)} <span class="live live-${live}">${live}</span></span>
      <span class="muted">${fmtSpeed(t.speed_mps)} · ${escapeHtml(route)} · applicator ${t.applicator_on ? "<strong>on</strong>" : "off"}</span>
      <span class="muted">last report ${age(t.last_time)}${where}</span>
    </button>`;
    li.querySelector("button").addEventListener("click", () => selectTruck(t));
    if (state.selectedTruck === t.id) li.classList.add("selected");
    list.appendChild(li);
    if (t.lat === null) continue;
    shown += 1;
    const marker = L.marker([t.lat, t.lon], { icon: truckIcon(t), keyboard: true, title: t.name, alt: t.name })
      .bindTooltip(`${escapeHtml(t.name)} · ${fmtSpeed(t.speed_mps)} · ${age(t.last_time)} · applicator ${t.applicator_on ? "on" : "off"}`)
      .on("click", () => selectTruck(t))
      .addTo(layers.trucks);
    rotateArrow(marker, t.heading_deg);
  }
  $("trucks-count").textContent = `(${shown} on the map)`;
  document.dispatchEvent(new CustomEvent("fm:trucks-drawn")); // fleet-calibration.js marks flagged wheels
}

async function selectTruck(t) {
  state.selectedTruck = t.id;
  document.querySelectorAll("#trucks li").forEach((li) =>
    li.classList.toggle("selected", li.querySelector("button").dataset.truck === String(t.id)));
  layers.trail.clearLayers();
  try {
    const runs = await api(paths.runs + qs({ truck_id: t.id, ...windowParams(), limit: 1 }));
    const run = (runs.items ?? runs)[0];
    if (!run) { say(statusEl, `${t.name} has no run in this window.`, "info"); return; }
    const track = await api(paths.runTrack(run.id));
    const line = trackLatLngs(track);
    if (line.length) {
      L.polyline(line, { color: "#14324f", weight: 3, dashArray: "6 4", opacity: 0.9 })
        .bindTooltip(`${escapeHtml(t.name)}: trail of run ${escapeHtml(run.client_run_id ?? run.id)}`).addTo(layers.trail);
      map.fitBounds(L.latLngBounds(line).pad(0.2), { maxZoom: 16 });
    }
  } catch (err) {
    say(statusEl, `Could not show the trail of ${t.name}: ${err.message}`, "error");
  }
}

function trackLatLngs(track) {
  const out = [];
  for (const f of track?.features ?? (track?.geometry ? [track] : [])) {
    const g = f.geometry;
    if (!g) continue;
    if (g.type === "LineString") g.coordinates.forEach((c) => out.push([c[1], c[0]]));
    else if (g.type === "MultiLineString") g.coordinates.flat().forEach((c) => out.push([c[1], c[0]]));
    else if (g.type === "Point") out.push([g.coordinates[1], g.coordinates[0]]);
  }
  return out;
}

function spotLatLngs(s) {
  return trackLatLngs({ features: [s] });
}

/** Slippery places (spots grouped by road stretch), open ones first, with their passes, and
 * a supervisor's acknowledgement. */
function drawSpots(fc) {
  layers.spots.clearLayers();
  const places = fc?.features ?? [];
  const open = places.filter((f) => f.properties.status === "open");
  const cleared = places.filter((f) => f.properties.status !== "open");
  state.spots = [...open, ...cleared];
  const list = $("spots");
  list.innerHTML = "";
  state.spots.forEach((f, i) => {
    const p = f.properties;
    const isOpen = p.status === "open";
    const line = spotLatLngs(f);
    let layer;
    if (isOpen) {
      L.polyline(line, { color: "#d7191c", weight: 22, opacity: 0.25, renderer, interactive: false }).addTo(layers.spots);
      layer = L.polyline(line, { color: "#d7191c", weight: 9, opacity: 0.9, dashArray: "10 6", renderer })
        .bindTooltip(`Slippery spot ${i + 1}: ${fmtLength(p.length_m)}, lowest μ ${fmt(p.min_mu)}, ${treatmentWords(p)}`)
        .addTo(layers.spots);
    } else {
      layer = L.polyline(line, { color: "#1a9641", weight: 5, opacity: 0.8, dashArray: "2 6", renderer })
        .bindTooltip(`Slippery spot ${i + 1}: cleared by ${escapeHtml(p.cleared_by?.truck ?? "a later pass")}`)
        .addTo(layers.spots);
    }
    const li = document.createElement("li");
    li.className = isOpen ? "place open" : "place cleared";
    li.dataset.spotId = String(p.spot_id);
    const cls = !isOpen ? "fully" : (p.treatment === "partly" ? "partly" : "untreated");
    const passes = (p.passes ?? []).map((x) => `<div class="pass">${escapeHtml(x.truck ?? "?")} ${escapeHtml(fmtTime(x.seen_at))}: ${escapeHtml(treatmentWords(x))}</div>`).join("");
    const ack = p.acknowledged;
    li.innerHTML = `<button type="button" class="item spot-${cls}" data-spot="${i}">
      <span class="title">${i + 1}. ${fmtLength(p.length_m)} · lowest μ ${fmt(p.min_mu)}${isOpen ? "" : " · cleared"}</span>
      <span class="muted">seen ${fmtTime(p.seen_at)} by ${escapeHtml(p.truck ?? "?")} · ${treatmentWords(p)}</span>
      ${isOpen ? "" : `<span class="muted">cleared: ${escapeHtml(p.cleared_by?.how ?? "")} by ${escapeHtml(p.cleared_by?.truck ?? "?")}, ${escapeHtml(fmtTime(p.cleared_by?.at))}</span>`}
    </button>
    <details class="passes"><summary>${(p.passes ?? []).length} pass${(p.passes ?? []).length === 1 ? "" : "es"}</summary>${passes}</details>
    <div class="ack">${ack
      ? `<span class="acked">Acknowledged by ${escapeHtml(ack.by)}, ${escapeHtml(fmtTime(ack.at))}${ack.note ? `: “${escapeHtml(ack.note)}”` : ""}</span>`
      : (isOpen ? `<label class="visually-hidden" for="ack-note-${i}">Note for spot ${i + 1}</label><input type="text" id="ack-note-${i}" class="ack-note" maxlength="500" placeholder="note (optional)">
         <button type="button" class="ack-button">Acknowledge</button>` : "")}</div>`;
    li.querySelector("button.item").addEventListener("click", () => zoomToSpot(i, layer));
    li.querySelector(".ack-button")?.addEventListener("click", () => acknowledge(p, li.querySelector(".ack-note").value));
    list.appendChild(li);
  });
  $("spots-count").textContent = `(${open.length} open${cleared.length ? `, ${cleared.length} cleared` : ""})`;
  state.openSpots = open.length;
}

async function acknowledge(p, note) {
  try {
    await api(paths.spotAck(p.spot_id), { method: "PUT", body: { note } });
    say(statusEl, "Spot acknowledged.", "ok");
    loadAll();
  } catch (err) { say(statusEl, `Could not acknowledge the spot: ${err.message}`, "error"); }
}

function zoomToSpot(i, layer) {
  document.querySelectorAll("#spots > li").forEach((li, j) => li.classList.toggle("selected", i === j));
  map.fitBounds(layer.getBounds().pad(0.5), { maxZoom: 17 });
  layer.openTooltip();
  document.body.dataset.zoomedSpot = String(i);
}

function drawSegments(fc) {
  layers.segments.clearLayers();
  L.geoJSON(fc, {
    renderer,
    style: (f) => ({ color: SEGMENT_COLOR, weight: 13, opacity: f.properties.enabled === false ? 0.25 : 0.8, lineCap: "butt" }),
    onEachFeature: (f, layer) => layer.bindTooltip(`Treatment segment: ${escapeHtml(String(f.properties.kind).replace("_", " "))}`),
  }).addTo(layers.segments);
}

function drawFigures(fig) {
  const set = (k, v) => { const el = document.querySelector(`[data-fig="${k}"]`); if (el) el.textContent = v; };
  const long = (km) => (km === null || km === undefined ? "–" : toLong(km * 1000).toFixed(1));
  set("km_driven", long(fig.km_driven));
  set("km_below", long(fig.km_below_threshold ?? fig.km_below));
  const share = fig.share_treated ?? fig.treated_share;
  set("treated_share", share === null || share === undefined ? "–" : `${Math.round(share * 100)} %`);
  set("untreated_spots", String(state.openSpots ?? fig.untreated_spots ?? "–"));
  drawMaterial(fig.material);
}

function drawRuns(runs) {
  const list = $("runs");
  list.innerHTML = "";
  for (const r of (runs.items ?? runs).slice(0, 20)) {
    const li = document.createElement("li");
    li.innerHTML = `<a class="button item" href="/runs/${r.id}">${escapeHtml(r.truck_name ?? `truck ${r.truck_id}`)} · ${fmtTime(r.started_at)} <span class="muted">(${r.observation_count ?? "?"} obs.)</span></a>`;
    list.appendChild(li);
  }
  if (!list.children.length) list.innerHTML = `<li class="muted">No runs in this window.</li>`;
}

// ---- loading ------------------------------------------------------------------------------

function truckView(t) {
  // TruckOut: {id, name, state: {position: {lat, lon}, position_time, heading_deg, applicator_on, last_report_age_s}}
  const st = t.state ?? {};
  return {
    id: t.id,
    name: t.name,
    lat: st.position?.lat ?? null,
    lon: st.position?.lon ?? null,
    heading_deg: st.heading_deg ?? null,
    speed_mps: st.speed_mps ?? null,
    route_id: t.route_id ?? null,
    applicator_on: Boolean(st.applicator_on),
    last_time: st.last_report_at ?? st.position_time ?? null,
    age_s: st.last_report_age_s ?? null,
  };
}

/** Fetch several API calls together; returns {name: value} and the errors in plain words. */
async function fetchAll(jobs, signal) {
  const names = Object.keys(jobs);
  const results = await Promise.allSettled(Object.values(jobs));
  const got = {};
  const errors = [];
  results.forEach((r, i) => {
    if (r.status === "fulfilled") got[names[i]] = r.value;
    else if (r.reason?.name !== "AbortError") errors.push(`${names[i]}: ${r.reason.message}`);
  });
  return { got, errors, aborted: signal.aborted };
}

/** The fleet-wide layers (trucks, spots, segments, figures, runs): not tied to the view. */
async function loadFleet(signal) {
  const win = windowParams();
  // The figures first: that read brings the server's map aggregates up to date, so the
  // spots and pieces read next agree with them (parallel reads could see older aggregates).
  const first = await fetchAll({ figures: api(paths.figures + qs(win), { signal }) }, signal);
  if (first.aborted) return null;
  const { got, errors, aborted } = await fetchAll({
    trucks: api(paths.trucks, { signal }),
    spots: api(paths.spotPlaces + qs(win), { signal }),
    segments: api(paths.routeSegmentsGeojson, { signal }),
    runs: api(paths.runs + qs({ ...win, limit: 20 }), { signal }),
    ...(state.routeNames ? {} : { routes: api(paths.routes, { signal }) }),
  }, signal);
  if (got.routes) {
    const routes = got.routes.items ?? [];
    state.routeNames = new Map(routes.map((r) => [r.id, r.name]));
    // a truck's own route_id, else a route it is assigned to (route_assignments)
    state.routeOfTruck = new Map(routes.flatMap((r) => (r.truck_ids ?? []).map((t) => [t, r.id])));
  }
  if (aborted) return null;
  Object.assign(got, first.got);
  errors.push(...first.errors);
  if (got.trucks) { state.trucks = (got.trucks.items ?? got.trucks).map(truckView); drawTrucks(state.trucks); }
  if (got.spots) drawSpots(got.spots);
  if (got.figures) drawFigures(got.figures);
  if (got.segments) drawSegments(got.segments);
  if (got.runs) drawRuns(got.runs);
  return errors;
}

/** The layers of the current view: pieces and where material landed (GeoJSON, close; vector
 * tiles' pieces and treated layers, far), observations (closest). */
async function loadView(signal) {
  const zoom = map.getZoom();
  const win = windowParams();
  const jobs = {};
  if (zoom >= ZOOM_TILES_BELOW) {
    jobs.pieces = api(paths.pieces + qs({ ...win, bbox: bboxParam() }), { signal });
    jobs.treated = api(paths.treated + qs({ ...win, bbox: bboxParam() }), { signal });
  }
  if (zoom >= ZOOM_OBSERVATIONS) jobs.observations = api(paths.observations + qs({ ...win, bbox: bboxParam(), limit: 5000 }), { signal });
  const { got, errors, aborted } = await fetchAll(jobs, signal);
  if (aborted) return null;
  if (got.pieces) drawPieces(got.pieces);
  else if (zoom < ZOOM_TILES_BELOW) layers.pieces.clearLayers();
  if (got.treated) drawTreated(got.treated);
  else if (zoom < ZOOM_TILES_BELOW) drawTreated(null);
  if (got.observations) drawObservations(got.observations);
  else if (zoom < ZOOM_OBSERVATIONS) layers.observations.clearLayers();
  ensureTiles(zoom < ZOOM_TILES_BELOW);
  return errors;
}

function newSignal(kind) {
  state.inflight = state.inflight || {};
  state.inflight[kind]?.abort();
  const ctl = new AbortController();
  state.inflight[kind] = ctl;
  return ctl.signal;
}

function finished(errors) {
  if (errors === null) return; // superseded by a newer load
  say(statusEl, errors.length ? `Some layers could not be loaded. ${errors.join(" ")}` : "", errors.length ? "error" : "info");
  state.loads += 1;
  document.body.dataset.loads = String(state.loads);
  document.body.dataset.ready = "true";
  document.body.dataset.refreshedAt = new Date().toISOString();
  shareLinks();
  if (state.loads === 1) performance.mark("fm-layers-drawn"); // the benchmark reads these
  window.dispatchEvent(new CustomEvent("fm:layers-drawn"));
}

/** Everything; with fit, first frame the fleet's data, then load the view's layers. */
async function loadAll({ fit = false } = {}) {
  const fleetSignal = newSignal("fleet");
  const viewSignal = fit ? null : newSignal("view");
  const fleetErrors = fit ? await loadFleet(fleetSignal) : null;
  if (fit) {
    if (fleetErrors === null) return;
    programmatic = true;
    fitToData();
    programmatic = false;
    finished([...fleetErrors, ...((await loadView(newSignal("view"))) ?? [])]);
    return;
  }
  const [a, b] = await Promise.all([loadFleet(fleetSignal), loadView(viewSignal)]);
  if (a === null || b === null) return;
  finished([...a, ...b]);
}

async function reloadView() {
  finished(await loadView(newSignal("view")));
}

function fitToData() {
  const bounds = L.latLngBounds([]);
  for (const g of [layers.spots, layers.trucks, layers.segments, layers.treated]) {
    g.eachLayer((l) => {
      if (l.getBounds) { const b = l.getBounds(); if (b.isValid()) bounds.extend(b); }
      else if (l.getLatLng) bounds.extend(l.getLatLng());
    });
  }
  if (bounds.isValid()) map.fitBounds(bounds.pad(0.15), { maxZoom: 16, animate: false });
}

let moveTimer = null;
let programmatic = false;
map.on("moveend", () => {
  if (programmatic) return;
  clearTimeout(moveTimer);
  moveTimer = setTimeout(reloadView, 250);
});

function setLive(on) {
  clearInterval(state.timer);
  state.timer = on ? setInterval(() => {
    if (state.range.until === null) state.range = windowRange($("window").value, $("storm-from").value, $("storm-to").value);
    loadAll();
  }, LIVE_EVERY_S * 1000) : null;
}

/** The storm window as typed, or the one plain reason it cannot be shown. */
function stormProblem() {
  const from = $("storm-from").value;
  const to = $("storm-to").value;
  if (!from || !to) return "Give the storm's start and its end.";
  const a = new Date(from);
  const b = new Date(to);
  if (Number.isNaN(a.getTime()) || Number.isNaN(b.getTime())) return "Give the storm's start and its end.";
  if (b <= a) return "The storm must end after it starts.";
  return null;
}

/** Before the new window's answers arrive, nothing of the old window stays on show. */
function clearFigures() {
  document.querySelectorAll("[data-fig]").forEach((el) => { el.textContent = "…"; });
  $("spots").innerHTML = '<li class="muted">Loading…</li>';
  $("spots-count").textContent = "";
  state.openSpots = undefined;
}

function applyWindow() {
  const kind = $("window").value;
  $("storm-range").hidden = kind !== "storm";
  const problem = kind === "storm" ? stormProblem() : null;
  $("window-error").hidden = !problem;
  $("window-error").textContent = problem ?? "";
  if (problem) return; // the map keeps showing the window it had, under its own heading
  state.range = windowRange(kind, $("storm-from").value, $("storm-to").value);
  clearFigures();
  describeWindow();
  if (layers.tiles) { map.removeLayer(layers.tiles); layers.tiles = null; }
  loadAll();
}
$("window").addEventListener("change", () => { if ($("window").value !== "storm") applyWindow(); else $("storm-range").hidden = false; });
$("storm-apply").addEventListener("click", applyWindow);
$("live").addEventListener("change", (e) => setLive(e.target.checked));
$("storm-from").value = toLocalInput(urlParams.get("from") ? new Date(urlParams.get("from")) : new Date(Date.now() - 86400e3));
$("storm-to").value = toLocalInput(urlParams.get("to") ? new Date(urlParams.get("to")) : new Date());
$("storm-range").hidden = $("window").value !== "storm";
/** Share links follow the window and the view (set on focus and click, before the download). */
function shareLinks() {
  const params = { ...windowParams(), bbox: bboxParam() };
  $("snapshot-link").href = paths.snapshot + qs(params);
  document.querySelectorAll("#map-exports a").forEach((a) => { a.href = paths.mapExport(a.dataset.format) + qs(params); });
  materialLinks(params);
}
for (const el of [$("snapshot-link"), ...document.querySelectorAll("#map-exports a"), $("material-csv"), $("shift-report-link")]) {
  el.addEventListener("focus", shareLinks);
  el.addEventListener("mousedown", shareLinks);
  el.addEventListener("click", shareLinks);
}

describeWindow();
setLive(true);
loadAll({ fit: true });
/** What is drawn, for tests and the benchmark (the canvas renderer leaves no DOM per feature). */
function summary() {
  const leaves = (group) => {
    const out = [];
    group.eachLayer((l) => (l.eachLayer ? l.eachLayer((x) => out.push(x)) : out.push(l)));
    return out;
  };
  const pieces = leaves(layers.pieces);
  return {
    pieces: pieces.length,
    piece_colors: [...new Set(pieces.map((l) => l.options.color))],
    observations: leaves(layers.observations).length,
    segments: leaves(layers.segments).length,
    spots: leaves(layers.spots).length,
    treated: leaves(layers.treated).length,
    trucks: leaves(layers.trucks).length,
    trail: leaves(layers.trail).length,
    tiles: Boolean(layers.tiles),
    treated_in_tiles: state.tileDrawn.treated,
    zoom: map.getZoom(),
  };
}
/** Each drawn piece's tooltip text and μ, for tests. */
function pieceTexts() {
  const out = [];
  layers.pieces.eachLayer((g) => g.eachLayer((l) => out.push({ mu: l.feature.properties.latest_mu, text: pieceTooltip(l.feature.properties, l) })));
  return out;
}
window.fm = { map, layers, state, reload: loadAll, config, summary, pieceTexts };

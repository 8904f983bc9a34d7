// The public road-condition map: reads only the OGC API - Features feed (/ogc), no log-in.
const config = JSON.parse(document.getElementById("fm-config").textContent);
const FEED = config.feed;
const CLASSES = config.mu_classes;
const SEGMENT_COLOR = "#ffd400";
const MAX_PAGES = 20;
const REFRESH_MS = 60_000;

const colorOf = (key) => (CLASSES.find((c) => c.key === key) || { color: "#888888" }).color;
const labelOf = (key) => (CLASSES.find((c) => c.key === key) || { label: key }).label;
const escapeHtml = (s) => String(s ?? "").replace(/[&<>"']/g, (ch) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[ch]);
const UNITS = config.units ?? { system: "metric", short: { unit: "m", m_per: 1 } };
/** A spot's length in the page's short unit (ft or m: FRICTIONMAP_UNITS). */
const fmtShort = (m) => `${Math.round(m / UNITS.short.m_per)} ${UNITS.short.unit}`;
const fmtTime = (ts) => (ts ? new Date(ts).toLocaleString(undefined, { month: "short", day: "numeric", hour: "2-digit", minute: "2-digit" }) : "–");

function say(text, kind = "info") {
  const el = document.getElementById("status");
  el.hidden = !text;
  el.className = `alert ${kind}`;
  el.textContent = text || "";
}

async function getJson(url) {
  const r = await fetch(url, { headers: { Accept: "application/geo+json, application/json" } });
  if (!r.ok) throw new Error(`${r.status} ${r.statusText} for ${new URL(url, location.href).pathname}`);
  return r.json();
}

/** Every feature of a collection in the box, following the feed's next links. */
async function allItems(collection, bbox) {
  let url = `${FEED}/collections/${collection}/items?f=json&limit=1000&bbox=${bbox}`;
  const features = [];
  for (let page = 0; url && page < MAX_PAGES; page += 1) {
    const doc = await getJson(url);
    features.push(...doc.features);
    const next = (doc.links || []).find((l) => l.rel === "next");
    url = next ? next.href : null;
  }
  return features;
}

function renderLegend() {
  document.getElementById("legend").innerHTML = CLASSES.map((c, i) => {
    const bound = c.min_mu === null ? ` (μ < ${CLASSES[i - 1].min_mu})` : ` (μ ≥ ${c.min_mu})`;
    return `<li><svg class="swatch" width="14" height="14" aria-hidden="true"><rect width="14" height="14" fill="${escapeHtml(c.color)}"></rect></svg>${escapeHtml(c.label)}${bound}</li>`;
  }).join("");
  document.getElementById("delay").textContent = config.delay_text;
  document.getElementById("window-h").textContent = String(config.window_h);
}

function renderSpots(map, spots) {
  const open = spots.filter((f) => f.properties.treatment !== "fully");
  document.getElementById("spots-count").textContent = `(${open.length})`;
  const list = document.getElementById("spots");
  list.innerHTML = "";
  if (!open.length) {
    list.innerHTML = '<li class="muted">None in view.</li>';
    return;
  }
  for (const f of open) {
    const p = f.properties;
    const li = document.createElement("li");
    const btn = document.createElement("button");
    btn.type = "button";
    btn.className = "linkish";
    btn.textContent = `${labelOf(p.severity)}, ${fmtShort(p.length_m)}, ${p.treatment === "not" ? "untreated" : "partly treated"} · ${fmtTime(p.seen_from)}`;
    btn.addEventListener("click", () => map.fitBounds(L.geoJSON(f).getBounds(), { maxZoom: 17 }));
    li.append(btn);
    list.append(li);
  }
}

function start() {
  renderLegend();
  const map = L.map("map", { preferCanvas: true });
  if (config.tile_url) {
    L.tileLayer(config.tile_url, { maxZoom: 19, attribution: "&copy; OpenStreetMap contributors" }).addTo(map);
  }
  L.control.scale({ imperial: UNITS.system === "us", metric: UNITS.system !== "us" }).addTo(map);
  const roads = L.geoJSON(null, {
    style: (f) => ({ color: colorOf(f.properties.mu_class), weight: 6, opacity: 0.9 }),
    onEachFeature: (f, layer) => layer.bindTooltip(`${labelOf(f.properties.mu_class)} · measured ${fmtTime(f.properties.measured_at)}${f.properties.treated ? " · treated" : ""}`),
  }).addTo(map);
  const segments = L.geoJSON(null, { style: () => ({ color: SEGMENT_COLOR, weight: 12, opacity: 0.45 }) }).addTo(map);
  const spots = L.geoJSON(null, {
    style: (f) => ({ color: colorOf(f.properties.severity), weight: 3, dashArray: "4 4" }),
  }).addTo(map);
  segments.bringToBack();

  let loading = null;
  async function load() {
    const b = map.getBounds();
    const clamp = (v, limit) => Math.max(-limit, Math.min(limit, v)).toFixed(5);
    const bbox = [clamp(b.getWest(), 180), clamp(b.getSouth(), 90), clamp(b.getEast(), 180), clamp(b.getNorth(), 90)].join(",");
    try {
      const [r, s, t] = await Promise.all([allItems("road_conditions", bbox), allItems("slippery_spots", bbox), allItems("treatment_segments", bbox)]);
      for (const [layer, data] of [[roads, r], [spots, s], [segments, t]]) {
        layer.clearLayers();
        layer.addData({ type: "FeatureCollection", features: data });
      }
      renderSpots(map, s);
      document.getElementById("as-of").textContent = `Updated ${fmtTime(new Date().toISOString())}.`;
      document.getElementById("map").dataset.roads = String(r.length);
      say(r.length ? "" : "No road-condition measurements in view yet.");
    } catch (err) {
      say(`Could not load the road conditions: ${err.message}`, "error");
    }
  }
  const reload = () => { loading = loading || load().finally(() => { loading = null; }); };

  getJson(`${FEED}/collections/road_conditions?f=json`).then((c) => {
    const box = c.extent && c.extent.spatial && c.extent.spatial.bbox[0];
    if (box) map.fitBounds([[box[1], box[0]], [box[3], box[2]]], { padding: [20, 20] });
    else map.setView([45.0, -93.3], 9);
    map.on("moveend", reload);
    reload();
    setInterval(reload, REFRESH_MS);
  }).catch((err) => {
    map.setView([45.0, -93.3], 9);
    say(`Could not reach the feed: ${err.message}`, "error");
  });
}

start();

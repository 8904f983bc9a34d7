// Shared page pieces: the header, messages, μ colours, time and distance formatting, the base map.
import { api, config } from "./api.js";
import { paths } from "./paths.js";

export const MU_THRESHOLD = Number(config.mu_threshold ?? 0.4);

/** Road surface classes of the legend, by μ (report §3.1: applicator on below the threshold). */
export const MU_CLASSES = [
  { key: "dry", label: "dry", min: 0.6, color: "#1a9850" },
  { key: "wet", label: "wet", min: MU_THRESHOLD, color: "#3288bd" },
  { key: "snow", label: "snow", min: 0.2, color: "#f46d43" },
  { key: "ice", label: "ice", min: -Infinity, color: "#7b0a2a" },
];
export const SEGMENT_COLOR = "#ffd400";

export function muClass(mu) {
  if (mu === null || mu === undefined || Number.isNaN(mu)) return null;
  return MU_CLASSES.find((c) => mu >= c.min);
}
export function muColor(mu) {
  const c = muClass(mu);
  return c ? c.color : "#888888";
}

export function escapeHtml(s) {
  return String(s ?? "").replace(/[&<>"']/g, (ch) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[ch]);
}

/** "4 min ago" style age of a timestamp. */
export function age(ts, now = Date.now()) {
  if (!ts) return "never";
  const s = Math.max(0, (now - new Date(ts).getTime()) / 1000);
  if (s < 90) return `${Math.round(s)} s ago`;
  if (s < 5400) return `${Math.round(s / 60)} min ago`;
  if (s < 172800) return `${Math.round(s / 3600)} h ago`;
  return `${Math.round(s / 86400)} days ago`;
}
export function fmtTime(ts) {
  if (!ts) return "–";
  return new Date(ts).toLocaleString(undefined, { month: "short", day: "numeric", hour: "2-digit", minute: "2-digit" });
}
export function fmtLength(m) {
  if (m === null || m === undefined) return "–";
  return m >= 1000 ? `${(m / 1000).toFixed(2)} km` : `${Math.round(m)} m`;
}

/** Show a message in a page's live region (role=status or role=alert). */
export function say(el, text, kind = "info") {
  if (!el) return;
  el.hidden = !text;
  el.className = `alert ${kind}`;
  el.textContent = text || "";
}

/** Fill the page header: navigation for the user's role, who is logged in, log out. */
export function renderHeader(active) {
  const user = config.user;
  const header = document.querySelector("header.app-header");
  if (!header) return;
  const links = [
    ["map", "/map", "Friction map"],
    ["editor", "/editor", "Route editor"],
    ["alerts", "/alerts", "Alerts"],
  ];
  header.innerHTML = `
    <a class="brand" href="/map">frictionmap</a>
    <nav aria-label="Pages">${links
      .map(([k, href, label]) => `<a href="${href}"${k === active ? ' aria-current="page"' : ""}>${label}</a>`)
      .join("")}</nav>
    <div class="who">${user ? `<span>${escapeHtml(user.username)}</span><span class="role-badge" data-role="${escapeHtml(user.role)}">${escapeHtml(user.role)}</span>
      <button type="button" id="logout">Log out</button>` : ""}</div>`;
  const btn = header.querySelector("#logout");
  if (btn) {
    btn.addEventListener("click", async () => {
      try { await api(paths.logout, { method: "POST" }); } finally { location.assign("/login"); }
    });
  }
}

/** A Leaflet map with the configured base layer (none when the tile URL is empty). */
export function makeMap(el, options = {}) {
  const map = L.map(el, { preferCanvas: true, zoomControl: true, ...options });
  if (config.tile_url) {
    L.tileLayer(config.tile_url, {
      maxZoom: 19,
      attribution: config.tile_attribution || "&copy; OpenStreetMap contributors",
      // a tile that fails (offline) leaves the map usable: our layers draw on top of nothing
      errorTileUrl: "data:image/gif;base64,R0lGODlhAQABAAAAACw=",
    }).addTo(map);
  }
  const us = config.display?.units?.system === "us"; // the page's units (FRICTIONMAP_UNITS)
  L.control.scale({ imperial: us, metric: !us }).addTo(map);
  return map;
}

/** The legend of μ classes, treatment segments and spots, as a Leaflet control. */
export function legendControl() {
  const ctl = L.control({ position: "bottomright" });
  ctl.onAdd = () => {
    const div = L.DomUtil.create("div", "legend");
    div.setAttribute("role", "group");
    div.setAttribute("aria-label", "Legend");
    const rows = MU_CLASSES.map((c, i) => {
      const hi = i === 0 ? "" : ` – ${MU_CLASSES[i - 1].min.toFixed(2)}`;
      const range = c.min === -Infinity ? `μ < ${MU_CLASSES[i - 1].min.toFixed(2)}` : (i === 0 ? `μ ≥ ${c.min.toFixed(2)}` : `μ ${c.min.toFixed(2)}${hi}`);
      return `<div><span class="sw" style="background:${c.color}"></span>${c.label} <span class="muted">${range}</span></div>`;
    }).join("");
    div.innerHTML = `<h3>Road friction μ</h3>${rows}
      <div><span class="sw segment"></span>treatment segment</div>
      <div><span class="sw spot"></span>untreated slippery spot</div>`;
    return div;
  };
  return ctl;
}

/** Distance in metres between two [lat, lon] (haversine). */
export function distanceM(a, b) {
  const R = 6371008.8;
  const toR = Math.PI / 180;
  const dLat = (b[0] - a[0]) * toR;
  const dLon = (b[1] - a[1]) * toR;
  const h = Math.sin(dLat / 2) ** 2 + Math.cos(a[0] * toR) * Math.cos(b[0] * toR) * Math.sin(dLon / 2) ** 2;
  return 2 * R * Math.asin(Math.sqrt(h));
}

// Shared page pieces: the header, messages, time formatting, the base map. The μ classes,
// legend and units are in display.js (served by the server from domain/display.py).
import { api, config } from "./api.js";
import { paths } from "./paths.js";

export const SEGMENT_COLOR = "#ffd400";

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

// The newest alerts (issue 18: untreated spots, trucks offline, flagged wheels) on the
// supervisor map, so the supervisor sees them where they look; /alerts has the rest.
import { api, qs } from "./api.js";
import { paths } from "./paths.js";
import { escapeHtml, fmtTime } from "./common.js";

const SHOWN = 5;
const REFRESH_S = 60;
const KIND = {
  untreated_spot: "Untreated spot",
  truck_offline: "Truck offline",
  wheel_flagged: "Wheel flagged",
};

const $ = (id) => document.getElementById(id);

async function load() {
  const list = $("alerts-list");
  const none = $("alerts-none");
  if (!list || !none) return;
  let alerts;
  try {
    alerts = await api(paths.alerts + qs({ limit: SHOWN }));
  } catch (err) {
    none.hidden = false;
    none.textContent = `Could not load the alerts: ${err.message}`;
    return;
  }
  list.innerHTML = "";
  for (const a of alerts) {
    const li = document.createElement("li");
    li.dataset.kind = a.kind;
    li.innerHTML = `<span class="title">${escapeHtml(KIND[a.kind] ?? a.kind)}</span>
      <span class="muted">${escapeHtml(a.summary)}</span>
      <span class="muted">${escapeHtml(fmtTime(a.occurred_at))}</span>`;
    list.appendChild(li);
  }
  none.hidden = alerts.length > 0;
  none.textContent = "No alerts yet.";
  document.body.dataset.alerts = String(alerts.length);
}

load();
setInterval(load, REFRESH_S * 1000);

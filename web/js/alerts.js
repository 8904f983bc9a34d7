// The alerts page: my e-mail subscriptions by route, recent alerts; for admins, webhooks
// and the delivery log (status, tries, last error, next try).
import { api, config } from "./api.js";
import { paths } from "./paths.js";
import { escapeHtml, fmtTime, renderHeader, say } from "./common.js";

const alertPaths = {
  alerts: "/api/v1/alerts",
  subscriptions: "/api/v1/alerts/subscriptions",
  subscription: (routeId) => `/api/v1/alerts/subscriptions/${routeId}`,
  webhooks: "/api/v1/alerts/webhooks",
  webhook: (id) => `/api/v1/alerts/webhooks/${id}`,
  deliveries: "/api/v1/alerts/deliveries",
};

renderHeader("alerts");
const statusEl = document.getElementById("alerts-status");
const isAdmin = config.user?.role === "admin";
const KIND_WORDS = {
  untreated_spot: "untreated spot",
  truck_offline: "truck offline",
  wheel_flagged: "wheel flagged",
};

async function loadSubscriptions() {
  const [subs, routes] = await Promise.all([api(alertPaths.subscriptions), api(paths.routes)]);
  const select = document.getElementById("sub-route");
  select.innerHTML = routes.items.length
    ? routes.items.map((r) => `<option value="${r.id}">${escapeHtml(r.name)}</option>`).join("")
    : `<option value="">no routes yet</option>`;
  document.querySelector("#sub-form button[type=submit]").disabled = !routes.items.length;
  const body = document.getElementById("subs-body");
  body.innerHTML = subs.length
    ? subs.map((s) => `<tr><td>${escapeHtml(s.route)}</td><td>${escapeHtml(s.email)}</td>
        <td><button type="button" data-unsubscribe="${s.route_id}" aria-label="Stop alerts of ${escapeHtml(s.route)}">Stop</button></td></tr>`).join("")
    : `<tr><td colspan="3" class="muted">No subscriptions yet.</td></tr>`;
}

async function loadRecent() {
  const alerts = await api(alertPaths.alerts + "?limit=20");
  document.getElementById("recent-list").innerHTML = alerts.length
    ? alerts.map((a) => `<li><strong>${escapeHtml(KIND_WORDS[a.kind] || a.kind)}</strong>
        ${escapeHtml(fmtTime(a.occurred_at))}: ${escapeHtml(a.summary)}</li>`).join("")
    : `<li class="muted">No alerts yet.</li>`;
}

async function loadWebhooks() {
  const hooks = await api(alertPaths.webhooks);
  document.getElementById("hooks-body").innerHTML = hooks.length
    ? hooks.map((h) => `<tr><td class="target">${escapeHtml(h.url)}</td><td>${escapeHtml(h.description)}</td>
        <td>${escapeHtml(fmtTime(h.created_at))} by ${escapeHtml(h.created_by)}</td>
        <td><button type="button" data-delete-hook="${h.id}" aria-label="Delete webhook ${escapeHtml(h.url)}">Delete</button></td></tr>`).join("")
    : `<tr><td colspan="4" class="muted">No webhooks.</td></tr>`;
}

async function loadLog() {
  const rows = await api(alertPaths.deliveries + "?limit=200");
  document.getElementById("log-body").innerHTML = rows.length
    ? rows.map((d) => `<tr data-delivery="${d.id}" data-status="${escapeHtml(d.status)}">
        <td>${escapeHtml(KIND_WORDS[d.kind] || d.kind)}: ${escapeHtml(d.summary)}</td>
        <td class="target">${escapeHtml(d.channel)} ${escapeHtml(d.target)}</td>
        <td class="status-${escapeHtml(d.status)}">${escapeHtml(d.status)}</td>
        <td>${d.attempts}</td>
        <td>${escapeHtml(d.last_error) || "–"}</td>
        <td>${d.next_attempt_at ? escapeHtml(fmtTime(d.next_attempt_at)) : "–"}</td></tr>`).join("")
    : `<tr><td colspan="6" class="muted">Nothing delivered yet.</td></tr>`;
}

async function guarded(work) {
  try {
    await work();
  } catch (err) {
    say(statusEl, err.message, "error");
  }
}

document.getElementById("sub-form").addEventListener("submit", (ev) => {
  ev.preventDefault();
  const routeId = document.getElementById("sub-route").value;
  const email = document.getElementById("sub-email").value.trim();
  guarded(async () => {
    await api(alertPaths.subscription(routeId), { method: "PUT", body: { email } });
    say(statusEl, `Alerts of this route now go to ${email}.`, "ok");
    await loadSubscriptions();
  });
});

document.getElementById("subs-body").addEventListener("click", (ev) => {
  const id = ev.target.closest("[data-unsubscribe]")?.dataset.unsubscribe;
  if (!id) return;
  guarded(async () => {
    await api(alertPaths.subscription(id), { method: "DELETE" });
    say(statusEl, "Subscription stopped.", "ok");
    await loadSubscriptions();
  });
});

if (isAdmin) {
  document.querySelectorAll("[data-admin]").forEach((el) => { el.hidden = false; });
  document.getElementById("hook-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    const url = document.getElementById("hook-url").value.trim();
    const description = document.getElementById("hook-description").value.trim();
    guarded(async () => {
      const hook = await api(alertPaths.webhooks, { method: "POST", body: { url, description } });
      const secretEl = document.getElementById("hook-secret");
      secretEl.hidden = false;
      secretEl.textContent = `Webhook added. Its signing secret (shown only now): ${hook.secret}`;
      await loadWebhooks();
    });
  });
  document.getElementById("hooks-body").addEventListener("click", (ev) => {
    const id = ev.target.closest("[data-delete-hook]")?.dataset.deleteHook;
    if (!id) return;
    guarded(async () => {
      await api(alertPaths.webhook(id), { method: "DELETE" });
      say(statusEl, "Webhook deleted.", "ok");
      await Promise.all([loadWebhooks(), loadLog()]);
    });
  });
  document.getElementById("log-refresh").addEventListener("click", () => guarded(loadLog));
}

guarded(async () => {
  await Promise.all([loadSubscriptions(), loadRecent(), ...(isAdmin ? [loadWebhooks(), loadLog()] : [])]);
}).finally(() => {
  document.body.dataset.ready = "true";
});

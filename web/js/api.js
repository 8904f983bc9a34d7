// The one place that talks to the fleet server's JSON API, and turns its errors into plain words.

const cfgEl = document.getElementById("fm-config");
/** Page configuration injected by the server (tile URL, μ threshold, the user, API base). */
export const config = cfgEl ? JSON.parse(cfgEl.textContent) : {};
export const API = config.api_base || "/api/v1";

/** An API failure with a message a person can act on. */
export class ApiError extends Error {
  constructor(status, message, body) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.body = body;
  }
}

function detailText(body) {
  if (!body) return "";
  if (typeof body === "string") return body;
  // RFC 9457 problem details, or FastAPI's {"detail": ...}
  const parts = [];
  if (body.title && !body.detail) parts.push(body.title);
  const d = body.detail;
  if (typeof d === "string") parts.push(d);
  else if (Array.isArray(d)) {
    for (const e of d.slice(0, 3)) {
      const where = Array.isArray(e.loc) ? e.loc.filter((x) => x !== "body").join(" › ") : "";
      parts.push(where ? `${where}: ${e.msg}` : e.msg);
    }
  }
  if (Array.isArray(body.errors)) {
    for (const e of body.errors.slice(0, 3)) {
      const where = e.field || e.loc || e.pointer || "";
      parts.push(where ? `${Array.isArray(where) ? where.join(" › ") : where}: ${e.message || e.msg}` : (e.message || e.msg));
    }
  }
  return parts.filter(Boolean).join("; ");
}

/** A sentence for an HTTP status and the server's explanation. */
export function plainWords(status, body) {
  const why = detailText(body);
  switch (status) {
    case 0: return "The server could not be reached. Check the network connection and try again.";
    case 400: return `The request was not accepted${why ? ": " + why : "."}`;
    case 401: return "You are not logged in, or your session has ended. Please log in again.";
    case 403: return `Your account is not allowed to do this${config.user ? ` (you are logged in as a ${config.user.role})` : ""}.` + (why ? ` The server said: ${why}` : "");
    case 404: return `That was not found on the server${why ? ": " + why : "."} It may have been deleted.`;
    case 409: return `This conflicts with a change already on the server${why ? ": " + why : "."} Reload and try again.`;
    case 412: return "Someone else changed this meanwhile. Reload to see their change.";
    case 413: return "That is too large for the server to accept.";
    case 422: return `Some values were not accepted${why ? ": " + why : "."}`;
    default:
      if (status >= 500) return "The server had a problem and could not do this. Try again in a moment.";
      return `The server answered ${status}${why ? ": " + why : "."}`;
  }
}

/**
 * fetch() a JSON API path. Throws ApiError with plain words on failure.
 * @param {string} path  path under the API base, or an absolute path starting with "/"
 */
export async function api(path, { method = "GET", body, headers = {}, raw = false, signal } = {}) {
  const url = path.startsWith("/") && !path.startsWith(API) && !path.startsWith("/api") ? API + path : path;
  const init = { method, headers: { Accept: "application/json", ...headers }, credentials: "same-origin", signal };
  if (body !== undefined) {
    if (body instanceof URLSearchParams || body instanceof FormData) init.body = body;
    else {
      init.body = JSON.stringify(body);
      init.headers["Content-Type"] = "application/json";
    }
  }
  let response;
  try {
    response = await fetch(url, init);
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiError(0, plainWords(0), null);
  }
  if (raw && response.ok) return response;
  const text = await response.text();
  let data = null;
  if (text) {
    try { data = JSON.parse(text); } catch { data = text; }
  }
  if (!response.ok) {
    if (response.status === 401 && !location.pathname.startsWith("/login")) {
      const next = encodeURIComponent(location.pathname + location.search);
      setTimeout(() => location.assign(`/login?next=${next}`), 1500);
    }
    throw new ApiError(response.status, plainWords(response.status, data), data);
  }
  return data;
}

/** Query string from an object, skipping empty values. */
export function qs(params) {
  const sp = new URLSearchParams();
  for (const [k, v] of Object.entries(params)) {
    if (v !== undefined && v !== null && v !== "") sp.set(k, v instanceof Date ? v.toISOString() : String(v));
  }
  const s = sp.toString();
  return s ? "?" + s : "";
}

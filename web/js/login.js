// The log-in form: posts the credentials, then goes where the user was heading.
import { api } from "./api.js";
import { paths } from "./paths.js";
import { say } from "./common.js";

const form = document.getElementById("login-form");
const errorEl = document.getElementById("login-error");

/**
 * Where to go after log-in: a path on this origin, as the browser itself resolves it.
 * Backslashes and control characters are refused first (browsers read `\` as `/` and drop
 * tabs and newlines, so `/\evil.example` or `/\t/evil.example` would leave the origin).
 */
export function safeNext(raw, fallback = "/map") {
  if (!raw || /[\\\u0000-\u001f\u007f]/.test(raw) || !raw.startsWith("/") || raw.startsWith("//")) {
    return fallback;
  }
  const url = new URL(raw, location.origin);
  return url.origin === location.origin ? url.pathname + url.search + url.hash : fallback;
}

function nextUrl() {
  return safeNext(new URLSearchParams(location.search).get("next"));
}

form.addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const username = form.username.value.trim();
  const password = form.password.value;
  if (!username || !password) {
    say(errorEl, "Enter your user name and password.", "error");
    (username ? form.password : form.username).focus();
    return;
  }
  const button = document.getElementById("login-submit");
  button.disabled = true;
  try {
    await api(paths.login, { method: "POST", body: { username, password } });
    location.assign(nextUrl());
  } catch (err) {
    const text = err.status === 429
      ? `Too many log-in attempts: ${err.body?.detail ?? "wait a little and try again."}`
      : err.status === 401 || err.status === 400
        ? "The user name or password is not right. Check them and try again."
        : err.message;
    say(errorEl, text, "error");
    form.password.select();
    form.password.focus();
  } finally {
    button.disabled = false;
  }
});

// The log-in form: posts the credentials, then goes where the user was heading.
import { api } from "./api.js";
import { paths } from "./paths.js";
import { say } from "./common.js";

const form = document.getElementById("login-form");
const errorEl = document.getElementById("login-error");

function nextUrl() {
  const next = new URLSearchParams(location.search).get("next") || "/map";
  return next.startsWith("/") && !next.startsWith("//") ? next : "/map";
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
    const text = err.status === 401 || err.status === 400 || err.status === 403
      ? "The user name or password is not right. Check them and try again."
      : err.message;
    say(errorEl, text, "error");
    form.password.select();
    form.password.focus();
  } finally {
    button.disabled = false;
  }
});

// The dashboard's entry point: the token box, the health dot and a hash router over the views.
//
// Routes: #/ (experiments), #/experiments/<id>, #/replay/<id>?generation=&individual=,
// #/study?ids=a,b, #/submit, #/workers. Each view's mount(root, arg, query) returns a cleanup
// function that stops its polling.
// Also #/compare?ids=a,b&x=field (the spec fields the experiments differ in), #/sweeps and
// #/sweeps/<id> (a sweep's curves by configuration).

import { api, ApiError, canWrite, getToken, poll, setToken, TOKEN_EVENT } from "./api.js";
import { applyWriteState, errorBox, h, replace } from "./dom.js";
import * as compare from "./compare.js";
import * as experiment from "./experiment.js";
import * as list from "./list.js";
import * as replay from "./replay.js";
import * as study from "./study.js";
import * as submit from "./submit.js";
import * as sweep from "./sweep.js";
import * as workers from "./workers.js";

const ROUTES = [
  [/^\/?$/, "list", list],
  [/^\/experiments\/?$/, "list", list],
  [/^\/experiments\/([^/]+)$/, "list", experiment],
  [/^\/replay\/([^/]+)$/, "list", replay],
  [/^\/sweeps\/?$/, "sweeps", sweep],
  [/^\/sweeps\/([^/]+)$/, "sweeps", sweep],
  [/^\/study$/, "study", study],
  [/^\/compare$/, "compare", compare],
  [/^\/submit$/, "submit", submit],
  [/^\/workers$/, "workers", workers],
];

let cleanup = null;

function route() {
  const hash = window.location.hash.replace(/^#/, "") || "/";
  const [path, queryText = ""] = hash.split("?");
  const query = new URLSearchParams(queryText);
  const root = document.getElementById("view");
  if (cleanup) cleanup();
  cleanup = null;
  window.scrollTo(0, 0);
  for (const [pattern, nav, view] of ROUTES) {
    const match = path.match(pattern);
    if (!match) continue;
    for (const link of document.querySelectorAll("[data-nav]")) {
      link.classList.toggle("active", link.dataset.nav === nav);
    }
    replace(root);
    const arg = match[1] === undefined ? undefined : decodeURIComponent(match[1]);
    cleanup = view.mount(root, arg, query) || null;
    applyWriteState(root);
    return;
  }
  replace(root, errorBox({ message: `no page ${path}` }, { title: "Not found" }),
          h("p", {}, h("a", { href: "#/" }, "Back to the experiments")));
}

function tokenBox() {
  const form = document.getElementById("token-form");
  const input = document.getElementById("token-input");
  const state = document.getElementById("token-state");
  const save = document.getElementById("token-save");
  const forget = document.getElementById("token-forget");
  const show = (text, cls) => {
    state.textContent = text;
    state.className = `token-state ${cls}`;
  };
  const refresh = () => {
    const has = canWrite();
    input.hidden = has;
    save.hidden = has;
    forget.hidden = !has;
    if (!has) show("read-only", "none");
    applyWriteState(document);
  };
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const token = input.value.trim();
    if (!token) return;
    setToken(token);
    input.value = "";
    show("checking token…", "checking");
    show(...(await checkToken()));
  });
  forget.addEventListener("click", () => setToken(""));
  window.addEventListener(TOKEN_EVENT, refresh);
  window.addEventListener("storage", refresh); // another tab saved or forgot it
  refresh();
  if (getToken()) checkToken().then((result) => show(...result));
}

// A write to an experiment that cannot exist: a valid token gets 404, a wrong one 401.
// Nothing is changed either way.
async function checkToken() {
  try {
    await api("/experiments/dashboard-token-check/pause", { method: "POST" });
    return ["write access", "ok"];
  } catch (error) {
    if (error instanceof ApiError && error.status === 404) return ["write access", "ok"];
    if (error instanceof ApiError && error.status === 401) return ["token refused by the server", "bad"];
    return ["token not checked (server unreachable)", "checking"];
  }
}

function healthDot() {
  const dot = document.getElementById("health");
  poll(async (signal) => {
    try {
      const health = await api("/health", { signal });
      dot.className = "health ok";
      dot.title = "server healthy: database ok" + (health.redis ? ", Redis ok" : "");
    } catch (error) {
      if (error.name === "AbortError") throw error;
      dot.className = "health bad";
      const body = error.body || {};
      const detail = body.database?.error || body.redis?.error || error.message;
      dot.title = `server unhealthy: ${detail}`;
    }
  }, 10000);
}

tokenBox();
healthDot();
window.addEventListener("hashchange", route);
route();

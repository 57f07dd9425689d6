// The REST API as seen from the browser: one fetch wrapper, the token, and its error shape.
//
// The token is typed in once and kept in localStorage; without it the dashboard is read-only.
// Every request carries it when present (servers with UMEVO_AUTH_READS=true need it for reads).

const TOKEN_KEY = "umevo.api-token";
export const TOKEN_EVENT = "umevo:token";

export function getToken() {
  try {
    return window.localStorage.getItem(TOKEN_KEY) || "";
  } catch {
    return ""; // storage disabled: read-only
  }
}

export function setToken(token) {
  try {
    if (token) window.localStorage.setItem(TOKEN_KEY, token);
    else window.localStorage.removeItem(TOKEN_KEY);
  } catch {
    // storage disabled: nothing kept
  }
  window.dispatchEvent(new CustomEvent(TOKEN_EVENT));
}

export const canWrite = () => getToken() !== "";

/** An error answer: `status`, `code` and `detail` ([{field, message, value, fix}]). */
export class ApiError extends Error {
  constructor(status, body) {
    const detail = Array.isArray(body?.detail) ? body.detail : [];
    const first = detail[0]?.message || (typeof body === "string" && body) || `HTTP ${status}`;
    super(first);
    this.status = status;
    this.body = body;
    this.code = body?.code || "http_error";
    this.detail = detail.length ? detail : [{ field: null, message: first, fix: null }];
  }
}

/** fetch() a route; the parsed JSON (or text) on 2xx, ApiError otherwise. */
export async function api(path, { method = "GET", body, contentType, headers = {}, signal } = {}) {
  const sent = { Accept: "application/json", ...headers };
  const token = getToken();
  if (token) sent.Authorization = `Bearer ${token}`;
  let payload;
  if (body !== undefined) {
    if (typeof body === "string") {
      payload = body;
      sent["Content-Type"] = contentType || "text/plain; charset=utf-8";
    } else {
      payload = JSON.stringify(body);
      sent["Content-Type"] = "application/json";
    }
  }
  let response;
  try {
    response = await fetch(path, { method, headers: sent, body: payload, signal, cache: "no-store" });
  } catch (error) {
    if (error.name === "AbortError") throw error;
    throw new ApiError(0, {
      code: "unreachable",
      detail: [{ field: null, message: `the server did not answer (${error.message})`,
                 fix: "check that umevo serve is running" }],
    });
  }
  const text = await response.text();
  let data = text;
  if (text && (response.headers.get("Content-Type") || "").includes("json")) {
    try {
      data = JSON.parse(text);
    } catch {
      data = text;
    }
  }
  if (!response.ok) throw new ApiError(response.status, data);
  return data;
}

/** Parse Prometheus text into {name: value} (labelled series as name{labels}). */
export function parseMetrics(text) {
  const out = {};
  for (const line of String(text).split("\n")) {
    if (!line || line.startsWith("#")) continue;
    const cut = line.lastIndexOf(" ");
    if (cut > 0) out[line.slice(0, cut)] = Number(line.slice(cut + 1));
  }
  return out;
}

/** A random Idempotency-Key (crypto.randomUUID needs a secure context; this does not). */
export function newKey() {
  const bytes = new Uint8Array(16);
  window.crypto.getRandomValues(bytes);
  return "dash-" + Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}

/**
 * Call `task(signal)` now and then every `everyMs` after each finishes, until stopped.
 * `task` returns false to stop polling (e.g. the experiment is final).
 */
export function poll(task, everyMs) {
  const controller = new AbortController();
  let timer = null;
  let stopped = false;
  const run = async () => {
    let again = true;
    try {
      again = (await task(controller.signal)) !== false;
    } catch (error) {
      if (error.name === "AbortError") return;
      console.error(error);
    }
    if (!stopped && again) timer = window.setTimeout(run, everyMs);
  };
  run();
  return () => {
    stopped = true;
    controller.abort();
    if (timer !== null) window.clearTimeout(timer);
  };
}

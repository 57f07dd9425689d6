// #/workers : the live RQ workers (or the local process pool), server health and throughput,
// and the workers quarantined because the coordinator's re-evaluation disproved a result.

import { api, parseMetrics, poll } from "./api.js";
import { ago, dateTime, errorBox, h, num, replace, table } from "./dom.js";

export function mount(root) {
  const health = h("div", { class: "cards", id: "health-cards" });
  const body = h("div", { id: "workers" });
  replace(root, h("div", { class: "page-head" }, h("h1", {}, "Workers")), health, body);

  const card = (label, value, note, cls) => h("div", { class: ["card", cls] },
    h("div", { class: "card-value" }, value), h("div", { class: "card-label" }, label),
    note ? h("div", { class: "card-note" }, note) : null);

  const refresh = async (signal) => {
    const pass = (e) => (e.name === "AbortError" ? Promise.reject(e) : e);
    const [info, state, metricsText] = await Promise.all([
      api("/workers", { signal }).catch(pass),
      api("/health", { signal }).catch((e) => (e.name === "AbortError" ? Promise.reject(e) : e.body || e)),
      api("/metrics", { signal }).catch(pass),
    ]);
    const metrics = typeof metricsText === "string" ? parseMetrics(metricsText) : {};
    const check = (c) => (c ? (c.ok ? "ok" : "down") : "not configured");
    replace(health,
      card("database", check(state?.database), state?.database?.error || "", state?.database?.ok ? "good" : "warn"),
      card("Redis", check(state?.redis), state?.redis?.error || "", state?.redis && !state.redis.ok ? "warn" : ""),
      card("evaluations / s", num(metrics.umevo_evaluations_per_second, 1), "last minute"),
      card("evaluations", metrics.umevo_evaluations_total === undefined ? "–" : String(metrics.umevo_evaluations_total), "all experiments"),
      card("queued jobs", metrics.umevo_queue_depth === undefined ? "–" : String(metrics.umevo_queue_depth), "in the RQ queue"),
      quarantineCard(metrics));
    if (info instanceof Error) {
      replace(body, errorBox(info, { title: "Could not list the workers" }));
      return true;
    }
    const quarantine = quarantineTable(info.quarantined || []);
    if (info.kind === "local") {
      replace(body, quarantine, h("p", { id: "local-workers" },
        h("strong", {}, `${info.processes} local evaluation process${info.processes === 1 ? "" : "es"}`),
        " in the server (no RQ: UMEVO_REDIS_URL is unset). Set it and run ",
        h("code", {}, "umevo worker"), " on other machines to distribute the evaluations."));
      return true;
    }
    const rows = info.workers.map((w) => h("tr", { "data-state": w.state },
      h("td", {}, w.name), h("td", {}, w.hostname || "–"),
      h("td", {}, h("span", { class: `badge worker-${w.state}` }, w.state),
        w.quarantined ? h("span", { class: "badge worker-quarantined", title: w.quarantine_reason || "" }, "quarantined") : null),
      h("td", {}, w.queues.join(", ")),
      h("td", { class: "num" }, String(w.successful_job_count)), h("td", { class: "num" }, String(w.failed_job_count)),
      h("td", { title: dateTime(w.last_heartbeat) }, ago(w.last_heartbeat))));
    replace(body, quarantine, info.workers.length
      ? table(["name", "host", "state", "queues", "jobs done", "jobs failed", "last seen"], rows, { class: "data", id: "worker-table" })
      : h("p", { class: "empty" }, "No RQ worker is alive. Start some with ", h("code", {}, "umevo worker"), "."));
    return true;
  };
  return poll(refresh, 2000);
}

// Results refused because re-evaluating them disproved them, and the workers quarantined so.
function quarantineCard(metrics) {
  const refused = metrics['umevo_rejected_results_total{reason="verification"}'];
  const workers = metrics.umevo_quarantined_workers;
  const bad = Boolean(workers);
  return h("div", { class: ["card", bad ? "warn" : ""], id: "quarantine-card" },
    h("div", { class: "card-value" }, workers === undefined ? "–" : String(workers)),
    h("div", { class: "card-label" }, "quarantined workers"),
    h("div", { class: "card-note" }, refused === undefined ? "" : `${refused} result${refused === 1 ? "" : "s"} disproved by re-evaluation`));
}

function quarantineTable(quarantined) {
  if (!quarantined.length) return null;
  const rows = quarantined.map((q) => h("tr", { "data-worker": q.worker },
    h("td", {}, h("span", { class: "badge worker-quarantined" }, q.worker)),
    h("td", {}, h("a", { href: `#/experiments/${encodeURIComponent(q.experiment_id)}` }, q.experiment_id)),
    h("td", { class: "num" }, `${q.generation} / ${q.batch}`),
    h("td", {}, q.reason),
    h("td", { title: dateTime(q.since) }, ago(q.since))));
  return h("div", { id: "quarantined" },
    h("h2", {}, "Quarantined workers"),
    h("p", {}, "A result of each did not survive the coordinator's re-evaluation: it was not stored, ",
      "and the worker's results for that experiment are refused."),
    table(["worker", "experiment", "generation / batch", "why", "since"], rows, { class: "data", id: "quarantined-table" }));
}

// #/?status=&archived=&tag=&page= : the experiments, a page of 200 at a time (the API's
// largest page), with their status, progress, best fitness and tags; the workers in use.
// Archived experiments are hidden unless the archived filter says otherwise; a click on a
// tag shows only the experiments with it. The filters and the page are kept in the URL hash,
// so a page is linkable and Back returns to it.

import { api, parseMetrics, poll } from "./api.js";
import { dateTime, errorBox, h, num, progressBar, replace, statusBadge, table } from "./dom.js";

const STATUSES = ["", "queued", "running", "paused", "completed", "cancelled", "failed"];
const PAGE = 200;
const ARCHIVED = [["false", "not archived"], ["true", "archived"], ["any", "archived or not"]];

/** The number of pages for `total` items (at least 1) and the 1-based page `offset` is on. */
export function pageOf(offset, total, size = PAGE) {
  return { page: Math.floor(offset / size) + 1, pages: Math.max(1, Math.ceil(total / size)) };
}

export function mount(root, _arg, query) {
  const selected = new Set();
  let items = [];
  let total = 0;
  const wanted = query?.get("status") || "";
  const shownArchived = query?.get("archived") || "false";
  const filter = { status: STATUSES.includes(wanted) ? wanted : "", text: "",
    archived: ARCHIVED.some(([value]) => value === shownArchived) ? shownArchived : "false",
    tag: query?.get("tag") || "" };
  let offset = Math.max(0, (Number.parseInt(query?.get("page") || "1", 10) || 1) - 1) * PAGE;

  const summary = h("div", { class: "cards", id: "summary" });
  const body = h("div", { id: "experiments" });
  const compare = h("a", { class: "button", id: "compare", href: "#/compare" }, "Compare specs");
  const study = h("a", { class: "button", id: "study", href: "#/study" }, "Study curves");
  const statusSelect = h(
    "select",
    { id: "status-filter", "aria-label": "status", onchange: (e) => { filter.status = e.target.value; goTo(0); } },
    STATUSES.map((st) => h("option", { value: st, selected: st === filter.status }, st || "any status")),
  );
  const archivedSelect = h(
    "select",
    { id: "archived-filter", "aria-label": "archived", onchange: (e) => { filter.archived = e.target.value; goTo(0); } },
    ARCHIVED.map(([value, label]) => h("option", { value, selected: value === filter.archived }, label)),
  );
  const tagFilter = h("span", { id: "tag-filter" });
  const renderTagFilter = () => replace(tagFilter, filter.tag ? h("button", {
    type: "button", class: "tag", title: "show every tag again",
    onclick: () => { filter.tag = ""; renderTagFilter(); goTo(0); } }, `tag: ${filter.tag} ×`) : null);
  renderTagFilter();
  const filterTag = (tag) => { filter.tag = tag; renderTagFilter(); goTo(0); };
  // the same pager above and below the (up to 200-row) table; ids on the top one
  const pagers = ["", "-bottom"].map((suffix) => {
    const info = h("span", { class: "page-info", id: suffix ? null : "page-info" });
    const prev = h("button", { type: "button", id: suffix ? null : "page-prev",
      onclick: () => goTo(offset - PAGE) }, "← Newer");
    const next = h("button", { type: "button", id: suffix ? null : "page-next",
      onclick: () => goTo(offset + PAGE) }, "Older →");
    return { info, prev, next, box: h("div", { class: "pager", id: `pager${suffix}` }, prev, info, next) };
  });
  const search = h("input", {
    type: "search", id: "name-filter", placeholder: "filter by name or id", "aria-label": "filter",
    oninput: (e) => { filter.text = e.target.value.trim().toLowerCase(); render(); },
  });
  replace(
    root,
    h("div", { class: "page-head" },
      h("h1", {}, "Experiments"),
      h("span", { class: "spacer" }),
      h("a", { class: "button primary", href: "#/submit" }, "New experiment")),
    summary,
    h("div", { class: "toolbar" }, statusSelect, archivedSelect, tagFilter, search, pagers[0].box, h("span", { class: "spacer" }),
      compare, study),
    body,
    pagers[1].box,
  );

  function updateCompare() {
    const ids = [...selected].map(encodeURIComponent).join(",");
    const count = selected.size ? ` (${selected.size})` : "";
    compare.textContent = `Compare specs${count}`;
    compare.href = `#/compare${ids ? `?ids=${ids}` : ""}`;
    compare.title = "the spec fields in which the selected experiments differ, and best fitness against one";
    study.textContent = `Study curves${count}`;
    study.href = `#/study${ids ? `?ids=${ids}` : ""}`;
  }

  /** Show the page starting at `to` (clamped), keeping the status filter; the hash follows. */
  function goTo(to) {
    offset = Math.max(0, Math.min(to, (pageOf(0, total).pages - 1) * PAGE));
    const params = new URLSearchParams();
    if (filter.status) params.set("status", filter.status);
    if (filter.archived !== "false") params.set("archived", filter.archived);
    if (filter.tag) params.set("tag", filter.tag);
    if (offset) params.set("page", String(pageOf(offset, total).page));
    const text = params.toString();
    window.history.replaceState(null, "", `#/${text ? `?${text}` : ""}`); // no remount
    refreshNow();
  }

  function renderPager() {
    const { page, pages } = pageOf(offset, total);
    for (const one of pagers) {
      one.box.hidden = pages <= 1 && offset === 0;
      one.info.textContent = items.length
        ? `page ${page} of ${pages} · ${offset + 1}–${offset + items.length} of ${total}`
        : `page ${page} of ${pages}`;
      one.prev.disabled = offset === 0;
      one.next.disabled = offset + PAGE >= total;
    }
  }

  function render() {
    const shown = items.filter((e) => !filter.text || e.name.toLowerCase().includes(filter.text)
      || e.id.toLowerCase().includes(filter.text));
    renderPager();
    if (!items.length && offset > 0 && total > 0) { // the page emptied (e.g. a filter): go back
      goTo(offset); // clamps to the last page there is
      return;
    }
    if (!items.length && (filter.status || filter.tag || filter.archived !== "false")) {
      const what = [filter.status, filter.archived === "true" ? "archived" : ""].filter(Boolean).join(" ");
      replace(body, h("p", { class: "empty" },
        `No ${what ? `${what} ` : ""}experiments${filter.tag ? ` tagged ${filter.tag}` : ""}.`));
      return;
    }
    if (!items.length) {
      replace(body, h("p", { class: "empty" }, "No experiments yet. ",
        h("a", { href: "#/submit" }, "Submit one"), " or run ", h("code", {}, "umevo submit SPEC"), ". ",
        h("span", { class: "muted" }, "(Archived experiments are hidden: choose “archived” above to see them.)")));
      return;
    }
    const rows = shown.map((e) => h("tr", { "data-id": e.id, class: `row-${e.status}` },
      h("td", {}, h("input", {
        type: "checkbox", "aria-label": `select ${e.name}`, checked: selected.has(e.id),
        onchange: (ev) => { if (ev.target.checked) selected.add(e.id); else selected.delete(e.id); updateCompare(); },
      })),
      h("td", {}, h("a", { href: `#/experiments/${encodeURIComponent(e.id)}`, class: "exp-link" }, e.name),
        h("div", { class: "muted small" }, e.id,
          e.group_id ? [" · ", h("a", { href: `#/sweeps/${encodeURIComponent(e.group_id)}`, class: "sweep-of" }, "its sweep")] : null,
          e.archived ? [" · ", h("span", { class: "archived-mark" }, "archived")] : null),
        e.tags.length ? h("div", { class: "tags-row" }, e.tags.map((tag) => h("button", {
          type: "button", class: "tag", title: `show only the experiments tagged ${tag}`,
          onclick: () => filterTag(tag) }, tag))) : null),
      h("td", {}, statusBadge(e.status)),
      h("td", { class: "progress-cell" }, progressBar(e.progress, `${e.current_generation} / ${e.generations}`)),
      h("td", { class: "num" }, num(e.best_fitness)),
      h("td", { class: "muted" }, dateTime(e.created_at)),
      h("td", {}, e.best_fitness === null ? null
        : h("a", { href: `#/replay/${encodeURIComponent(e.id)}`, class: "small" }, "replay best")),
    ));
    replace(body,
      table(["", "name", "status", "progress (generations)", "best fitness (m)", "created", ""], rows,
            { class: "data", id: "experiment-table" }),
      shown.length < items.length
        ? h("p", { class: "muted" }, `${shown.length} of this page's ${items.length} match the filter`) : null);
  }

  function renderSummary(workersInfo, metrics) {
    // Counts over all experiments come from /metrics; the listed page may be filtered.
    const counts = {};
    for (const st of STATUSES.slice(1)) {
      const value = metrics?.[`umevo_experiments{status="${st}"}`];
      if (value !== undefined) counts[st] = value;
    }
    if (!metrics) for (const e of items) counts[e.status] = (counts[e.status] || 0) + 1;
    const all = Object.values(counts).reduce((a, b) => a + b, 0);
    let workerText = "–";
    let workerNote = "";
    if (workersInfo?.kind === "rq") {
      const busy = workersInfo.workers.filter((w) => w.state === "busy").length;
      workerText = `${busy} of ${workersInfo.workers.length} busy`;
      workerNote = "RQ workers";
    } else if (workersInfo?.kind === "local") {
      // The local pool has no per-process state: it is all in use while anything runs.
      const busy = counts.running ? workersInfo.processes : 0;
      workerText = `${busy} of ${workersInfo.processes} busy`;
      workerNote = "local evaluation processes";
    } else if (workersInfo instanceof Error) {
      workerText = "unavailable";
      workerNote = workersInfo.message;
    }
    const rate = metrics?.umevo_evaluations_per_second;
    const queue = metrics?.umevo_queue_depth;
    const card = (label, value, note, id) => h("div", { class: "card", id },
      h("div", { class: "card-value" }, value), h("div", { class: "card-label" }, label),
      note ? h("div", { class: "card-note" }, note) : null);
    replace(summary,
      card("experiments", String(all), STATUSES.filter((st) => counts[st]).map((st) => `${counts[st]} ${st}`).join(", ")),
      card("running", String(counts.running || 0), counts.queued ? `${counts.queued} queued` : ""),
      h("a", { href: "#/workers", class: "card-link" }, card("workers", workerText, workerNote, "workers-card")),
      card("evaluations / s", rate === undefined ? "–" : num(rate, 1),
        queue === undefined ? "last minute" : `last minute; ${queue} jobs queued`));
  }

  const refresh = async (signal) => {
    const query = new URLSearchParams({ limit: String(PAGE), offset: String(offset) });
    if (filter.status) query.set("status", filter.status);
    if (filter.archived !== "false") query.set("archived", filter.archived);
    if (filter.tag) query.set("tag", filter.tag);
    try {
      const page = await api(`/experiments?${query}`, { signal });
      items = page.items;
      total = page.total;
      render();
    } catch (error) {
      if (error.name === "AbortError") throw error;
      replace(body, errorBox(error, { title: "Could not list the experiments" }));
    }
    const [workersInfo, metrics] = await Promise.all([
      api("/workers", { signal }).catch((e) => (e.name === "AbortError" ? Promise.reject(e) : e)),
      api("/metrics", { signal }).then(parseMetrics).catch((e) => (e.name === "AbortError" ? Promise.reject(e) : null)),
    ]);
    renderSummary(workersInfo, metrics);
  };
  let stop = poll(refresh, 2000);
  const refreshNow = () => { stop(); stop = poll(refresh, 2000); };
  updateCompare();
  return () => stop();
}

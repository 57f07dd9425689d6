// #/experiments/<id> : live fitness curves over the population's fitness distribution (zoom,
// pan, SVG / PNG export), the generations (CSV export), the best individual's utility
// polynomials (their dominant terms, each whole on demand: polynomials.js), the individuals of a chosen
// generation, pause / resume / cancel / extend (extend.js), and its tags, note, archiving and
// deletion (labels.js).

import { api, poll } from "./api.js";
import { outcome, SERIES, shareBar } from "./behaviours.js";
import { lineChart, zoomState } from "./chart.js";
import {
  applyWriteState, dateTime, duration, errorBox, FINAL, h, num, progressBar, replace, setAllowed,
  statusBadge, table, writeButton,
} from "./dom.js";
import { csv, download, fileName, pngBlob, svgMarkup } from "./export.js";
import { extendButton } from "./extend.js";
import { abstractVariables, utilities } from "./polynomials.js";
import { labelsPanel } from "./labels.js";

const POLL_MS = 1500;
const WAITING = new Set(["queued", "running"]);
const INDIVIDUALS_PAGE = 200;
const TABLE_ROWS = 300; // newest generations listed until 'show all'
// The population's fitness distribution behind the curves, widest band first.
const BANDS = [
  { label: "min–max", lower: "p0", upper: "p100", colour: "#e6ebf1" },
  { label: "10–90 %", lower: "p10", upper: "p90", colour: "#cdd6e1" },
  { label: "25–75 %", lower: "p25", upper: "p75", colour: "#aebccd" },
];
const MEDIAN = "#3e4d60";
// Which search evolves the experiment (spec.search; a spec without it is the paper's GA) and
// its settings, as [value, note] for a card.
export function searchOf(spec) {
  const search = spec?.search;
  if (!search || search.algorithm === "ga") {
    const ga = spec?.ga || {};
    return ["GA", `the paper's GA, ${ga.mutation || "creep"} mutation, population ${ga.population_size ?? 100}`];
  }
  const cma = search.cma || {};
  const covariance = cma.covariance === "full" ? "full covariance"
    : cma.covariance === "separable" ? "sep-CMA (diagonal)"
      : "covariance auto: full up to 100 genes, sep-CMA above";
  return ["CMA-ES", `${covariance}, σ0 ${cma.sigma0 ?? 0.5}, bound ${cma.bound ?? 20}, population ${spec?.ga?.population_size ?? 100}`];
}

// No seed: a 63-bit seed loses digits in JSON.parse (GET .../generations has it exactly).
const CSV_COLUMNS = ["generation", "status", "size", "evaluations", "best", "mean", "min", "std",
  "p10", "p25", "p50", "p75", "p90", "started_at", "finished_at", "wall_s"];

/** "verification 20, from 20 worker names", or the plain label when nothing was refused. */
function rejectedNote(exp) {
  const parts = Object.entries(exp.rejected_by_reason || {})
    .filter(([, n]) => n > 0).map(([reason, n]) => `${reason} ${n}`);
  if (!exp.rejected_results || !parts.length) return "worker results refused";
  const w = exp.rejected_workers || 0;
  return `${parts.join(", ")}${w ? `, from ${w} worker name${w === 1 ? "" : "s"}` : ""}`;
}

export function mount(root, id) {
  const path = `/experiments/${encodeURIComponent(id)}`;
  let exp = null;
  let gens = [];
  let best = null;
  let bestKey = null;
  let lastSignature = null;
  let chosen = null; // generation whose individuals are shown

  const title = h("h1", {}, id);
  const badge = h("span");
  const notice = h("div", { id: "notice" });
  const workersNote = h("div", { id: "workers-note" });
  const act = (action) => async () => {
    replace(notice);
    try {
      exp = await api(`${path}/${action}`, { method: "POST" });
      renderHead();
      if (!FINAL.has(exp.status) && stopped) restart();
    } catch (error) {
      replace(notice, errorBox(error, { title: `Could not ${action} the experiment` }));
    }
  };
  const pause = writeButton("Pause", act("pause"), { cls: "btn-pause", allowed: false });
  const resume = writeButton("Resume", act("resume"), { cls: "btn-resume", allowed: false });
  const cancel = writeButton("Cancel", act("cancel"), { cls: "btn-cancel danger", allowed: false });
  cancel.id = "cancel";
  pause.id = "pause";
  resume.id = "resume";
  const extend = extendButton(path, {
    current: () => exp,
    notice,
    done: (extended) => {
      exp = extended;
      renderHead();
      if (!FINAL.has(exp.status) && stopped) restart();
    },
  });
  const links = h("span", { class: "links" });
  const stats = h("div", { class: "cards", id: "stats" });
  const chart = h("div", { class: "chart-box", id: "fitness-chart" });
  const zoom = zoomState(() => renderChart());
  const zoomNote = h("span", { class: "muted small", id: "zoom-range" });
  const resetZoom = h("button", { type: "button", id: "chart-reset", disabled: true,
    title: "show every generation (or double-click the chart)",
    onclick: () => { zoom.range = null; renderChart(); } }, "Reset zoom");
  const chartSvg = () => chart.querySelector("svg");
  const exportSvg = h("button", { type: "button", id: "export-svg", title: "the chart as an SVG file",
    onclick: () => chartSvg() && download(svgMarkup(chartSvg()), `${fileName(id)}-fitness.svg`, "image/svg+xml") }, "SVG");
  const exportPng = h("button", { type: "button", id: "export-png", title: "the chart as a PNG image",
    onclick: async () => {
      if (!chartSvg()) return;
      try {
        download(await pngBlob(chartSvg()), `${fileName(id)}-fitness.png`);
      } catch (error) {
        replace(notice, errorBox(error, { title: "Could not draw the PNG" }));
      }
    } }, "PNG");
  const exportCsv = h("button", { type: "button", id: "export-csv", title: "every generation, as CSV",
    onclick: () => download(generationsCsv(), `${fileName(id)}-generations.csv`, "text/csv") }, "CSV");
  const genBox = h("div", { id: "generations" });
  const genScroll = h("div", { class: "scroll" }); // kept across polls: its scroll position stays
  let showAll = false;
  const genMore = h("button", { type: "button", class: "link small", hidden: true,
    onclick: () => { showAll = true; renderGenerations(); } });
  const bestBox = h("div", { id: "best" });
  const indBox = h("div", { id: "individuals" });
  // Drawn once a generation is chosen: no empty panel before.
  const indPanel = h("section", { class: "panel", id: "individuals-panel", hidden: true }, indBox);
  const specBox = h("pre", { class: "spec" });
  const labels = labelsPanel(id, async () => {
    exp = await api(path);
    renderHead();
  });
  const sweepLink = h("span", { id: "sweep-link" });

  replace(
    root,
    h("p", { class: "crumbs" }, h("a", { href: "#/" }, "Experiments"), " / ", id),
    h("div", { class: "page-head" }, title, badge, sweepLink, h("span", { class: "spacer" }), pause, resume, cancel,
      extend.element),
    notice,
    workersNote,
    links,
    stats,
    h("section", { class: "panel" },
      h("div", { class: "panel-head" }, h("h2", {}, "Fitness per generation"), zoomNote,
        h("span", { class: "spacer" }), resetZoom, exportSvg, exportPng),
      chart,
      h("p", { class: "muted small chart-help" },
        "Shaded: the population's fitness in each generation, from its worst to its best individual "
        + "(min–max), the middle 80 % (10th–90th percentile) and the middle half (25th–75th); the thin "
        + "line is the median. Drag across the chart to zoom into generations, Shift+drag to pan, "
        + "Ctrl+wheel or pinch to zoom at the pointer, double-click to reset (focused: + and - zoom, arrow "
        + "keys pan, 0 resets). Click a legend entry to hide or show it.")),
    h("div", { class: "columns" },
      h("section", { class: "panel" },
        h("div", { class: "panel-head" }, h("h2", {}, "Generations"), h("span", { class: "spacer" }), exportCsv),
        h("p", { class: "muted small" }, "Click a generation to list its individuals."), genBox),
      h("section", { class: "panel" }, h("h2", {}, "Best individual"), bestBox)),
    indPanel,
    labels.element,
    h("details", { class: "panel" }, h("summary", {}, "Spec (with defaults filled in)"), specBox),
  );

  function renderHead() {
    title.textContent = exp.name;
    replace(badge, statusBadge(exp.status));
    setAllowed(pause, ["queued", "running"].includes(exp.status));
    setAllowed(resume, exp.status === "paused");
    setAllowed(cancel, !FINAL.has(exp.status));
    extend.update(exp);
    const t = exp.timings;
    const card = (label, value, note) => h("div", { class: "card" },
      h("div", { class: "card-value" }, value), h("div", { class: "card-label" }, label),
      note ? h("div", { class: "card-note" }, note) : null);
    replace(stats,
      h("div", { class: "card wide" },
        progressBar(exp.progress, `${exp.current_generation} / ${exp.generations} generations`
          + (WAITING.has(exp.status) || exp.status === "completed" ? "" : `, ${exp.status}`)),
        h("div", { class: "card-label" }, "progress")),
      card("best fitness (m)", num(exp.best_fitness),
        exp.best ? `generation ${exp.best.generation}, individual ${exp.best.index}` : "none yet"),
      card("time running", duration(t.elapsed_s),
        t.started_at ? `paused time not counted; started ${dateTime(t.started_at)}` : "not started"),
      card("search", ...searchOf(exp.spec)),
      card("seed", String(exp.seed), exp.owner ? `owner ${exp.owner}` : ""),
      card("rejected results", String(exp.rejected_results), rejectedNote(exp)),
    );
    if (exp.error) stats.append(errorBox({ message: exp.error }, { title: "The experiment failed" }));
    for (const r of exp.rollbacks || []) {
      const reopened = r.reopened ? "The completed run was reopened: " : "";
      stats.append(h("div", { class: "rollback-box", role: "status", "data-epoch": String(r.epoch), "data-reopened": String(!!r.reopened) },
        h("strong", {}, `${reopened}Rolled back to generation ${r.from_generation} (from ${r.reached_generation}), ${dateTime(r.at)}`),
        h("div", {}, r.reason)));
    }
    replace(links,
      exp.best ? h("a", { class: "button", href: `#/replay/${encodeURIComponent(id)}`, id: "replay-best" }, "Replay the best") : null,
      exp.best ? h("a", { class: "button", href: `${path}/replay/arena.png`, target: "_blank", rel: "noopener" }, "Trails (PNG)") : null,
      h("a", { class: "button", href: `#/study?ids=${encodeURIComponent(id)}` }, "Compare in a study"));
    specBox.textContent = JSON.stringify(exp.spec, null, 2);
    labels.update(exp);
    replace(sweepLink, exp.group_id ? h("a", { href: `#/sweeps/${encodeURIComponent(exp.group_id)}`, class: "small" },
      "part of a sweep") : null,
    exp.archived ? h("span", { class: "badge", id: "archived-badge" }, "archived") : null,
    exp.tags.map((tag) => h("span", { class: "tag" }, tag)));
    applyWriteState(root);
  }

  function renderChart() {
    const done = gens.filter((g) => g.status === "complete");
    let top = -Infinity;
    const series = [
      { label: "best so far", colour: SERIES.bestSoFar, width: 1.6, dash: "6 3",
        points: done.map((g) => [g.generation, (top = Math.max(top, g.best ?? -Infinity))]) },
      { label: "best", colour: SERIES.best, points: done.map((g) => [g.generation, g.best]), width: 2.2 },
      { label: "mean", colour: SERIES.mean, points: done.map((g) => [g.generation, g.mean]) },
      { label: "median", colour: MEDIAN, width: 1.2,
        points: done.map((g) => [g.generation, g.quantiles?.p50 ?? null]) },
    ];
    const bands = BANDS.map((band) => ({ label: band.label, colour: band.colour,
      points: done.map((g) => [g.generation, g.quantiles?.[band.lower] ?? null, g.quantiles?.[band.upper] ?? null]) }));
    // The x axis grows with the run (with some room ahead) up to the spec's generations.
    const total = Math.max(1, (exp?.generations || 1) - 1);
    const reached = done.length ? done[done.length - 1].generation : 0;
    const xRange = [0, Math.min(total, Math.max(9, Math.ceil(reached * 1.15)))];
    const svg = lineChart({ series, bands, xRange, zoom, width: Math.max(480, chart.clientWidth || 900), height: 320 });
    replace(chart, svg);
    resetZoom.disabled = !zoom.range;
    zoomNote.textContent = zoom.range
      ? `generations ${Math.ceil(zoom.range[0])}–${Math.floor(zoom.range[1])} of 0–${xRange[1]}` : "";
  }

  function generationsCsv() {
    const value = (g, column) => (column.startsWith("p") && column.length === 3 ? g.quantiles?.[column] : g[column]);
    return csv(CSV_COLUMNS, gens.map((g) => CSV_COLUMNS.map((column) => value(g, column))));
  }

  function renderGenerations() {
    const newest = showAll ? [...gens].reverse() : gens.slice(-TABLE_ROWS).reverse();
    // An open generation of an experiment that is not running (paused, cancelled, failed)
    // is not being evaluated: its row says why instead of counting evaluations.
    const halted = exp && !WAITING.has(exp.status) ? exp.status : null;
    const evaluated = (g) => (g.status !== "complete" && halted ? "–" : `${g.evaluations} / ${g.size}`);
    const wall = (g) => (g.wall_s !== null ? `${g.wall_s.toFixed(2)} s` : halted || g.status);
    const rows = newest.map((g) => h("tr", {
      class: ["clickable", chosen === g.generation && "chosen"],
      "data-generation": g.generation,
      onclick: () => showIndividuals(g.generation, 0),
    },
    h("td", { class: "num" }, String(g.generation)),
    h("td", { class: "num" }, num(g.best)),
    h("td", { class: "num" }, num(g.mean)),
    h("td", { class: "num" }, num(g.quantiles?.p50)),
    h("td", { class: "num" }, num(g.min)),
    h("td", { class: "num" }, num(g.std)),
    h("td", { class: "num" }, evaluated(g)),
    h("td", { class: "num", "data-status": g.wall_s === null ? halted || g.status : "complete" }, wall(g)),
    h("td", {}, g.status === "complete" ? h("a", {
      href: `#/replay/${encodeURIComponent(id)}?generation=${g.generation}`,
      onclick: (e) => e.stopPropagation(), class: "small",
    }, "replay fittest") : null)));
    if (gens.length) {
      replace(genScroll, table(["gen", "best", "mean", "median", "min", "std", "evaluated", "wall", ""], rows,
        { class: "data compact", id: "generation-table" }));
      if (genScroll.parentNode !== genBox) replace(genBox, genScroll, genMore);
      genMore.hidden = showAll || gens.length <= TABLE_ROWS;
      genMore.textContent = `Show all ${gens.length} generations`;
      return;
    }
    replace(genBox, h("p", { class: "muted" }, exp && exp.status === "queued" ? "Queued: waiting for a coordinator." : "No generation yet."));
  }

  function renderBest() {
    if (!best) {
      replace(bestBox, h("p", { class: "muted" }, "No generation has completed yet."));
      return;
    }
    const termination = best.termination || {};
    const reasons = termination.reason || [];
    const copies = (best.copy_fitness || []).map((f, c) =>
      h("li", {}, `copy ${c}: ${num(f)} m, ${outcome(reasons[c], termination.step?.[c])}`));
    replace(bestBox,
      h("p", {}, h("strong", { class: "big", id: "best-fitness" }, `${num(best.fitness)} m`),
        ` generation ${best.generation}, individual ${best.index} `,
        h("a", { href: `#/replay/${encodeURIComponent(id)}?generation=${best.generation}&individual=${best.index}` }, "replay")),
      h("div", {}, h("span", { class: "muted" }, "behaviour usage "), shareBar(best.behaviour_share, { legend: true })),
      h("ul", { class: "plain small" }, copies),
      h("h3", {}, "Utility polynomials"),
      h("p", { class: "muted small" }, "S0…S7: IR readings, E: battery, x[B]: abstract variables; "
        + "the behaviour with the highest utility runs. Shown: each polynomial's largest terms."),
      h("div", { id: "utilities" }, utilities(best)),
      Object.keys(best.abstract_variables || {}).length ? h("h3", {}, "Abstract variables") : null,
      abstractVariables(best),
    );
  }

  async function showIndividuals(generation, offset) {
    chosen = generation;
    indPanel.hidden = false;
    renderGenerations();
    replace(indBox, h("h2", {}, `Generation ${generation}: individuals`), h("p", { class: "muted" }, "loading…"));
    try {
      const page = await api(`${path}/generations/${generation}/individuals?chromosomes=false&limit=${INDIVIDUALS_PAGE}&offset=${offset}`);
      const rows = page.items.map((ind) => h("tr", {},
        h("td", { class: "num" }, String(ind.index)),
        h("td", { class: "num" }, num(ind.fitness)),
        h("td", { class: "num small" }, (ind.copy_fitness || []).map((f) => num(f, 2)).join(" ")),
        h("td", { class: "small" }, (ind.termination?.reason || []).map((r) => outcome(r)).join(", ")),
        h("td", {}, shareBar(ind.behaviour_share)),
        h("td", { class: "small muted" }, ind.worker || ""),
        h("td", {}, h("a", {
          href: `#/replay/${encodeURIComponent(id)}?generation=${generation}&individual=${ind.index}`, class: "small",
        }, "replay"))));
      const more = offset + page.items.length < page.total;
      replace(indBox,
        h("h2", {}, `Generation ${generation}: individuals ${offset}–${offset + page.items.length - 1} of ${page.total}`),
        h("div", { class: "scroll tall" }, table(["#", "fitness", "per copy", "termination", "behaviour usage", "worker", ""],
          rows, { class: "data compact", id: "individual-table" })),
        h("p", {},
          offset > 0 ? h("button", { type: "button", onclick: () => showIndividuals(generation, Math.max(0, offset - INDIVIDUALS_PAGE)) }, "Previous") : null,
          more ? h("button", { type: "button", onclick: () => showIndividuals(generation, offset + INDIVIDUALS_PAGE) }, "Next") : null));
    } catch (error) {
      replace(indBox, errorBox(error, { title: `Could not list generation ${generation}` }));
    }
  }

  const refresh = async (signal) => {
    try {
      exp = await api(path, { signal });
    } catch (error) {
      if (error.name === "AbortError") throw error;
      replace(notice, errorBox(error, { title: "Could not load the experiment" }));
      return error.status !== 404;
    }
    const open = gens.findIndex((g) => g.status !== "complete");
    const offset = open < 0 ? gens.length : open;
    const page = await api(`${path}/generations?offset=${offset}&limit=20000`, { signal });
    gens = gens.slice(0, offset).concat(page.items);
    const key = exp.best ? `${exp.best.generation}/${exp.best.index}` : "";
    if (key !== bestKey) {
      best = key ? await api(`${path}/best`, { signal }) : null;
      bestKey = key;
      renderBest();
    }
    await renderWorkers(signal);
    const last = gens[gens.length - 1];
    const signature = `${exp.timings.updated_at}|${exp.status}|${gens.length}|${last?.evaluations}|${last?.status}`;
    if (signature !== lastSignature) { // re-draw only on news: keeps hover readouts and selections
      lastSignature = signature;
      renderHead();
      renderChart();
      renderGenerations();
    }
    return !FINAL.has(exp.status);
  };

  // While the experiment waits for evaluation, say so when no live RQ worker serves the
  // server's queue (GET /workers): nothing computes it then, however long one waits.
  async function renderWorkers(signal) {
    if (!WAITING.has(exp.status)) {
      replace(workersNote);
      return;
    }
    let found;
    try {
      found = await api("/workers", { signal });
    } catch (error) {
      if (error.name === "AbortError") throw error;
      replace(workersNote, errorBox(error, { title: "Workers unknown" }));
      return;
    }
    const serving = found.kind !== "rq" || found.workers.some((w) => w.queues.includes(found.queue));
    replace(workersNote, serving ? null : errorBox({ detail: [{
      field: null,
      message: `No live workers: nothing evaluates this experiment until a worker serves the server's queue "${found.queue}".`,
      fix: "start one with umevo worker on a machine that reaches the server's Redis (README, Going distributed); the Workers page lists them",
    }] }, { title: "Waiting for workers" }));
  }

  let stopped = false;
  let stop = null;
  const restart = () => {
    stopped = false;
    stop = poll(async (signal) => {
      const again = await refresh(signal);
      stopped = !again;
      return again;
    }, POLL_MS);
  };
  restart();
  let lastWidth = chart.clientWidth;
  const onResize = () => {
    if (Math.abs(chart.clientWidth - lastWidth) < 40 || !exp) return;
    lastWidth = chart.clientWidth;
    renderChart();
  };
  window.addEventListener("resize", onResize);
  return () => {
    stop();
    window.removeEventListener("resize", onResize);
  };
}

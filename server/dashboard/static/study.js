// #/study?ids=a,b,... : several experiments side by side, e.g. the 16 behaviour combinations:
// one small chart per experiment on a shared scale (small multiples; all curves in one chart
// folded below them), and a table of their final best fitness and the best individual's
// behaviour usage.

import { api } from "./api.js";
import { palette, SERIES, shareBar } from "./behaviours.js";
import { lineChart } from "./chart.js";
import { errorBox, FINAL, h, num, replace, statusBadge, table } from "./dom.js";
import { idsOf, idsQuery, pickList, pollSelection } from "./picker.js";

const POLL_MS = 3000;
const CURVES = { best: "best per generation", bestSoFar: "best so far", mean: "mean" };
const TITLES = {
  best: "Best fitness per generation",
  bestSoFar: "Best fitness so far",
  mean: "Mean fitness per generation",
};

export function mount(root, _arg, query) {
  const selected = new Set(idsOf(query));
  const data = new Map(); // id -> {exp, gens, best, error}
  let all = [];
  let filterText = "";
  let sortKey = "best";
  let curve = "best";

  /** [[generation, value]] of the chosen curve over the completed generations. */
  const curveOf = (gens) => {
    let top = -Infinity;
    return gens.filter((g) => g.status === "complete").map((g) => {
      if (curve === "bestSoFar") top = Math.max(top, g.best ?? -Infinity);
      return [g.generation, curve === "bestSoFar" ? top : g[curve]];
    });
  };
  const curveSelect = h("select", { id: "study-curve", "aria-label": "curve",
    onchange: (e) => { curve = e.target.value; curveTitle.textContent = TITLES[curve]; render(); } },
  Object.entries(CURVES).map(([value, label]) => h("option", { value }, label)));
  const curveTitle = h("h2", {}, TITLES[curve]);
  const compareLink = h("a", { class: "button", id: "study-compare",
    title: "the spec fields in which these experiments differ" }, "Compare their specs");
  const gridNote = h("span", { class: "muted small", id: "study-grid-note" });

  const picker = h("div", { class: "picker", id: "study-picker" });
  const overlay = h("div", { class: "chart-box", id: "study-overlay" });
  const grid = h("div", { class: "small-multiples", id: "study-grid" });
  const summary = h("div", { id: "study-table" });
  const search = h("input", {
    type: "search", placeholder: "filter by name, id or behaviour", "aria-label": "filter",
    oninput: (e) => { filterText = e.target.value.trim().toLowerCase(); renderPicker(); },
  });
  replace(root,
    h("div", { class: "page-head" }, h("h1", {}, "Study"), h("span", { class: "spacer" }),
      h("span", { class: "muted" }, "compare experiments, e.g. one per behaviour combination"), compareLink),
    h("details", { class: "panel", open: selected.size === 0 },
      h("summary", {}, "Choose experiments"),
      h("div", { class: "toolbar" }, search,
        h("button", { type: "button", onclick: () => { for (const e of visible()) selected.add(e.id); changed(); } }, "Add all shown"),
        h("button", { type: "button", onclick: () => { selected.clear(); changed(); } }, "Clear")),
      picker),
    h("section", { class: "panel" },
      h("div", { class: "page-head" }, curveTitle, gridNote, h("span", { class: "spacer" }), curveSelect), grid,
      h("details", { class: "overlay", id: "study-overlay-box" }, h("summary", {}, "All curves in one chart"),
        overlay)),
    h("section", { class: "panel" }, h("h2", {}, "Final best fitness and behaviour usage"), summary));

  compareLink.href = `#/compare${idsQuery([...selected])}`;

  const behavioursOf = (exp) => (exp?.spec?.organiser?.behaviours || []).join(" ");
  const visible = () => all.filter((e) => !filterText || e.name.toLowerCase().includes(filterText)
    || e.id.includes(filterText) || behavioursOf(data.get(e.id)?.exp).toLowerCase().includes(filterText));

  function changed() {
    const ids = [...selected];
    window.history.replaceState(null, "", `#/study${idsQuery(ids)}`); // no hashchange: the view stays mounted
    compareLink.href = `#/compare${idsQuery(ids)}`;
    renderPicker();
    polling.restart();
  }

  function renderPicker() {
    replace(picker, pickList(visible(), selected, (id, checked) => {
      if (checked) selected.add(id);
      else selected.delete(id);
      changed();
    }));
  }

  function render() {
    const ids = [...selected].filter((id) => data.has(id));
    const colours = palette(ids.length);
    const colourOf = new Map(ids.map((id, k) => [id, colours[k]]));
    const nameOf = (id) => data.get(id).exp?.name || id;
    if (!ids.length) {
      const hint = h("p", { class: "muted" }, "Choose experiments above, or tick them in the ",
        h("a", { href: "#/" }, "experiment list"), " and press Study curves.");
      replace(grid, hint);
      replace(overlay);
      gridNote.textContent = "";
      replace(summary);
      return;
    }
    const curves = ids.map((id) => ({
      label: nameOf(id), colour: colourOf.get(id), points: curveOf(data.get(id).gens || []),
    }));
    replace(overlay, lineChart({ series: curves, width: Math.max(480, overlay.clientWidth || 900), height: 320,
                                 legend: ids.length <= 8 }));
    // one shared y range so the small charts compare at a glance
    const values = ids.flatMap((id) => (data.get(id).gens || []).flatMap((g) => [g.best, g.mean]))
      .filter(Number.isFinite);
    const yRange = values.length ? [Math.min(0, ...values), Math.max(...values) * 1.05 || 1] : [0, 1];
    const longest = Math.max(1, ...ids.map((id) => (data.get(id).exp?.generations || 1) - 1));
    gridNote.textContent = curve === "mean" ? "one chart per experiment, all on the same scale"
      : "one chart per experiment, all on the same scale; dashed: the mean";
    replace(grid, ids.map((id) => {
      const d = data.get(id);
      const done = (d.gens || []).filter((g) => g.status === "complete");
      return h("div", { class: "multiple", "data-id": id },
        h("div", { class: "multiple-head" },
          h("a", { href: `#/experiments/${encodeURIComponent(id)}`, class: "multiple-title" },
            h("span", { class: "swatch", style: { background: colourOf.get(id) } }), nameOf(id)),
          h("span", { class: "multiple-best muted small" },
            d.exp ? `best ${num(d.exp.best_fitness)} · ${d.exp.current_generation}/${d.exp.generations} gen` : "")),
        d.error ? errorBox(d.error) : lineChart({
          series: [
            { label: CURVES[curve], colour: colourOf.get(id), points: curveOf(done) },
            curve === "mean" ? null
              : { label: "mean", colour: SERIES.mean, points: done.map((g) => [g.generation, g.mean]), dash: "3 2", width: 1.2 },
          ].filter(Boolean),
          width: 320, height: 190, yRange, xRange: [0, longest], legend: false, yLabel: "fitness",
        }));
    }));

    const rows = ids.map((id) => {
      const d = data.get(id);
      const done = (d.gens || []).filter((g) => g.status === "complete");
      const lastGen = done[done.length - 1];
      return { id, d, lastGen, best: d.exp?.best_fitness ?? null, name: nameOf(id),
               behaviours: behavioursOf(d.exp) };
    });
    const order = {
      best: (a, b) => (b.best ?? -Infinity) - (a.best ?? -Infinity),
      name: (a, b) => a.name.localeCompare(b.name),
      behaviours: (a, b) => a.behaviours.localeCompare(b.behaviours),
    }[sortKey];
    rows.sort(order);
    const head = [["name", "name"], ["behaviours", "behaviours"], ["status", null], ["generations", null],
      ["final best (m)", "best"], ["found in", null], ["last mean", null], ["best individual's behaviour usage", null]]
      .map(([label, key]) => key ? h("button", { type: "button", class: ["link", sortKey === key && "sorted"],
        onclick: () => { sortKey = key; render(); } }, label) : label);
    replace(summary, table(head, rows.map((r) => h("tr", { "data-id": r.id },
      h("td", {}, h("span", { class: "swatch", style: { background: colourOf.get(r.id) } }),
        h("a", { href: `#/experiments/${encodeURIComponent(r.id)}` }, r.name)),
      h("td", {}, h("code", { class: "small" }, r.behaviours)),
      h("td", {}, r.d.exp ? statusBadge(r.d.exp.status) : r.d.error ? "error" : "…"),
      h("td", { class: "num" }, r.d.exp ? `${r.d.exp.current_generation} / ${r.d.exp.generations}` : "–"),
      h("td", { class: "num best" }, num(r.best)),
      h("td", { class: "num" }, r.d.exp?.best ? `gen ${r.d.exp.best.generation}` : "–"),
      h("td", { class: "num" }, num(r.lastGen?.mean)),
      h("td", {}, r.d.best ? shareBar(r.d.best.behaviour_share, { legend: true }) : "–"))),
    { class: "data", id: "study-summary" }));
  }

  async function load(id, signal) {
    const d = data.get(id) || { gens: [] };
    if (d.exp && FINAL.has(d.exp.status) && d.loadedFinal) return d;
    try {
      const exp = await api(`/experiments/${encodeURIComponent(id)}`, { signal });
      const page = await api(`/experiments/${encodeURIComponent(id)}/generations?limit=20000`, { signal });
      let best = d.best || null;
      if (exp.best && (!best || best.generation !== exp.best.generation || best.index !== exp.best.index)) {
        best = await api(`/experiments/${encodeURIComponent(id)}/best`, { signal });
      }
      return { exp, gens: page.items, best, error: null, loadedFinal: FINAL.has(exp.status) };
    } catch (error) {
      if (error.name === "AbortError") throw error;
      return { ...d, error };
    }
  }

  const polling = pollSelection({
    picker, selection: () => [...selected], store: data, load, render, everyMs: POLL_MS,
    signature: (d) => `${d.exp?.timings?.updated_at}:${d.gens?.length}:${d.error?.message || ""}`,
    onList: (items) => { all = items; renderPicker(); },
  });
  let lastWidth = overlay.clientWidth;
  const onResize = () => {
    if (Math.abs(overlay.clientWidth - lastWidth) < 40) return;
    lastWidth = overlay.clientWidth;
    render();
  };
  window.addEventListener("resize", onResize);
  return () => {
    polling.stop();
    window.removeEventListener("resize", onResize);
  };
}

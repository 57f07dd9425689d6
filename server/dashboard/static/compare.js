// #/compare?ids=a,b,...&x=field : the spec fields in which experiments differ (one row per
// dotted field, one column per experiment; the equal fields folded away) and their final best
// fitness plotted against one of those fields. The selection and the field are in the hash.

import { api } from "./api.js";
import { palette } from "./behaviours.js";
import { errorBox, FINAL, h, num, replace, statusBadge } from "./dom.js";
import { idsOf, idsQuery, pickList, pollSelection } from "./picker.js";
import { pointPlot } from "./scatter.js";
import { differences, formatValue } from "./specdiff.js";

const POLL_MS = 4000;

/** The x of a point: the number itself, or the value's text for a categorical field. */
const xOf = (value, kind) => (kind === "numeric" ? value : formatValue(value));

export function mount(root, _arg, query) {
  let ids = idsOf(query);
  let axis = query.get("x") || "";
  const loaded = new Map(); // id -> ExperimentDetail, or {error}
  let all = [];
  let filterText = "";

  const picker = h("div", { class: "picker", id: "compare-picker" });
  const search = h("input", {
    type: "search", placeholder: "filter by name or id", "aria-label": "filter",
    oninput: (e) => { filterText = e.target.value.trim().toLowerCase(); renderPicker(); },
  });
  const studyLink = h("a", { class: "button", id: "compare-study" }, "Their curves in the study view");
  const diffBox = h("div", { id: "compare-diff", class: "scroll-x" });
  const plotBox = h("div", { class: "chart-box", id: "compare-plot" });
  const plotNote = h("p", { class: "muted small", id: "compare-plot-note" });
  const axisSelect = h("select", {
    id: "compare-axis", "aria-label": "plot the final best fitness against",
    onchange: (e) => { axis = e.target.value; updateHash(); renderPlot(); },
  });
  replace(root,
    h("div", { class: "page-head" }, h("h1", {}, "Compare experiments"), h("span", { class: "spacer" }),
      h("span", { class: "muted" }, "the spec fields in which they differ"), studyLink),
    h("details", { class: "panel", open: ids.length < 2 },
      h("summary", {}, "Choose experiments"),
      h("div", { class: "toolbar" }, search,
        h("button", { type: "button", onclick: () => { ids = []; changed(); } }, "Clear")),
      picker),
    h("section", { class: "panel" }, h("h2", {}, "Spec fields that differ"), diffBox),
    h("section", { class: "panel" },
      h("div", { class: "page-head" }, h("h2", {}, "Final best fitness against"), axisSelect,
        h("span", { class: "spacer" })),
      plotBox, plotNote));

  function updateHash() {
    window.history.replaceState(null, "", `#/compare${idsQuery(ids, { x: axis })}`); // no remount
    studyLink.href = `#/study${idsQuery(ids)}`;
  }

  function changed() {
    updateHash();
    renderPicker();
    render();
    polling.restart();
  }

  function renderPicker() {
    const chosen = new Set(ids);
    const shown = all.filter((e) => !filterText || e.name.toLowerCase().includes(filterText)
      || e.id.includes(filterText));
    replace(picker, pickList(shown, chosen, (id, checked) => {
      ids = checked ? [...ids, id] : ids.filter((x) => x !== id);
      changed();
    }));
  }

  /** The loaded experiments in selection order, each with its colour. */
  function experiments() {
    const colours = palette(ids.length);
    return ids.map((id, k) => ({ id, colour: colours[k], d: loaded.get(id) }))
      .filter((one) => one.d && !one.d.error);
  }

  function render() {
    const failed = ids.filter((id) => loaded.get(id)?.error);
    const errors = failed.map((id) => errorBox(loaded.get(id).error, { title: `Could not load ${id}` }));
    const shown = experiments();
    if (shown.length < 2) {
      replace(diffBox, errors, h("p", { class: "muted", id: "compare-hint" },
        ids.length < 2 ? "Tick two or more experiments above, or in the " : "Loading… or choose more in the ",
        h("a", { href: "#/" }, "experiment list"), " and press Compare specs."));
      replace(axisSelect);
      replace(plotBox);
      plotNote.textContent = "";
      return;
    }
    const { differing, same } = differences(shown.map((one) => one.d.spec));
    const head = h("tr", {}, h("th", {}, "field"), shown.map((one) => h("th", { "data-id": one.id },
      h("span", { class: "swatch", style: { background: one.colour } }),
      h("a", { href: `#/experiments/${encodeURIComponent(one.id)}` }, one.d.name),
      h("div", { class: "muted small" }, one.id), statusBadge(one.d.status))));
    const rows = differing.length
      ? differing.map((row) => h("tr", { "data-field": row.field },
        h("td", {}, h("code", {}, row.field)),
        row.values.map((value) => h("td", {}, formatValue(value)))))
      : [h("tr", {}, h("td", { colspan: shown.length + 1, class: "muted", id: "compare-none" },
        "The specs are the same in every field (apart from the name).")) ];
    const foot = [
      h("tr", { class: "result" }, h("th", {}, "final best fitness (m)"),
        shown.map((one) => h("td", { class: "best" }, num(one.d.best_fitness)))),
      h("tr", { class: "result" }, h("th", {}, "generations run"),
        shown.map((one) => h("td", {}, `${one.d.current_generation} / ${one.d.generations}`))),
    ];
    replace(diffBox, errors,
      h("table", { class: "data compare", id: "compare-table" },
        h("thead", {}, head), h("tbody", {}, rows), h("tfoot", {}, foot)),
      h("details", { id: "compare-same" },
        h("summary", {}, `${same.length} fields are equal in all ${shown.length} (name not compared)`),
        h("table", { class: "data compact" }, h("tbody", {}, same.map((row) => h("tr", { "data-field": row.field },
          h("td", {}, h("code", {}, row.field)), h("td", {}, formatValue(row.value))))))));

    const fields = differing.map((row) => row.field);
    if (!fields.includes(axis)) {
      axis = (differing.find((row) => row.kind === "numeric") || differing[0])?.field || "";
      updateHash();
    }
    replace(axisSelect, differing.map((row) => h("option", { value: row.field, selected: row.field === axis },
      `${row.field} (${row.kind})`)));
    renderPlot(differing);
  }

  function renderPlot(differing = null) {
    const shown = experiments();
    const rows = differing || differences(shown.map((one) => one.d.spec)).differing;
    const row = rows.find((one) => one.field === axis);
    if (!row) {
      replace(plotBox, h("p", { class: "muted" }, shown.length < 2 ? "" : "Nothing to plot against: the specs do not differ."));
      plotNote.textContent = "";
      return;
    }
    const points = shown.map((one, k) => ({
      id: one.id, label: one.d.name, colour: one.colour, x: xOf(row.values[k], row.kind), y: one.d.best_fitness,
    })).filter((p) => Number.isFinite(p.y));
    const categories = row.kind === "numeric" ? null
      : [...new Set(row.values.map(formatValue))].sort((a, b) => a.localeCompare(b, undefined, { numeric: true }));
    replace(plotBox, points.length ? pointPlot({
      points, categories, xLabel: row.field, width: Math.max(520, plotBox.clientWidth || 900), height: 340,
    }) : h("p", { class: "muted" }, "No best fitness yet: none of them has finished a generation."));
    const missing = shown.length - points.length;
    plotNote.textContent = `One point per experiment; ${row.kind === "numeric" ? "a scatter plot" : "a strip plot, one column per value"}.`
      + (missing ? ` ${missing} not plotted: no best fitness yet.` : "");
  }

  async function load(id, signal) {
    const known = loaded.get(id);
    if (known && !known.error && FINAL.has(known.status)) return known;
    try {
      return await api(`/experiments/${encodeURIComponent(id)}`, { signal });
    } catch (error) {
      if (error.name === "AbortError") throw error;
      return { error };
    }
  }

  updateHash();
  render();
  const polling = pollSelection({
    picker, selection: () => [...ids], store: loaded, load, render, everyMs: POLL_MS,
    signature: (d) => `${d.status}:${d.timings?.updated_at}:${d.error?.message || ""}`,
    onList: (items) => { all = items; renderPicker(); },
  });
  return polling.stop;
}

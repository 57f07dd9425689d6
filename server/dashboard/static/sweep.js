// #/sweeps : the sweeps (groups of experiments submitted together from one file).
// #/sweeps/<id> : one sweep's best-fitness curves by configuration: one small chart per
// configuration on a shared y axis, the band across its seeds (min to max) and their median;
// a table by configuration and the experiments, and links into the compare and study views
// across all of them.

import { api, poll } from "./api.js";
import { palette } from "./behaviours.js";
import { lineChart } from "./chart.js";
import { dateTime, errorBox, FINAL, h, num, replace, statusBadge, table } from "./dom.js";
import { idsQuery } from "./picker.js";

const POLL_MS = 3000;
const CURVES = { best: "best per generation", bestSoFar: "best so far" };

/** The median of finite numbers (null for none). */
export function median(values) {
  const sorted = values.filter(Number.isFinite).sort((a, b) => a - b);
  if (!sorted.length) return null;
  const mid = Math.floor(sorted.length / 2);
  return sorted.length % 2 ? sorted[mid] : (sorted[mid - 1] + sorted[mid]) / 2;
}

/**
 * Per generation, across the seeds' curves ([[generation, value]] each): [g, min, max] for
 * the band and [g, median] for the line, over the seeds that have reached g.
 */
export function acrossSeeds(curves) {
  const at = new Map();
  for (const points of curves) {
    for (const [g, v] of points) {
      if (!Number.isFinite(v)) continue;
      if (!at.has(g)) at.set(g, []);
      at.get(g).push(v);
    }
  }
  const gens = [...at.keys()].sort((a, b) => a - b);
  return {
    band: gens.map((g) => [g, Math.min(...at.get(g)), Math.max(...at.get(g))]),
    median: gens.map((g) => [g, median(at.get(g))]),
    counts: gens.map((g) => at.get(g).length),
  };
}

export function mount(root, id, query) {
  if (id === undefined) return mountList(root);
  return mountSweep(root, id, query);
}

function mountList(root) {
  const body = h("div", { id: "sweeps" });
  replace(root,
    h("div", { class: "page-head" }, h("h1", {}, "Sweeps"), h("span", { class: "spacer" }),
      h("span", { class: "muted" }, "grids of experiments from one file: umevo sweep FILE")),
    body);
  return poll(async (signal) => {
    try {
      const page = await api("/sweeps?limit=200", { signal });
      if (!page.items.length) {
        replace(body, h("p", { class: "empty" }, "No sweeps yet. Run ", h("code", {}, "umevo sweep examples/sweep.yaml"),
          " (or POST a spec with a sweep section to /sweeps)."));
        return true;
      }
      replace(body, table(["name", "fields", "experiments", "status", "created"], page.items.map((s) =>
        h("tr", { "data-id": s.id },
          h("td", {}, h("a", { href: `#/sweeps/${encodeURIComponent(s.id)}`, class: "sweep-link" }, s.name),
            h("div", { class: "muted small" }, s.id)),
          h("td", {}, h("code", { class: "small" }, s.fields.join(", ") || "seeds only")),
          h("td", { class: "num" }, `${s.configuration_count} × ${s.seeds.length} = ${s.experiment_count}`),
          h("td", {}, statusCounts(s.statuses)),
          h("td", { class: "muted" }, dateTime(s.created_at)))),
      { class: "data", id: "sweep-table" }));
    } catch (error) {
      if (error.name === "AbortError") throw error;
      replace(body, errorBox(error, { title: "Could not list the sweeps" }));
    }
    return true;
  }, POLL_MS);
}

function statusCounts(statuses) {
  return h("span", { class: "status-counts" }, Object.entries(statuses).map(([status, n]) =>
    h("span", { class: "status-count" }, statusBadge(status), ` ${n}`)));
}

function mountSweep(root, id, query) {
  let sweep = null;
  const gens = new Map(); // experiment id -> generations (complete ones)
  const finalLoaded = new Set();
  let curve = CURVES[query?.get("curve")] ? query.get("curve") : "best";

  const title = h("h1", {}, id);
  const facts = h("p", { class: "muted", id: "sweep-facts" });
  const notice = h("div", { id: "notice" });
  const compare = h("a", { class: "button", id: "sweep-compare",
    title: "the spec fields the configurations differ in, and final best fitness against one" },
  "Compare configurations");
  const study = h("a", { class: "button", id: "sweep-study", title: "one chart per experiment" }, "Study curves");
  const select = h("select", { id: "sweep-curve", "aria-label": "curve",
    onchange: (e) => { curve = e.target.value; render(); } },
  Object.entries(CURVES).map(([value, label]) => h("option", { value, selected: value === curve }, label)));
  const note = h("p", { class: "muted small", id: "sweep-note" });
  const grid = h("div", { class: "small-multiples", id: "sweep-grid" });
  const byConfiguration = h("div", { id: "sweep-configurations" });
  const members = h("div", { id: "sweep-members" });
  replace(root,
    h("p", { class: "crumbs" }, h("a", { href: "#/sweeps" }, "Sweeps"), " / ", id),
    h("div", { class: "page-head" }, title, h("span", { class: "spacer" }), compare, study),
    facts,
    notice,
    h("section", { class: "panel" },
      h("div", { class: "page-head" }, h("h2", {}, "Best fitness by configuration"), h("span", { class: "spacer" }), select),
      note, grid),
    h("section", { class: "panel" }, h("h2", {}, "Final best fitness by configuration"), byConfiguration),
    h("section", { class: "panel" }, h("h2", {}, "Experiments"), members));

  /** [[generation, value]] of the chosen curve of one experiment's complete generations. */
  const curveOf = (experimentId) => {
    let top = -Infinity;
    return (gens.get(experimentId) || []).map((g) => {
      top = Math.max(top, g.best ?? -Infinity);
      return [g.generation, curve === "bestSoFar" ? top : g.best];
    });
  };

  function render() {
    if (!sweep) return;
    title.textContent = sweep.name;
    const ids = sweep.members.map((m) => m.experiment?.id).filter(Boolean);
    const firstField = sweep.fields[0] || "seed";
    compare.href = `#/compare${idsQuery(ids, { x: firstField })}`;
    study.href = `#/study${idsQuery(ids)}`;
    const seeds = sweep.seeds.length;
    replace(facts, `${sweep.configuration_count} configuration${sweep.configuration_count === 1 ? "" : "s"} × `
      + `${seeds} seed${seeds === 1 ? "" : "s"} (${sweep.seeds.join(", ")}) = ${sweep.experiment_count} experiments`
      + ` · fields: ${sweep.fields.join(", ") || "none (seeds only)"} · created ${dateTime(sweep.created_at)} · `,
    statusCounts(sweep.statuses));
    note.textContent = `One chart per configuration, all on the same scale. Shaded: the range (min–max) of the `
      + `${CURVES[curve]} across the configuration's seeds; line: their median.`;

    const colours = palette(sweep.configurations.length);
    const summaries = sweep.configurations.map((c) => {
      const stats = acrossSeeds(c.experiment_ids.map(curveOf));
      return { c, stats, colour: colours[c.index] };
    });
    const values = summaries.flatMap((s) => s.stats.band.flatMap((p) => [p[1], p[2]]));
    const yRange = values.length ? [Math.min(0, ...values), Math.max(...values) * 1.05 || 1] : [0, 1];
    const longest = Math.max(1, ...sweep.members.map((m) => (m.experiment?.generations || 1) - 1));
    grid.dataset.y0 = String(yRange[0]);
    grid.dataset.y1 = String(yRange[1]);
    replace(grid, summaries.map(({ c, stats, colour }) => {
      const finals = c.experiment_ids.map(finalBest).filter(Number.isFinite);
      const done = c.experiment_ids.filter((e) => FINAL.has(statusOf(e))).length;
      return h("div", { class: "multiple", "data-configuration": c.index, "data-seeds": c.experiment_ids.length },
        h("div", { class: "multiple-head sweep-head" },
          h("span", { class: "multiple-title" }, h("span", { class: "swatch", style: { background: colour } }), c.label),
          h("span", { class: "multiple-best muted small" },
            `median final best ${num(median(finals))} · ${done}/${c.experiment_ids.length} done`)),
        lineChart({
          series: [{ label: "median", colour, points: stats.median, width: 2 }],
          bands: [{ label: `min–max over ${c.experiment_ids.length} seeds`, colour: translucent(colour), points: stats.band }],
          width: 320, height: 190, yRange, xRange: [0, longest], legend: false, yLabel: "fitness (m)",
          title: undefined,
        }),
        h("div", { class: "muted small band-caption" },
          `shaded: min–max over ${c.experiment_ids.length} seeds · line: median`));
    }));

    const fieldHeads = sweep.fields.length ? sweep.fields : ["configuration"];
    replace(byConfiguration, table([...fieldHeads, "seeds", "median", "min", "max", "experiments"],
      summaries.map(({ c, colour }) => {
        const finals = c.experiment_ids.map(finalBest).filter(Number.isFinite);
        return h("tr", { "data-configuration": c.index },
          ...(sweep.fields.length
            ? sweep.fields.map((f, k) => h("td", {}, k === 0 ? h("span", { class: "swatch", style: { background: colour } }) : null,
              h("code", {}, shown(c.configuration[f]))))
            : [h("td", {}, c.label)]),
          h("td", { class: "num" }, String(finals.length)),
          h("td", { class: "num best" }, num(median(finals))),
          h("td", { class: "num" }, finals.length ? num(Math.min(...finals)) : "–"),
          h("td", { class: "num" }, finals.length ? num(Math.max(...finals)) : "–"),
          h("td", {}, c.experiment_ids.map((e, k) => [k ? " " : null,
            h("a", { href: `#/experiments/${encodeURIComponent(e)}`, class: "small" }, `seed ${seedOf(e)}`)])));
      }), { class: "data", id: "sweep-configuration-table" }));

    replace(members, table(["name", "seed", "status", "generations", "best fitness (m)", "tags"],
      sweep.members.map((m) => {
        const e = m.experiment;
        if (!e) return h("tr", {}, h("td", { colspan: 6, class: "muted" }, `position ${m.position}: deleted`));
        return h("tr", { "data-id": e.id },
          h("td", {}, h("a", { href: `#/experiments/${encodeURIComponent(e.id)}` }, e.name)),
          h("td", { class: "num" }, String(m.seed)),
          h("td", {}, statusBadge(e.status)),
          h("td", { class: "num" }, `${e.current_generation} / ${e.generations}`),
          h("td", { class: "num" }, num(e.best_fitness)),
          h("td", {}, e.tags.map((t) => h("span", { class: "tag" }, t))));
      }), { class: "data", id: "sweep-member-table" }));
  }

  const memberOf = (experimentId) => sweep?.members.find((m) => m.experiment?.id === experimentId);
  const statusOf = (experimentId) => memberOf(experimentId)?.experiment?.status;
  const seedOf = (experimentId) => memberOf(experimentId)?.seed;
  const finalBest = (experimentId) => {
    const e = memberOf(experimentId)?.experiment;
    return e && FINAL.has(e.status) ? e.best_fitness : Number.NaN;
  };

  let signature = null;
  return poll(async (signal) => {
    try {
      sweep = await api(`/sweeps/${encodeURIComponent(id)}`, { signal });
      replace(notice);
    } catch (error) {
      if (error.name === "AbortError") throw error;
      replace(notice, errorBox(error, { title: "Could not read the sweep" }));
      return error.status !== 404;
    }
    const wanted = sweep.members.map((m) => m.experiment).filter((e) => e && !finalLoaded.has(e.id));
    const pages = await Promise.all(wanted.map((e) =>
      api(`/experiments/${encodeURIComponent(e.id)}/generations?limit=20000`, { signal })
        .then((page) => [e, page.items]).catch((error) => {
          if (error.name === "AbortError") throw error;
          return [e, null];
        })));
    for (const [e, items] of pages) {
      if (items === null) continue;
      gens.set(e.id, items.filter((g) => g.status === "complete"));
      if (FINAL.has(e.status)) finalLoaded.add(e.id);
    }
    const now = JSON.stringify([sweep.statuses, sweep.members.map((m) => [m.experiment?.current_generation, m.experiment?.tags]), curve]);
    if (now !== signature) {
      signature = now;
      render();
    }
    return sweep.members.some((m) => m.experiment && !FINAL.has(m.experiment.status));
  }, POLL_MS);
}

function shown(value) {
  return typeof value === "string" ? value : JSON.stringify(value);
}

/** The colour at a fifth of its strength, for a band behind its line. */
function translucent(colour) {
  if (/^#[0-9a-f]{6}$/i.test(colour)) return `${colour}33`;
  return colour.replace(/\)$/, " / 0.2)");
}

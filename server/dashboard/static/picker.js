// A tick list of experiments, for the views that work on a selection (study, compare).

import { h, num } from "./dom.js";

/** A <ul> with a checkbox per experiment summary; `onToggle(id, checked)` on each change. */
export function pickList(experiments, selected, onToggle) {
  if (!experiments.length) return h("p", { class: "muted" }, "No experiments match.");
  return h("ul", { class: "pick-list" }, experiments.map((e) => h("li", {},
    h("label", {}, h("input", {
      type: "checkbox", checked: selected.has(e.id), "data-id": e.id,
      onchange: (ev) => onToggle(e.id, ev.target.checked),
    }), " ", e.name, " ",
    h("span", { class: "muted small" }, `${e.id} · ${e.status} · best ${num(e.best_fitness)}`)))));
}

/** The `ids` list of a URL query ("a,b,c"), without blanks or repeats. */
export const idsOf = (query) =>
  [...new Set((query?.get("ids") || "").split(",").map((x) => x.trim()).filter(Boolean))];

/** "?ids=a,b" (with `extra` params after it), or "" for no ids. */
export function idsQuery(ids, extra = {}) {
  const parts = ids.length ? [`ids=${ids.map(encodeURIComponent).join(",")}`] : [];
  for (const [key, value] of Object.entries(extra)) {
    if (value) parts.push(`${key}=${encodeURIComponent(value)}`);
  }
  return parts.length ? `?${parts.join("&")}` : "";
}

// A tick list of experiments, and the polling loop of the views that work on a selection of
// them (study, compare).

import { api, poll } from "./api.js";
import { errorBox, h, num, replace } from "./dom.js";

const MAX_PICK = 200; // the API's largest page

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

/**
 * Poll a selection view every `everyMs`: every fifth round (they change slowly) the candidate
 * experiments for `onList(items)`, or an error box in `picker` when listing fails; every round
 * `load(id, signal)` of each id of `selection()`, kept in `store`, and `render()` when the
 * `signature(value)` of any of them changed. `restart()` after a new selection (re-draws and
 * polls now); `stop()` when the view goes.
 */
export function pollSelection({ picker, selection, store, load, signature, onList, render, everyMs }) {
  let cycle = 0;
  let lastSignature = null;
  const refresh = async (signal) => {
    if (cycle++ % 5 === 0) {
      try {
        onList((await api(`/experiments?limit=${MAX_PICK}`, { signal })).items);
      } catch (error) {
        if (error.name === "AbortError") throw error;
        replace(picker, errorBox(error, { title: "Could not list the experiments" }));
      }
    }
    const ids = selection();
    const results = await Promise.all(ids.map((id) => load(id, signal)));
    ids.forEach((id, k) => store.set(id, results[k]));
    const now = ids.map((id) => `${id}:${signature(store.get(id))}`).join("|");
    if (now !== lastSignature) { // re-draw only on news (keeps hover readouts alive)
      lastSignature = now;
      render();
    }
    return true; // load() fetches a finished experiment once, so this stays cheap
  };
  let stop = poll(refresh, everyMs);
  return {
    restart() {
      lastSignature = null;
      stop();
      stop = poll(refresh, everyMs);
    },
    stop: () => stop(),
  };
}

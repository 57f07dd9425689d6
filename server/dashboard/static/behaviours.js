// Behaviour colours and names; the same as core/render/colours.py (BEHAVIOUR_COLOURS) and
// core/behaviours/registry.py, so the dashboard and the PNGs agree.

import { h } from "./dom.js";

export const BEHAVIOURS = {
  "B1.1": { name: "straight-line wandering", colour: "#1f77b4" },
  "B1.2": { name: "drunkard's walk", colour: "#6baed6" },
  "B2.1": { name: "rotate away and stop", colour: "#d62728" },
  "B2.2": { name: "rotate away and recede", colour: "#ff7f0e" },
  "B2.3": { name: "grazing", colour: "#8c564b" },
  "B3.1": { name: "exponential charging", colour: "#2ca02c" },
  "B3.2": { name: "delayed linear charging", colour: "#98df8a" },
  "B4.1": { name: "rotational scouting", colour: "#9467bd" },
  "B4.2": { name: "seeking scouting", colour: "#c5b0d5" },
};

export const colourOf = (code) => BEHAVIOURS[code]?.colour || "#777777";
export const nameOf = (code) => BEHAVIOURS[code]?.name || code;

const ENDINGS = {
  battery: "battery depleted",
  collision: "collided",
  collision_moving: "hit a moving obstacle",
};

/** How a copy's evaluation ended, in words. */
export function outcome(reason, step) {
  if (reason === "running" || reason === undefined) return "survived";
  return `${ENDINGS[reason] || reason}${step >= 0 ? ` at step ${step}` : ""}`;
}

export const SERIES = { best: "#1f77b4", bestSoFar: "#0b2f55", mean: "#ff7f0e", min: "#a0a0a0" };

/** n distinguishable colours (golden-angle hues), for comparing experiments. */
export function palette(n) {
  const fixed = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
                 "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"];
  return Array.from({ length: n }, (_, k) =>
    k < fixed.length ? fixed[k] : `hsl(${Math.round((k * 137.508) % 360)} 60% 42%)`);
}

/** A stacked bar of {code: share} (fractions of steps), with the shares as its tooltip. */
export function shareBar(share, { legend = false } = {}) {
  const entries = Object.entries(share || {}).filter(([, v]) => v > 0);
  const text = entries.map(([code, v]) => `${code} ${(100 * v).toFixed(1)} %`).join(", ");
  const bar = h("span", { class: "share-bar", title: text || "no steps", "data-share": text },
    entries.map(([code, v]) => h("span", {
      class: "share-part", title: `${code} ${nameOf(code)}: ${(100 * v).toFixed(1)} %`,
      style: { width: `${100 * v}%`, background: colourOf(code) },
    })));
  if (!legend) return bar;
  return h("span", { class: "share" }, bar, h("span", { class: "share-text small" }, text));
}

/** A legend of behaviour codes with their colours and names. */
export function behaviourLegend(codes) {
  return h("ul", { class: "legend-list" }, codes.map((code) =>
    h("li", {}, h("span", { class: "swatch", style: { background: colourOf(code) } }),
      h("code", {}, code), " ", nameOf(code))));
}

// The best individual's utility polynomials and abstract variables on the experiment page.
// A utility is shown by its dominant terms (`dominant_utilities` of GET .../best: the lines
// `umevo results` prints), the whole polynomial a click away; a degree-2 organiser's 91 terms
// are no reading in a scroll box.

import { colourOf, nameOf } from "./behaviours.js";
import { h } from "./dom.js";

const head = (code) => h("div", { class: "poly-head" },
  h("span", { class: "swatch", style: { background: colourOf(code) } }), h("code", {}, code), " ", nameOf(code));

/** One box per behaviour: its dominant terms and, folded, all of them. */
export function utilities(best) {
  const dominant = best.dominant_utilities || {};
  return Object.entries(best.utilities || {}).map(([code, text]) => {
    const short = dominant[code];
    if (!short || short === text) {
      return h("div", { class: "utility", "data-behaviour": code }, head(code), h("pre", { class: "poly" }, text));
    }
    const terms = (text.match(/ [+-] /g) || []).length + 1;
    return h("div", { class: "utility", "data-behaviour": code }, head(code),
      h("pre", { class: "poly dominant" }, short),
      h("details", { class: "poly-full" }, h("summary", { class: "small" }, `all ${terms} terms`),
        h("pre", { class: "poly whole" }, text)));
  });
}

/** One box per utility behaviour's abstract variable (eq. 9). */
export function abstractVariables(best) {
  return Object.entries(best.abstract_variables || {}).map(([code, text]) => h("div", { class: "abstract" },
    head(code), h("pre", { class: "poly" }, text)));
}

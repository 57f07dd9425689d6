// One point per experiment as SVG: a scatter plot against a numeric field, a strip plot (one
// column per value) against a categorical one. Ticks as in chart.js.

import { frame, label as tickLabel, ticks } from "./chart.js";
import { s } from "./dom.js";

function padded(lo, hi) {
  if (!(hi > lo)) return [lo - (Math.abs(lo) || 1) * 0.5, hi + (Math.abs(hi) || 1) * 0.5];
  const pad = 0.08 * (hi - lo);
  return [lo - pad, hi + pad];
}

/**
 * An <svg> with one circle per point ([{x, y, label, colour, id}]). `categories` (a list of
 * x labels) makes it a strip plot: point.x is then the label, and equal ones sit side by side.
 * `data-points` counts the circles; each circle has `data-id` and a <title> with its values.
 */
export function pointPlot({
  points,
  categories = null,
  width = 720,
  height = 320,
  xLabel = "",
  yLabel = "best fitness (m)",
  labels = points.length <= 12,
}) {
  const longest = categories ? Math.max(0, ...categories.map((c) => String(c).length)) : 0;
  // slant the category labels only where they would not fit side by side (about 7 px a letter)
  const slanted = Boolean(categories) && longest * 7 > 0.9 * ((width - 80) / Math.max(1, categories.length));
  const m = { left: 62, right: 18, top: 16, bottom: slanted ? 36 + Math.min(longest, 40) * 4.2 : 46 };
  const w = width - m.left - m.right;
  const ht = height - m.top - m.bottom;
  const ys = points.map((p) => p.y);
  let [y0, y1] = padded(Math.min(...ys), Math.max(...ys));
  if (Math.min(...ys) >= 0 && y0 < 0) y0 = 0;
  if (!points.length) [y0, y1] = [0, 1];
  const Y = (v) => m.top + ht - ((v - y0) / (y1 - y0)) * ht;

  let X;
  const xTicks = [];
  if (categories) {
    const band = w / Math.max(1, categories.length);
    const slot = new Map(categories.map((c, k) => [String(c), k]));
    const crowd = new Map(); // how many points each category holds, to spread them out
    for (const p of points) crowd.set(String(p.x), (crowd.get(String(p.x)) || 0) + 1);
    const placed = new Map();
    X = (p) => {
      const key = String(p.x);
      const n = crowd.get(key) || 1;
      const k = placed.get(key) || 0;
      placed.set(key, k + 1);
      const spread = Math.min(band * 0.6, 14 * (n - 1));
      return m.left + band * (slot.get(key) + 0.5) + (n > 1 ? -spread / 2 + (spread * k) / (n - 1) : 0);
    };
    categories.forEach((c, k) => xTicks.push([m.left + band * (k + 0.5), String(c)]));
  } else {
    const xs = points.map((p) => p.x);
    const [x0, x1] = padded(Math.min(...xs), Math.max(...xs));
    const at = (v) => m.left + ((v - x0) / (x1 - x0)) * w;
    X = (p) => at(p.x);
    for (const v of ticks(x0, x1, Math.max(2, Math.round(w / 90)))) xTicks.push([at(v), tickLabel(v)]);
  }

  const svg = s("svg", {
    class: "chart point-plot", viewBox: `0 0 ${width} ${height}`, role: "img",
    "aria-label": `${yLabel} against ${xLabel}`, "data-points": points.length,
  });
  const grid = s("g", { class: "grid" });
  for (const v of ticks(y0, y1, Math.max(2, Math.round(ht / 50)))) {
    grid.append(
      s("line", { x1: m.left, x2: m.left + w, y1: Y(v), y2: Y(v) }),
      s("text", { x: m.left - 6, y: Y(v) + 4, "text-anchor": "end", class: "tick" }, tickLabel(v)),
    );
  }
  for (const [x, text] of xTicks) {
    const y = m.top + ht + 16;
    grid.append(
      s("line", { x1: x, x2: x, y1: m.top, y2: m.top + ht, class: "vgrid" }),
      slanted
        ? s("text", { x, y, "text-anchor": "end", class: "tick", transform: `rotate(-35 ${x} ${y})` }, text)
        : s("text", { x, y, "text-anchor": "middle", class: "tick" }, text),
    );
  }
  svg.append(
    grid,
    ...frame({ m, w, ht, height, xLabel, yLabel }),
  );
  const dots = s("g", { class: "points" });
  for (const p of points) {
    const cx = X(p);
    const cy = Y(p.y);
    dots.append(s("circle", { cx, cy, r: 6, fill: p.colour, class: "point", "data-id": p.id },
      s("title", {}, `${p.label}: ${xLabel} = ${p.x}, ${yLabel} = ${tickLabel(p.y)}`)));
    if (labels) {
      const right = cx < m.left + w - 120;
      dots.append(s("text", { x: right ? cx + 9 : cx - 9, y: cy + 4, class: "point-label",
                              "text-anchor": right ? "start" : "end" }, p.label));
    }
  }
  svg.append(dots);
  return svg;
}

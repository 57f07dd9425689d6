// Line charts as SVG, drawn by hand: axes with round ticks, a legend and a hover readout.

import { s } from "./dom.js";

/** About `count` round tick values covering [lo, hi]. */
export function ticks(lo, hi, count = 5) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / count;
  const magnitude = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * magnitude).find((v) => v >= raw) || raw;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) {
    out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  }
  return out;
}

function label(value) {
  const a = Math.abs(value);
  if (a === 0) return "0";
  if (a >= 1e4 || a < 1e-3) return value.toExponential(1);
  return String(Number(value.toPrecision(4)));
}

function extent(series, index, given) {
  if (given) return given;
  let lo = Infinity;
  let hi = -Infinity;
  for (const one of series) {
    for (const point of one.points) {
      const v = point[index];
      if (v === null || v === undefined || !Number.isFinite(v)) continue;
      lo = Math.min(lo, v);
      hi = Math.max(hi, v);
    }
  }
  if (lo === Infinity) return [0, 1];
  if (lo === hi) return index === 0 ? [lo, lo + 1] : [lo - 0.5 * (Math.abs(lo) || 1), hi + 0.5 * (Math.abs(hi) || 1)];
  return [lo, hi];
}

/**
 * An <svg> of `series` ([{label, colour, points: [[x, y], ...], dash?, width?}]).
 * `data-points` on the svg counts the first series' plotted points (tests read it).
 */
export function lineChart({
  series,
  width = 720,
  height = 300,
  xLabel = "generation",
  yLabel = "fitness (m)",
  xRange,
  yRange,
  title,
  legend = true,
  readout = true,
  digits = 3,
}) {
  const m = { left: 58, right: 14, top: legend || title ? 30 : 12, bottom: 42 };
  const w = width - m.left - m.right;
  const ht = height - m.top - m.bottom;
  const [x0, x1] = extent(series, 0, xRange);
  let [y0, y1] = extent(series, 1, yRange);
  if (!yRange) {
    const pad = 0.05 * (y1 - y0);
    y0 = y0 >= 0 && y0 - pad < 0 ? 0 : y0 - pad;
    y1 += pad;
  }
  const X = (v) => m.left + ((v - x0) / (x1 - x0 || 1)) * w;
  const Y = (v) => m.top + ht - ((v - y0) / (y1 - y0 || 1)) * ht;
  const plotted = series.length ? series[0].points.filter((p) => Number.isFinite(p[1])).length : 0;
  const svg = s("svg", {
    class: "chart",
    viewBox: `0 0 ${width} ${height}`,
    role: "img",
    "aria-label": title || yLabel,
    "data-points": plotted,
  });

  const grid = s("g", { class: "grid" });
  for (const v of ticks(y0, y1, Math.max(2, Math.round(ht / 50)))) {
    grid.append(
      s("line", { x1: m.left, x2: m.left + w, y1: Y(v), y2: Y(v) }),
      s("text", { x: m.left - 6, y: Y(v) + 4, "text-anchor": "end", class: "tick" }, label(v)),
    );
  }
  const xt = ticks(x0, x1, Math.max(2, Math.round(w / 90))).filter((v) => Number.isInteger(v) || x1 - x0 < 10);
  for (const v of xt) {
    grid.append(
      s("line", { x1: X(v), x2: X(v), y1: m.top, y2: m.top + ht, class: "vgrid" }),
      s("text", { x: X(v), y: m.top + ht + 16, "text-anchor": "middle", class: "tick" }, label(v)),
    );
  }
  svg.append(
    grid,
    s("rect", { x: m.left, y: m.top, width: w, height: ht, class: "frame" }),
    s("text", { x: m.left + w / 2, y: height - 6, "text-anchor": "middle", class: "axis-label" }, xLabel),
    s("text", {
      x: 14, y: m.top + ht / 2, "text-anchor": "middle", class: "axis-label",
      transform: `rotate(-90 14 ${m.top + ht / 2})`,
    }, yLabel),
  );
  if (title) svg.append(s("text", { x: m.left, y: 16, class: "chart-title" }, title));

  for (const one of series) {
    const g = s("g", { class: "series", "data-label": one.label });
    let run = [];
    const flush = () => {
      if (run.length === 1) {
        g.append(s("circle", { cx: run[0][0], cy: run[0][1], r: 2.5, fill: one.colour }));
      } else if (run.length > 1) {
        g.append(s("polyline", {
          points: run.map(([a, b]) => `${a.toFixed(1)},${b.toFixed(1)}`).join(" "),
          fill: "none", stroke: one.colour, "stroke-width": one.width || 1.8,
          "stroke-dasharray": one.dash || null, "stroke-linejoin": "round",
        }));
      }
      run = [];
    };
    for (const [x, y] of one.points) {
      if (Number.isFinite(y)) run.push([X(x), Y(y)]);
      else flush();
    }
    flush();
    svg.append(g);
  }

  if (legend && series.length) {
    const g = s("g", { class: "legend" });
    let x = title ? m.left + 8 * title.length + 24 : m.left;
    for (const one of series.slice(0, 12)) {
      g.append(
        s("line", { x1: x, x2: x + 18, y1: 12, y2: 12, stroke: one.colour, "stroke-width": 3,
                    "stroke-dasharray": one.dash || null }),
        s("text", { x: x + 22, y: 16, class: "legend-text" }, one.label),
      );
      x += 34 + 7 * String(one.label).length;
    }
    svg.append(g);
  }

  if (readout && series.length && plotted) {
    const cursor = s("line", { y1: m.top, y2: m.top + ht, class: "cursor", visibility: "hidden" });
    const text = s("text", { x: m.left + w - 4, y: m.top + 14, "text-anchor": "end", class: "readout" });
    const hit = s("rect", { x: m.left, y: m.top, width: w, height: ht, class: "hit" });
    const xs = [...new Set(series.flatMap((one) => one.points.map((p) => p[0])))].sort((a, b) => a - b);
    hit.addEventListener("mousemove", (event) => {
      const box = svg.getBoundingClientRect();
      const px = ((event.clientX - box.left) / box.width) * width;
      const want = x0 + ((px - m.left) / w) * (x1 - x0);
      let best = xs[0];
      for (const v of xs) if (Math.abs(v - want) < Math.abs(best - want)) best = v;
      cursor.setAttribute("x1", X(best));
      cursor.setAttribute("x2", X(best));
      cursor.setAttribute("visibility", "visible");
      const parts = series.slice(0, 6).map((one) => {
        const point = one.points.find((p) => p[0] === best);
        return point && Number.isFinite(point[1]) ? `${one.label} ${point[1].toFixed(digits)}` : null;
      });
      text.textContent = `${xLabel} ${best}: ${parts.filter(Boolean).join(", ")}`;
    });
    hit.addEventListener("mouseleave", () => {
      cursor.setAttribute("visibility", "hidden");
      text.textContent = "";
    });
    svg.append(cursor, text, hit);
  }
  return svg;
}

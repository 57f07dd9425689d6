// Line charts as SVG, drawn by hand: axes with round ticks, shaded bands, a legend, a hover
// readout and, given a zoom state, zoom and pan along x (export: export.js).
//
// Zoom: drag across the plot to zoom into that x range (a brush), Shift+drag to pan,
// Ctrl+wheel (a trackpad pinch) to zoom at the cursor, double-click to reset. Plain wheel
// scrolls the page as usual. From the keyboard (the chart takes focus): + and - zoom,
// the arrow keys pan, 0 or Escape resets. A click on a legend entry hides or shows it.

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

/** A tick's text: 0, four significant digits, or one-digit exponent form far from 1. */
export function label(value) {
  const a = Math.abs(value);
  if (a === 0) return "0";
  if (a >= 1e4 || a < 1e-3) return value.toExponential(1);
  return String(Number(value.toPrecision(4)));
}

/** The plot area's frame and the two axis labels (x below, y turned along the left edge). */
export function frame({ m, w, ht, height, xLabel, yLabel }) {
  return [
    s("rect", { x: m.left, y: m.top, width: w, height: ht, class: "frame" }),
    s("text", { x: m.left + w / 2, y: height - 6, "text-anchor": "middle", class: "axis-label" }, xLabel),
    s("text", {
      x: 14, y: m.top + ht / 2, "text-anchor": "middle", class: "axis-label",
      transform: `rotate(-90 14 ${m.top + ht / 2})`,
    }, yLabel),
  ];
}

const finite = (v) => v !== null && v !== undefined && Number.isFinite(v);

/** [lo, hi] of the x values, or of every finite y value (bands: both edges). */
function extent(lists, index) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const points of lists) {
    for (const point of points) {
      for (const v of index === 0 ? [point[0]] : point.slice(1)) {
        if (!finite(v)) continue;
        lo = Math.min(lo, v);
        hi = Math.max(hi, v);
      }
    }
  }
  if (lo === Infinity) return [0, 1];
  if (lo === hi) return index === 0 ? [lo, lo + 1] : [lo - 0.5 * (Math.abs(lo) || 1), hi + 0.5 * (Math.abs(hi) || 1)];
  return [lo, hi];
}

/** The points (sorted by x) inside [x0, x1] plus one neighbour each side, so lines reach the edges. */
function nearView(points, x0, x1) {
  let first = points.findIndex((p) => p[0] >= x0);
  if (first < 0) return points.slice(-1);
  let last = first;
  while (last < points.length && points[last][0] <= x1) last += 1;
  first = Math.max(0, first - 1);
  return points.slice(first, Math.min(points.length, last + 1));
}

/**
 * A zoom state to pass to every render of one chart: `range` ([x0, x1] or null for all),
 * `hidden` (labels of series and bands toggled off in the legend), `onChange()` re-renders.
 * The chart keeps it across renders (a drag in progress and the keyboard focus included).
 */
export function zoomState(onChange) {
  return { range: null, hidden: new Set(), drag: null, onChange, view: null, refocus: false };
}

/** `range` kept inside `bounds` and at least `minSpan` wide; null when it covers them. */
export function clampRange([a, b], [lo, hi], minSpan = 4) {
  const full = hi - lo;
  if (!(full > 0) || !(b > a)) return null;
  const span = Math.min(Math.max(b - a, Math.min(minSpan, full)), full);
  if (span >= full) return null;
  const wanted = b - a < span ? (a + b) / 2 - span / 2 : a;
  const start = Math.min(Math.max(wanted, lo), hi - span);
  return [start, start + span];
}

let clipCount = 0;

/**
 * An <svg> of `series` ([{label, colour, points: [[x, y], ...], dash?, width?}]) over `bands`
 * ([{label, colour, points: [[x, lower, upper], ...]}], drawn in order: widest first).
 * `data-points` counts the first series' points in view, `data-x0` / `data-x1` give the
 * x range in view and `data-bands` the bands drawn (tests read them).
 */
export function lineChart({
  series,
  bands = [],
  width = 720,
  height = 300,
  xLabel = "generation",
  yLabel = "fitness (m)",
  xRange,
  yRange,
  zoom,
  title,
  legend = true,
  readout = true,
  digits = 3,
}) {
  const items = legend ? [...series, ...bands.map((band) => ({ ...band, band: true }))].slice(0, 14) : [];
  const layout = legendLayout(items, title ? 8 * title.length + 24 : 0, width - 72);
  const m = { left: 58, right: 14, top: items.length || title ? 14 + 18 * layout.rows : 12, bottom: 42 };
  const w = width - m.left - m.right;
  const ht = height - m.top - m.bottom;
  const all = [...series.map((one) => one.points), ...bands.map((band) => band.points)];
  const bounds = xRange || extent(all, 0);
  const hidden = zoom?.hidden || new Set();
  const shown = series.filter((one) => !hidden.has(one.label));
  const shownBands = bands.filter((band) => !hidden.has(band.label));
  const zoomed = zoom?.range ? clampRange(zoom.range, bounds) : null;
  if (zoom) zoom.range = zoomed;
  const [x0, x1] = zoomed || bounds;
  const inRange = (points) => points.filter((p) => p[0] >= x0 && p[0] <= x1);
  let [y0, y1] = yRange || extent([...shown, ...shownBands].map((one) => inRange(one.points)), 1);
  if (!yRange) {
    const pad = 0.05 * (y1 - y0);
    y0 = y0 >= 0 && y0 - pad < 0 ? 0 : y0 - pad;
    y1 += pad;
  }
  const X = (v) => m.left + ((v - x0) / (x1 - x0 || 1)) * w;
  const Y = (v) => m.top + ht - ((v - y0) / (y1 - y0 || 1)) * ht;
  const plotted = series.length ? inRange(series[0].points).filter((p) => finite(p[1])).length : 0;
  const svg = s("svg", {
    class: "chart",
    viewBox: `0 0 ${width} ${height}`,
    role: "img",
    "aria-label": title || yLabel,
    "data-points": plotted,
    "data-x0": Number(x0.toFixed(2)),
    "data-x1": Number(x1.toFixed(2)),
    "data-bands": bands.length,
    "data-zoomed": zoomed ? "true" : "false",
  });
  if (zoom) {
    svg.setAttribute("tabindex", "0");
    svg.setAttribute("aria-label", `${title || yLabel}: + and - zoom, arrow keys pan, 0 resets`);
    if (zoom.refocus) queueMicrotask(() => svg.isConnected && svg.focus({ preventScroll: true }));
    zoom.refocus = false;
  }
  const clip = `chart-clip-${(clipCount += 1)}`;
  svg.append(s("defs", {}, s("clipPath", { id: clip },
    s("rect", { x: m.left, y: m.top - 2, width: w, height: ht + 4 }))));

  const grid = s("g", { class: "grid" });
  for (const v of ticks(y0, y1, Math.max(2, Math.round(ht / 50)))) {
    grid.append(
      s("line", { x1: m.left, x2: m.left + w, y1: Y(v), y2: Y(v) }),
      s("text", { x: m.left - 6, y: Y(v) + 4, "text-anchor": "end", class: "tick" }, label(v)),
    );
  }
  let xt = ticks(x0, x1, Math.max(2, Math.round(w / 90))).filter((v) => Number.isInteger(v));
  if (xt.length < 2) xt = [Math.ceil(x0), Math.floor(x1)].filter((v, i, a) => a.indexOf(v) === i);
  for (const v of xt) {
    grid.append(
      s("line", { x1: X(v), x2: X(v), y1: m.top, y2: m.top + ht, class: "vgrid" }),
      s("text", { x: X(v), y: m.top + ht + 16, "text-anchor": "middle", class: "tick" }, label(v)),
    );
  }
  svg.append(grid);

  for (const band of shownBands) {
    const g = s("g", { class: "band", "data-label": band.label, "clip-path": `url(#${clip})` });
    for (const run of runs(nearView(band.points, x0, x1), (p) => finite(p[1]) && finite(p[2]))) {
      const upper = run.map((p) => `${X(p[0]).toFixed(1)},${Y(p[2]).toFixed(1)}`);
      const lower = run.map((p) => `${X(p[0]).toFixed(1)},${Y(p[1]).toFixed(1)}`).reverse();
      g.append(run.length === 1
        ? s("line", { x1: X(run[0][0]), x2: X(run[0][0]), y1: Y(run[0][1]), y2: Y(run[0][2]),
                      stroke: band.colour, "stroke-width": 6 })
        : s("polygon", { points: [...upper, ...lower].join(" "), fill: band.colour, stroke: "none" }));
    }
    svg.append(g);
  }

  svg.append(...frame({ m, w, ht, height, xLabel, yLabel }));
  if (title) svg.append(s("text", { x: m.left, y: 16, class: "chart-title" }, title));

  for (const one of shown) {
    const g = s("g", { class: "series", "data-label": one.label, "clip-path": `url(#${clip})` });
    for (const run of runs(nearView(one.points, x0, x1), (p) => finite(p[1]))) {
      const at = run.map(([a, b]) => [X(a), Y(b)]);
      g.append(at.length === 1
        ? s("circle", { cx: at[0][0], cy: at[0][1], r: 2.5, fill: one.colour })
        : s("polyline", {
          points: at.map(([a, b]) => `${a.toFixed(1)},${b.toFixed(1)}`).join(" "),
          fill: "none", stroke: one.colour, "stroke-width": one.width || 1.8,
          "stroke-dasharray": one.dash || null, "stroke-linejoin": "round",
        }));
    }
    svg.append(g);
  }

  if (items.length) svg.append(legendGroup(items, layout, m.left, zoom));
  if ((readout && plotted) || zoom) {
    const hit = s("rect", { x: m.left, y: m.top, width: w, height: ht, class: zoom ? "hit zoomable" : "hit" });
    if (readout && plotted) {
      const hover = readoutParts({ svg, series: shown, bands: shownBands, m, w, ht, X, width, x0, x1, xLabel, digits });
      svg.append(...hover.elements);
      hit.addEventListener("pointermove", hover.show);
      hit.addEventListener("pointerleave", hover.hide);
    }
    if (zoom) attachZoom({ svg, hit, zoom, bounds, range: [x0, x1], m, w, ht, width });
    svg.append(hit);
  }
  return svg;
}

/** Consecutive stretches of `points` where `ok(point)` holds. */
function runs(points, ok) {
  const out = [];
  let run = [];
  for (const p of points) {
    if (ok(p)) run.push(p);
    else if (run.length) {
      out.push(run);
      run = [];
    }
  }
  if (run.length) out.push(run);
  return out;
}

const itemWidth = (item) => 34 + 7 * String(item.label).length;

/** Where each legend item goes: rows that wrap at `right`. */
function legendLayout(items, indent, right) {
  const at = [];
  let x = indent;
  let row = 0;
  for (const item of items) {
    if (x > 0 && x + itemWidth(item) > right) {
      row += 1;
      x = 0;
    }
    at.push([x, row]);
    x += itemWidth(item);
  }
  return { at, rows: items.length ? row + 1 : 1 };
}

function legendGroup(items, layout, left, zoom) {
  const g = s("g", { class: "legend" });
  items.forEach((item, k) => {
    const [dx, row] = layout.at[k];
    const x = left + dx;
    const y = 12 + 18 * row;
    const off = zoom?.hidden.has(item.label);
    const entry = s("g", { class: ["legend-item", zoom && "toggle", off && "off"], "data-label": item.label },
      zoom ? s("title", {}, `${off ? "show" : "hide"} ${item.label}`) : null,
      s("rect", { x: x - 2, y: y - 9, width: itemWidth(item) - 8, height: 18, class: "legend-hit" }),
      item.band
        ? s("rect", { x, y: y - 5, width: 18, height: 10, fill: item.colour, class: "legend-swatch" })
        : s("line", { x1: x, x2: x + 18, y1: y, y2: y, stroke: item.colour, "stroke-width": 3,
                      "stroke-dasharray": item.dash || null }),
      s("text", { x: x + 22, y: y + 4, class: "legend-text" }, item.label));
    if (zoom) {
      entry.addEventListener("click", () => {
        if (off) zoom.hidden.delete(item.label);
        else zoom.hidden.add(item.label);
        zoom.onChange?.(zoom.range);
      });
    }
    g.append(entry);
  });
  return g;
}

/** The hover readout: a dashed cursor at the nearest x and a box listing every value there. */
function readoutParts({ svg, series, bands, m, w, ht, X, width, x0, x1, xLabel, digits }) {
  const cursor = s("line", { y1: m.top, y2: m.top + ht, class: "cursor", visibility: "hidden" });
  const box = s("rect", { class: "tooltip-box", rx: 4 });
  const lines = s("g");
  const tooltip = s("g", { class: "tooltip", visibility: "hidden" }, box, lines);
  const xs = [...new Set(series.flatMap((one) => one.points.map((p) => p[0])))]
    .filter((v) => v >= x0 && v <= x1).sort((a, b) => a - b);
  const valueAt = (points, x) => points.find((p) => p[0] === x);
  const show = (event) => {
    const bounds = svg.getBoundingClientRect();
    const px = ((event.clientX - bounds.left) / bounds.width) * width;
    const want = x0 + ((px - m.left) / w) * (x1 - x0);
    let best = xs[0];
    for (const v of xs) if (Math.abs(v - want) < Math.abs(best - want)) best = v;
    cursor.setAttribute("x1", X(best));
    cursor.setAttribute("x2", X(best));
    cursor.setAttribute("visibility", "visible");
    const rows = [[null, `${xLabel} ${best}`]];
    for (const one of series.slice(0, 8)) {
      const point = valueAt(one.points, best);
      if (point && finite(point[1])) rows.push([one, `${one.label} ${point[1].toFixed(digits)}`]);
    }
    for (const band of bands) {
      const point = valueAt(band.points, best);
      if (point && finite(point[1]) && finite(point[2])) {
        rows.push([{ ...band, band: true }, `${band.label} ${point[1].toFixed(digits)}–${point[2].toFixed(digits)}`]);
      }
    }
    lines.replaceChildren(...rows.flatMap(([item, text], k) => {
      const y = 16 + 15 * k;
      const mark = !item ? null : item.band
        ? s("rect", { x: 8, y: y - 8, width: 12, height: 8, fill: item.colour })
        : s("line", { x1: 8, x2: 20, y1: y - 4, y2: y - 4, stroke: item.colour, "stroke-width": 2.5,
                      "stroke-dasharray": item.dash || null });
      return [mark, s("text", { x: item ? 25 : 8, y, class: k ? "tooltip-text" : "tooltip-title" }, text)]
        .filter(Boolean);
    }));
    tooltip.setAttribute("visibility", "visible");
    const size = lines.getBBox();
    const boxW = Math.ceil(size.width) + 16;
    const boxH = 15 * rows.length + 9;
    box.setAttribute("width", boxW);
    box.setAttribute("height", boxH);
    const right = X(best) + 12;
    const left = right + boxW > m.left + w ? X(best) - 12 - boxW : right;
    tooltip.setAttribute("transform", `translate(${Math.max(m.left, left).toFixed(1)} ${m.top + 6})`);
  };
  const hide = () => {
    cursor.setAttribute("visibility", "hidden");
    tooltip.setAttribute("visibility", "hidden");
  };
  return { elements: [cursor, tooltip], show, hide };
}

function attachZoom({ svg, hit, zoom, bounds, range, m, w, ht, width }) {
  const brush = s("rect", { y: m.top, height: ht, class: "brush", visibility: "hidden" });
  const toPx = (clientX) => {
    const box = svg.getBoundingClientRect();
    return ((clientX - box.left) / box.width) * width;
  };
  const toX = (px, [a, b]) => a + ((px - m.left) / w) * (b - a);
  const set = (next) => {
    zoom.range = next ? clampRange(next, bounds) : null;
    zoom.onChange?.(zoom.range);
  };
  zoom.view = { brush, toPx };
  const drawBrush = () => {
    const drag = zoom.drag;
    const view = zoom.view;
    if (!drag || drag.mode !== "brush" || !view) return;
    const lo = Math.max(m.left, Math.min(drag.from, drag.to));
    const hi = Math.min(m.left + w, Math.max(drag.from, drag.to));
    view.brush.setAttribute("x", lo);
    view.brush.setAttribute("width", Math.max(0, hi - lo));
    view.brush.setAttribute("visibility", hi - lo > 1 ? "visible" : "hidden");
  };
  drawBrush(); // a drag that began on the previous render of this chart

  hit.addEventListener("pointerdown", (event) => {
    if (event.button !== 0) return;
    event.preventDefault();
    const px = toPx(event.clientX);
    zoom.drag = { mode: event.shiftKey ? "pan" : "brush", from: px, to: px, range };
    const move = (e) => {
      const drag = zoom.drag;
      if (!drag) return;
      drag.to = zoom.view.toPx(e.clientX);
      if (drag.mode === "brush") drawBrush();
      else if (zoom.range) {
        const shift = ((drag.from - drag.to) / w) * (drag.range[1] - drag.range[0]);
        set([drag.range[0] + shift, drag.range[1] + shift]);
      }
    };
    const up = () => {
      window.removeEventListener("pointermove", move);
      window.removeEventListener("pointerup", up);
      window.removeEventListener("pointercancel", up);
      const drag = zoom.drag;
      zoom.drag = null;
      if (!drag || drag.mode !== "brush") return;
      zoom.view?.brush.setAttribute("visibility", "hidden");
      if (Math.abs(drag.to - drag.from) < 5) return; // a click, not a drag
      const a = toX(Math.min(drag.from, drag.to), drag.range);
      const b = toX(Math.max(drag.from, drag.to), drag.range);
      set([Math.max(a, drag.range[0]), Math.min(b, drag.range[1])]);
    };
    window.addEventListener("pointermove", move);
    window.addEventListener("pointerup", up);
    window.addEventListener("pointercancel", up);
  });
  hit.addEventListener("wheel", (event) => {
    if (!event.ctrlKey && !event.metaKey) return; // plain wheel: the page scrolls
    event.preventDefault();
    const at = toX(toPx(event.clientX), range);
    const factor = Math.exp(Math.max(-1, Math.min(1, event.deltaY / 300)));
    set([at - (at - range[0]) * factor, at + (range[1] - at) * factor]);
  }, { passive: false });
  hit.addEventListener("dblclick", () => set(null));
  svg.addEventListener("keydown", (event) => {
    if (event.altKey || event.ctrlKey || event.metaKey) return;
    const [a, b] = range;
    const centre = (a + b) / 2;
    const step = 0.1 * (b - a);
    const keys = {
      "+": () => set([centre - 0.4 * (b - a), centre + 0.4 * (b - a)]),
      "=": () => set([centre - 0.4 * (b - a), centre + 0.4 * (b - a)]),
      "-": () => set([centre - 0.625 * (b - a), centre + 0.625 * (b - a)]),
      ArrowLeft: () => zoom.range && set([a - step, b - step]),
      ArrowRight: () => zoom.range && set([a + step, b + step]),
      0: () => set(null),
      Escape: () => set(null),
    };
    const action = keys[event.key];
    if (!action) return;
    event.preventDefault();
    zoom.refocus = true;
    action();
    zoom.refocus = false; // nothing re-rendered (e.g. already reset): keep it for the next
  });
  svg.append(brush);
}

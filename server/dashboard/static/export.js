// Exports made in the browser: a chart's SVG as a standalone file, the same drawn on a canvas
// as PNG, and tables as CSV; all saved through a download link (nothing leaves the page).

import { s } from "./dom.js";

const SVG_NS = "http://www.w3.org/2000/svg";
// What the stylesheet sets on charts; copied onto each element as presentation attributes
// (a style attribute would break the page's Content-Security-Policy) so the file needs no CSS.
const STYLED = [
  "fill", "fill-opacity", "stroke", "stroke-width", "stroke-dasharray", "stroke-opacity",
  "stroke-linejoin", "opacity", "font-family", "font-size", "font-weight", "paint-order",
];
const INTERACTIVE = ".hit, .cursor, .tooltip, .brush, .legend-hit, .legend-item > title";

/** A standalone SVG document of the chart `svg` as it looks now, without its hover parts. */
export function svgMarkup(svg) {
  const copy = svg.cloneNode(true);
  const originals = [svg, ...svg.querySelectorAll("*")];
  const copies = [copy, ...copy.querySelectorAll("*")];
  originals.forEach((element, k) => {
    const style = window.getComputedStyle(element);
    for (const name of STYLED) copies[k].setAttribute(name, style.getPropertyValue(name));
  });
  for (const element of copy.querySelectorAll(INTERACTIVE)) element.remove();
  const [, , width, height] = svg.getAttribute("viewBox").split(" ").map(Number);
  copy.setAttribute("xmlns", SVG_NS);
  copy.setAttribute("width", width);
  copy.setAttribute("height", height);
  copy.removeAttribute("class");
  for (const name of copy.getAttributeNames()) if (name.startsWith("data-")) copy.removeAttribute(name);
  copy.insertBefore(s("rect", { width, height, fill: "#ffffff" }), copy.firstChild);
  return `<?xml version="1.0" encoding="UTF-8"?>\n${new XMLSerializer().serializeToString(copy)}\n`;
}

/** The chart drawn on a canvas `scale` times its viewBox size, as a PNG blob. */
export async function pngBlob(svg, scale = 2) {
  const image = new Image(); // a data: URL, which the page's img-src allows (blob: it does not)
  image.src = `data:image/svg+xml;charset=utf-8,${encodeURIComponent(svgMarkup(svg))}`;
  await image.decode();
  const [, , width, height] = svg.getAttribute("viewBox").split(" ").map(Number);
  const canvas = document.createElement("canvas");
  canvas.width = Math.round(width * scale);
  canvas.height = Math.round(height * scale);
  canvas.getContext("2d").drawImage(image, 0, 0, canvas.width, canvas.height);
  return new Promise((resolve, reject) => canvas.toBlob(
    (blob) => (blob ? resolve(blob) : reject(new Error("the canvas gave no PNG"))), "image/png"));
}

function cell(value) {
  if (value === null || value === undefined) return "";
  const text = String(value);
  return /[",\r\n]/.test(text) ? `"${text.replaceAll('"', '""')}"` : text;
}

/** RFC 4180 CSV: a header row, then one row per entry of `rows` (arrays of cells). */
export function csv(header, rows) {
  return [header, ...rows].map((row) => row.map(cell).join(",")).join("\r\n") + "\r\n";
}

/** Save `data` (a Blob or text) as `filename` through a temporary download link. */
export function download(data, filename, type = "text/plain") {
  const blob = data instanceof Blob ? data : new Blob([data], { type });
  const url = URL.createObjectURL(blob);
  const link = document.createElement("a");
  link.href = url;
  link.download = filename;
  link.hidden = true;
  document.body.append(link);
  link.click();
  link.remove();
  window.setTimeout(() => URL.revokeObjectURL(url), 60_000);
}

/** A file name from free text: letters, digits, dot, dash and underscore only. */
export const fileName = (text) => String(text).replace(/[^A-Za-z0-9._-]+/g, "_").slice(0, 80) || "chart";

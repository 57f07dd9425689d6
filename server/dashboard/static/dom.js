// Building the DOM without innerHTML: every value from the server is set as text, never markup.

import { canWrite } from "./api.js";

const SVG_NS = "http://www.w3.org/2000/svg";

function build(element, attrs, children) {
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      element.addEventListener(key.slice(2), value);
    } else if (key === "class") {
      element.setAttribute("class", Array.isArray(value) ? value.filter(Boolean).join(" ") : value);
    } else if (key === "style" && typeof value === "object") {
      Object.assign(element.style, value);
    } else if (["value", "checked", "disabled", "selected", "hidden"].includes(key)) {
      element[key] = value;
    } else {
      element.setAttribute(key, value === true ? "" : String(value));
    }
  }
  append(element, children);
  return element;
}

function append(element, children) {
  for (const child of children.flat(Infinity)) {
    if (child === null || child === undefined || child === false) continue;
    element.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
}

/** An HTML element: h("a", {href: "#/"}, "text", child, ...). */
export const h = (tag, attrs, ...children) => build(document.createElement(tag), attrs, children);

/** An SVG element, the same way. */
export const s = (tag, attrs, ...children) =>
  build(document.createElementNS(SVG_NS, tag), attrs, children);

export function replace(element, ...children) {
  element.replaceChildren();
  append(element, children);
  return element;
}

/** A number with `digits` decimals, or an en dash for null. */
export function num(value, digits = 3) {
  if (value === null || value === undefined || Number.isNaN(value)) return "–";
  return Number(value).toFixed(digits);
}

export function pct(value, digits = 0) {
  return value === null || value === undefined ? "–" : `${(100 * value).toFixed(digits)} %`;
}

export function dateTime(iso) {
  if (!iso) return "–";
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? iso : d.toLocaleString();
}

export function ago(iso) {
  if (!iso) return "never";
  const seconds = Math.max(0, (Date.now() - new Date(iso).getTime()) / 1000);
  if (seconds < 90) return `${Math.round(seconds)} s ago`;
  if (seconds < 5400) return `${Math.round(seconds / 60)} min ago`;
  if (seconds < 172800) return `${Math.round(seconds / 3600)} h ago`;
  return `${Math.round(seconds / 86400)} days ago`;
}

export function duration(seconds) {
  if (seconds === null || seconds === undefined) return "–";
  if (seconds < 120) return `${seconds.toFixed(1)} s`;
  if (seconds < 7200) return `${(seconds / 60).toFixed(1)} min`;
  return `${(seconds / 3600).toFixed(1)} h`;
}

export const FINAL = new Set(["completed", "cancelled", "failed"]);

export function statusBadge(status) {
  return h("span", { class: `badge status-${status}`, "data-status": status }, status);
}

export function progressBar(fraction, label) {
  const width = `${Math.round(100 * Math.max(0, Math.min(1, fraction || 0)))}%`;
  return h(
    "span",
    { class: "progress", title: label || width },
    h("span", { class: "progress-fill", style: { width } }),
    h("span", { class: "progress-label" }, label || width),
  );
}

/** A box listing an ApiError's items: field, message and fix. */
export function errorBox(error, { title } = {}) {
  const items = error?.detail || [{ field: null, message: String(error?.message || error) }];
  return h(
    "div",
    { class: "error-box", role: "alert" },
    title ? h("strong", {}, title) : null,
    h(
      "ul",
      {},
      items.map((item) =>
        h(
          "li",
          { "data-field": item.field || "" },
          item.field ? h("code", { class: "field" }, item.field) : null,
          item.field ? " " : null,
          h("span", { class: "message" }, item.message),
          item.fix ? h("div", { class: "fix" }, "Fix: ", item.fix) : null,
        ),
      ),
    ),
  );
}

/**
 * A button that needs the API token: disabled without it, and while `allowed` is false.
 * `applyWriteState` re-evaluates every such button (on token changes and after renders).
 */
export function writeButton(label, onClick, { allowed = true, title, cls } = {}) {
  const button = h("button", { type: "button", class: cls, "data-write": "", onclick: onClick }, label);
  button.dataset.allowed = String(allowed);
  if (title) button.dataset.why = title;
  applyWriteState(button.parentNode || button);
  return button;
}

export function setAllowed(button, allowed) {
  button.dataset.allowed = String(allowed);
  applyWriteState(button);
}

export function applyWriteState(root = document) {
  const buttons = root.matches?.("[data-write]") ? [root] : root.querySelectorAll("[data-write]");
  const token = canWrite();
  for (const button of buttons) {
    const allowed = button.dataset.allowed !== "false";
    button.disabled = !token || !allowed;
    button.title = !token
      ? "read-only: enter the API token at the top right to enable this"
      : button.dataset.why || "";
  }
}

/** One table from rows of cells; `head` is a list of header labels. */
export function table(head, rows, attrs = {}) {
  return h(
    "table",
    attrs,
    h("thead", {}, h("tr", {}, head.map((label) => h("th", {}, label)))),
    h("tbody", {}, rows),
  );
}

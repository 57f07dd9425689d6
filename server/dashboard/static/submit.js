// #/submit : a spec as YAML or JSON, checked by the server (POST /experiments/validate) and
// submitted as JSON (POST /experiments). Each error is listed under the editor and marked on
// the line of the field it names. While the text is edited the estimated compute (robot-steps
// and CPU core-hours, from the same validate call) is shown before anything runs.

import { api, ApiError, canWrite, newKey, TOKEN_EVENT } from "./api.js";
import { applyWriteState, errorBox, h, replace, writeButton } from "./dom.js";
import { estimateParts } from "./estimate.js";

/** How long the text must rest before its estimate is asked for. */
const ESTIMATE_DELAY_MS = 400;

const EXAMPLES = {
  "small (YAML)": `# A small experiment: seconds on one core.
name: small
seed: 1
organiser:
  behaviours: [B1.1, B2.1, B3.1, B4.1]
ga:
  population_size: 20
  generations: 30
evaluation:
  copies: 3
  steps: 500
  battery_life_s: 5.0
`,
  "no scouting (YAML)": `name: no-scouting
seed: 2
organiser:
  behaviours: [B1.1, B2.1, B3.1]
ga: {population_size: 30, generations: 50}
evaluation: {copies: 3, steps: 800, battery_life_s: 6.0}
`,
  "tiny (JSON)": `{
  "name": "tiny",
  "seed": 1,
  "ga": {"population_size": 6, "generations": 10},
  "evaluation": {"steps": 150, "copies": 2}
}
`,
};

/** The 0-based line a dotted field path (e.g. "ga.generations", "arena.obstacles[2]") is on. */
export function lineOfField(text, field) {
  if (!field) return null;
  const keys = field.split(/\.|\[\d+\]/).filter(Boolean);
  let at = -1;
  let from = 0;
  for (const key of keys) {
    const escaped = key.replace(/[.*+?^${}()|[\]\\]/g, "\\$&");
    const pattern = new RegExp(`(^|[\\s{,])(["']?)${escaped}\\2\\s*:`, "gm");
    pattern.lastIndex = from;
    const match = pattern.exec(text);
    if (!match) break;
    at = match.index + match[1].length;
    from = at + key.length;
  }
  return at < 0 ? null : text.slice(0, at).split("\n").length - 1;
}

export function mount(root) {
  let key = newKey(); // one Idempotency-Key per text: a double click submits once
  const editor = h("textarea", {
    id: "spec-text", spellcheck: "false", wrap: "off", "aria-label": "spec (YAML or JSON)",
    oninput: () => { key = newKey(); clearMarks(); renderGutter(); scheduleEstimate(); },
    onscroll: () => { gutter.scrollTop = editor.scrollTop; },
  });
  editor.value = EXAMPLES["small (YAML)"];
  const gutter = h("div", { class: "gutter", "aria-hidden": "true" });
  const errors = h("div", { id: "spec-errors" });
  const result = h("div", { id: "spec-result" });
  const status = h("span", { id: "spec-status", class: "muted" });
  const estimate = h("div", { id: "spec-estimate", class: "estimate", "aria-live": "polite" });
  const validate = h("button", { type: "button", id: "validate", onclick: () => check() }, "Validate");
  const submit = writeButton("Submit", () => send(), { cls: "primary" });
  submit.id = "submit";
  const examples = h("select", {
    "aria-label": "examples", id: "examples",
    onchange: (e) => {
      if (!e.target.value) return;
      editor.value = EXAMPLES[e.target.value];
      e.target.value = "";
      key = newKey();
      clearMarks();
      renderGutter();
      scheduleEstimate();
    },
  }, h("option", { value: "" }, "Load an example…"), Object.keys(EXAMPLES).map((name) => h("option", { value: name }, name)));
  const tokenNote = h("p", { class: "muted small", id: "token-note" });
  const noteToken = () => {
    tokenNote.textContent = canWrite() ? ""
      : "Read-only: you can validate; to submit, enter the API token at the top right.";
  };
  window.addEventListener(TOKEN_EVENT, noteToken);
  noteToken();

  let marks = new Map(); // line -> [messages]
  function clearMarks() {
    marks = new Map();
    replace(errors);
  }
  function renderGutter() {
    const lines = editor.value.split("\n").length;
    replace(gutter, Array.from({ length: lines }, (_, i) => {
      const messages = marks.get(i);
      return h("div", { class: messages ? "line err" : "line", title: messages ? messages.join("\n") : null,
                         "data-line": i + 1 }, String(i + 1));
    }));
    gutter.scrollTop = editor.scrollTop;
  }
  function selectLine(line) {
    const lines = editor.value.split("\n");
    const start = lines.slice(0, line).reduce((n, l) => n + l.length + 1, 0);
    editor.focus();
    editor.setSelectionRange(start, start + lines[line].length);
    const lineHeight = parseFloat(getComputedStyle(editor).lineHeight) || 18;
    editor.scrollTop = Math.max(0, (line - 3) * lineHeight);
  }

  function showErrors(error, title) {
    const text = editor.value;
    marks = new Map();
    const items = error.detail.map((item) => {
      let line = lineOfField(text, item.field);
      if (line === null && item.value && typeof item.value === "object" && item.value.line) {
        line = item.value.line - 1; // a YAML syntax error says where it is
      }
      if (line !== null) marks.set(line, [...(marks.get(line) || []), item.message]);
      return { ...item, line };
    });
    renderGutter();
    replace(errors, h("div", { class: "error-box", role: "alert" },
      h("strong", {}, title),
      h("ul", {}, items.map((item) => h("li", { "data-field": item.field || "" },
        item.line !== null ? h("button", { type: "button", class: "link line-link",
          onclick: () => selectLine(item.line) }, `line ${item.line + 1}`) : null,
        item.field ? h("code", { class: "field" }, item.field) : null,
        " ", h("span", { class: "message" }, item.message),
        item.fix ? h("div", { class: "fix" }, "Fix: ", item.fix) : null)))));
  }

  // The estimate follows the text: one validate call once typing pauses; a newer text's call
  // replaces an older one still on its way, so a stale answer is never shown.
  let estimateTimer = null;
  let estimateCall = null;
  function scheduleEstimate() {
    window.clearTimeout(estimateTimer);
    estimate.classList.add("stale");
    estimateTimer = window.setTimeout(estimateNow, ESTIMATE_DELAY_MS);
  }
  function showEstimate(checked) {
    replace(estimate, h("span", { class: "muted" }, "Estimated compute: "), estimateParts(checked), ".");
    estimate.classList.remove("stale");
  }
  async function estimateNow() {
    estimateCall?.abort();
    const call = new AbortController();
    estimateCall = call;
    try {
      showEstimate(await api("/experiments/validate", { method: "POST", body: editor.value,
                                                         contentType: "application/yaml", signal: call.signal }));
    } catch (error) {
      if (error.name === "AbortError") return;
      const first = error instanceof ApiError ? error.detail[0] : { message: String(error.message || error) };
      replace(estimate, h("span", { class: "muted" }, "No estimate: "),
        first.field ? h("code", {}, first.field) : null, first.field ? " " : null, first.message,
        h("span", { class: "muted" }, " (Validate lists every error)"));
      estimate.classList.remove("stale");
    } finally {
      if (estimateCall === call) estimateCall = null;
    }
  }

  async function check() {
    clearMarks();
    replace(result);
    status.textContent = "checking…";
    try {
      const checked = await api("/experiments/validate", { method: "POST", body: editor.value, contentType: "application/yaml" });
      renderGutter();
      status.textContent = "";
      replace(result, h("div", { class: "ok-box" },
        h("strong", {}, "Valid: "), estimateParts(checked), ".",
        h("details", {}, h("summary", {}, "the spec with its defaults"),
          h("pre", { class: "spec" }, JSON.stringify(checked.spec, null, 2)))));
      return checked;
    } catch (error) {
      status.textContent = "";
      if (error instanceof ApiError) showErrors(error, error.status === 422 ? "The server refused the spec" : `Error ${error.status}`);
      else throw error;
      return null;
    }
  }

  async function send() {
    const checked = await check();
    if (!checked) return;
    status.textContent = "submitting…";
    const post = (headers) => api("/experiments", { method: "POST", body: checked.spec, headers: { "Idempotency-Key": key, ...headers } });
    try {
      let created;
      try {
        created = await post({});
      } catch (error) {
        // Above the server's UMEVO_CONFIRM_CORE_HOURS: ask, as `umevo submit` asks for --yes.
        if (!(error instanceof ApiError && error.status === 428)) throw error;
        if (!window.confirm(`${error.message}\n\nStart it anyway?`)) { status.textContent = "not submitted"; return; }
        created = await post({ "Confirm-Compute": "yes" });
      }
      status.textContent = "";
      window.location.hash = `#/experiments/${encodeURIComponent(created.id)}`;
    } catch (error) {
      status.textContent = "";
      if (error instanceof ApiError) showErrors(error, error.status === 401 ? "The server refused the token" : `Not submitted (${error.status})`);
      else throw error;
    }
  }

  replace(root,
    h("div", { class: "page-head" }, h("h1", {}, "Submit an experiment"), h("span", { class: "spacer" }), examples),
    h("p", { class: "muted" }, "Paste a spec as YAML or JSON (the fields and their defaults are in the README; "
      + "unknown fields are refused). The server checks it, including its limits, before anything is stored."),
    h("div", { class: "editor" }, gutter, editor),
    estimate,
    h("div", { class: "toolbar" }, validate, submit, status),
    tokenNote,
    errors,
    result);
  renderGutter();
  applyWriteState(root);
  estimateNow();
  return () => {
    window.removeEventListener(TOKEN_EVENT, noteToken);
    window.clearTimeout(estimateTimer);
    estimateCall?.abort();
  };
}

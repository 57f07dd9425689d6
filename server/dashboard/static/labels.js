// The experiment page's labels: its tags (add, remove), its note, archive / unarchive, and
// deleting it. Every change needs the API token (PATCH / DELETE /experiments/<id>).

import { api } from "./api.js";
import { applyWriteState, errorBox, FINAL, h, replace, writeButton } from "./dom.js";

/**
 * A panel for experiment `id`. `update(exp)` redraws it from the experiment as last read;
 * `changed()` is called after each successful change (the page re-reads the experiment).
 */
export function labelsPanel(id, changed) {
  const path = `/experiments/${encodeURIComponent(id)}`;
  const box = h("section", { class: "panel labels", id: "labels" });
  const tags = h("div", { class: "tags-row", id: "tags" });
  const notice = h("div", { id: "labels-notice" });
  const tagInput = h("input", { type: "text", id: "tag-input", placeholder: "new tag, e.g. baseline",
    "aria-label": "new tag", maxlength: 64, spellcheck: "false" });
  const noteInput = h("textarea", { id: "note-input", "aria-label": "note", maxlength: 10000,
    placeholder: "a note on this experiment (what it was for, what you saw)" });
  const state = h("p", { class: "muted small", id: "archived-state" });
  let exp = null;

  const send = async (body, what) => {
    replace(notice);
    try {
      await api(path, { method: "PATCH", body });
      await changed();
    } catch (error) {
      replace(notice, errorBox(error, { title: `Could not ${what}` }));
    }
  };
  const addTag = writeButton("Add tag", () => {
    const tag = tagInput.value.trim();
    if (!tag) return;
    tagInput.value = "";
    send({ add_tags: [tag] }, "add the tag");
  }, { cls: "btn-add-tag" });
  addTag.id = "tag-add";
  tagInput.addEventListener("keydown", (e) => { if (e.key === "Enter") { e.preventDefault(); addTag.click(); } });
  const saveNote = writeButton("Save note", () => send({ note: noteInput.value }, "save the note"));
  saveNote.id = "note-save";
  const archive = writeButton("Archive", () => send({ archived: !exp?.archived_at }, "archive it"));
  archive.id = "archive";
  const remove = writeButton("Delete…", async () => {
    const question = `Delete experiment ${exp.name} (${id}) and everything stored of it: its generations, `
      + "individuals and labels? This cannot be undone.";
    if (!window.confirm(question)) return;
    replace(notice);
    try {
      await api(path, { method: "DELETE" });
      window.location.hash = "#/";
    } catch (error) {
      replace(notice, errorBox(error, { title: "Could not delete the experiment" }));
    }
  }, { cls: "danger", allowed: false, title: "only a completed, cancelled or failed experiment can be deleted" });
  remove.id = "delete";

  replace(box,
    h("div", { class: "panel-head" }, h("h2", {}, "Tags and note"), h("span", { class: "spacer" }), archive, remove),
    state, tags,
    h("div", { class: "toolbar" }, tagInput, addTag),
    noteInput,
    h("div", { class: "toolbar" }, saveNote),
    notice);

  function update(latest) {
    const first = exp === null;
    exp = latest;
    replace(tags, exp.tags.length ? exp.tags.map((tag) => h("span", { class: "tag", "data-tag": tag }, tag,
      writeButton("×", () => send({ remove_tags: [tag] }, "remove the tag"), { cls: "untag" })))
      : h("span", { class: "muted small" }, "no tags"));
    if (first || document.activeElement !== noteInput) noteInput.value = exp.note || "";
    archive.textContent = exp.archived_at ? "Unarchive" : "Archive";
    state.textContent = exp.archived_at
      ? `Archived ${new Date(exp.archived_at).toLocaleString()}: hidden from the experiment list unless its filter shows archived ones.`
      : "";
    remove.dataset.allowed = String(FINAL.has(exp.status));
    remove.dataset.why = FINAL.has(exp.status) ? "delete it and everything stored of it (asks first)"
      : "only a completed, cancelled or failed experiment can be deleted: cancel it first";
    applyWriteState(box);
  }

  return { element: box, update };
}

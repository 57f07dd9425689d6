// The experiment page's Extend button: more generations for a completed, cancelled or paused
// experiment (POST /experiments/{id}/extend). It asks for the new total, and, when the server
// answers 428 (the generations left to run are estimated above UMEVO_CONFIRM_CORE_HOURS),
// asks again before it confirms, as the Submit page does.

import { api, ApiError } from "./api.js";
import { errorBox, replace, setAllowed, writeButton } from "./dom.js";

export const EXTENDABLE = new Set(["completed", "cancelled", "paused"]);

/** Whether `text` is a whole number above `current`; the error box's item otherwise. */
function checked(text, current) {
  const value = Number(text.trim());
  if (Number.isInteger(value) && value > current) return { value };
  return { problem: { field: "generations", message: `"${text}" is not a whole number above ${current}`,
    fix: `give the new total of generations, more than the ${current} it asks for now` } };
}

/** The button; `current()` is the experiment as last read, `done(exp)` gets the answer. */
export function extendButton(path, { current, done, notice }) {
  const button = writeButton("Extend…", async () => {
    const exp = current();
    const answer = window.prompt(
      `Extend ${exp.name} to how many generations in all? It asks for ${exp.generations} now and `
      + `goes on from generation ${exp.current_generation}, as a run asked for that many from the start would.`,
      String(exp.generations * 2));
    if (answer === null) return;
    const { value, problem } = checked(answer, exp.generations);
    replace(notice, problem ? errorBox({ detail: [problem] }, { title: "Could not extend the experiment" }) : null);
    if (problem) return;
    const post = (headers = {}) => api(`${path}/extend`, { method: "POST", body: { generations: value }, headers });
    try {
      let extended;
      try {
        extended = await post();
      } catch (error) {
        if (!(error instanceof ApiError && error.status === 428)) throw error;
        if (!window.confirm(`${error.message}\n\nExtend it anyway?`)) return;
        extended = await post({ "Confirm-Compute": "yes" });
      }
      done(extended);
    } catch (error) {
      replace(notice, errorBox(error, { title: "Could not extend the experiment" }));
    }
  }, { cls: "btn-extend", allowed: false, title: "only a completed, cancelled or paused experiment can be extended" });
  button.id = "extend";
  return {
    element: button,
    update: (exp) => setAllowed(button, EXTENDABLE.has(exp.status)),
  };
}

// The estimated compute of a spec in the CLI's words (server/specs/estimate.py:
// spell_core_hours, spell_duration, about, describe_estimate), so `umevo submit` and the
// dashboard's submit form say the same.

import { h } from "./dom.js";

/** "under 0.01", "0.15", "2.5", "154" (CPU core-hours). */
export function spellCoreHours(hours) {
  if (hours < 0.01) return "under 0.01";
  if (hours < 1) return hours.toFixed(2);
  if (hours < 100) return hours.toFixed(1);
  return Math.round(hours).toLocaleString("en-US");
}

/** Hours as a person says them: "under 1 s", "40 s", "9 min", "2.5 h", "6.4 days". */
export function spellDuration(hours) {
  const seconds = hours * 3600;
  if (seconds < 1) return "under 1 s";
  if (seconds < 90) return `${seconds.toFixed(0)} s`;
  if (seconds < 90 * 60) return `${(seconds / 60).toFixed(0)} min`;
  if (hours < 48) return `${hours.toFixed(1)} h`;
  return `${(hours / 24).toFixed(1)} days`;
}

const about = (amount) => (amount.startsWith("under") ? amount : `about ${amount}`);
const rateText = (rate) => (rate >= 1e5 ? `${Number((rate / 1e6).toPrecision(3))}M`
  : Math.round(rate).toLocaleString("en-US"));

/**
 * The estimate of a validate answer as the parts of one sentence: the CPU core-hours first,
 * then the robot-steps they come from. `cpu_core_hours` and `robot_steps_per_core_s` (the
 * server's UMEVO_ROBOT_STEPS_PER_CORE_S) are shown where the answer has them; an older
 * server's answer has the robot-steps alone.
 */
export function estimateParts(checked) {
  const { ga, evaluation } = checked.spec;
  const steps = ["up to ", h("strong", { class: "estimate-steps" }, checked.robot_steps.toLocaleString("en-US")),
    ` robot-steps (${ga.population_size} × ${ga.generations} × ${evaluation.copies} × ${evaluation.steps}: `
    + "population × generations × copies × steps; robots that die early take fewer)"];
  const hours = checked.cpu_core_hours;
  const rate = checked.robot_steps_per_core_s;
  if (!(Number.isFinite(hours) && Number.isFinite(rate) && rate > 0)) return steps;
  return [h("strong", { class: "estimate-hours" }, about(spellCoreHours(hours))),
    ` CPU core-hours (${spellDuration(hours)} on one core at ${rateText(rate)} robot-steps/s): `, steps];
}

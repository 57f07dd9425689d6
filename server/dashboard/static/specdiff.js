// Which spec fields a set of experiments differ in, as dotted paths ("ga.population_size").
// Pure functions (no DOM), so the compare view only lays out what they find.

/** The spec fields not compared: the name is each column's heading and changes no result. */
export const NOT_COMPARED = new Set(["name"]);

/** A field an experiment's spec does not have (e.g. arena.bounds where arena is null). */
export const ABSENT = undefined;

/**
 * A spec's leaves as {dotted path: value}. Objects nest with ".",
 * lists of objects with "[i]"; a list of plain values (organiser.behaviours) is one leaf.
 */
export function flatten(value, prefix = "", out = {}) {
  const isObject = (v) => v !== null && typeof v === "object";
  if (isObject(value) && !Array.isArray(value)) {
    const keys = Object.keys(value);
    if (!keys.length && prefix) out[prefix] = value;
    for (const key of keys) flatten(value[key], prefix ? `${prefix}.${key}` : key, out);
  } else if (Array.isArray(value) && value.some(isObject)) {
    value.forEach((item, i) => flatten(item, `${prefix}[${i}]`, out));
  } else if (prefix) {
    out[prefix] = value;
  }
  return out;
}

const sameKey = (value) => (value === ABSENT ? "\u0000absent" : JSON.stringify(value));

/** "numeric" when every experiment has a number there, else "categorical". */
export function kindOf(values) {
  return values.every((v) => typeof v === "number" && Number.isFinite(v)) ? "numeric" : "categorical";
}

/**
 * The fields of `specs` (one per experiment) split into those that differ and those equal in
 * all: {differing: [{field, values, kind}], same: [{field, value}]}, each sorted by field;
 * `values` has one value per spec.
 */
export function differences(specs, { ignore = NOT_COMPARED } = {}) {
  const flat = specs.map((spec) => flatten(spec || {}));
  // sorted, as the stored spec's key order is not the spec's own
  const fields = [...new Set(flat.flatMap((one) => Object.keys(one)))]
    .filter((field) => !ignore.has(field)).sort();
  const differing = [];
  const same = [];
  for (const field of fields) {
    const values = flat.map((one) => (Object.hasOwn(one, field) ? one[field] : ABSENT));
    if (new Set(values.map(sameKey)).size > 1) differing.push({ field, values, kind: kindOf(values) });
    else same.push({ field, value: values[0] });
  }
  return { differing, same };
}

/** A value as the table shows it. */
export function formatValue(value) {
  if (value === ABSENT) return "(absent)";
  if (value === null) return "null";
  if (Array.isArray(value)) return value.every((v) => v === null || typeof v !== "object")
    ? value.map(String).join(", ") : JSON.stringify(value);
  if (typeof value === "object") return JSON.stringify(value);
  return String(value);
}

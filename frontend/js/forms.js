// Forms built from the server's own OpenAPI document: one field per property of a request body's
// schema, with its title, unit, default (as the placeholder), limits and choices. Only the fields a
// user fills are sent, so the server's defaults stay the server's. A 422 is shown on the field it
// names (``field`` of a ParamError, or ``loc`` of FastAPI's validation errors).

import { api } from "./api.js";
import { state } from "./state.js";

let spec = null;

export async function openapi() {
  if (!spec) spec = await api("GET", "/openapi.json");
  return spec;
}

function deref(s) {
  while (s && s.$ref) s = spec.components.schemas[s.$ref.split("/").pop()];
  return s;
}

/** The JSON schema of an operation's JSON request body. */
export async function bodySchema(method, path) {
  await openapi();
  return deref(spec.paths[path][method].requestBody.content["application/json"].schema);
}

/** The schema of a run kind's params (RunCreate's ``x-params-by-kind``: one per kind, for every layout). */
export async function runParamsSchema(kind) {
  const run = await bodySchema("post", "/api/runs");
  return deref(run.properties.params["x-params-by-kind"][kind]);
}

export async function campaignParamsSchema() {
  const c = await bodySchema("post", "/api/campaigns");
  return deref(c.properties.params["x-params"]);
}

/** The babbling fields a layout gives no meaning to, left out of its forms: on one actuator the pair's
 * (limbs, co-contraction, a model per actuator), with several the one actuator's model id. */
export function layoutOmits(severalActuators) {
  return severalActuators ? ["thermal_model_id"] : ["limbs", "mode", "bias_V", "thermal_model_ids"];
}

// units by the name's suffix (the codebase's convention: T_max_C, hold_s, plate_mm, ...), then the description's
const SUFFIX_UNITS = { _s: "s", _mm: "mm", _V: "V", _C: "°C", _N: "N", _hz: "Hz", _A: "A", _mb: "MB" };
function unitOf(name, p) {
  for (const [suffix, unit] of Object.entries(SUFFIX_UNITS)) if (name.endsWith(suffix)) return unit;
  const d = (p.description || "").match(/(?:^|, )(degC|deg|V\/deg|V\/\(deg s\)|N\/mm|N|s|mm|V)(?:[;,.]|$)/);
  return d ? d[1].replace("degC", "°C") : (name === "T_max" || name.startsWith("T_max") ? "°C" : "");
}

/** What kind of field a property is: {type, nullable, options?, items?, tuple?, schema}. */
function fieldKind(p) {
  let nullable = false, s = p;
  // a named schema (an enum such as Family or RunKind): its own description and default stay the field's
  if (p.$ref) s = Object.assign({}, deref(p), { description: p.description, default: p.default, title: p.title });
  if (p.anyOf) {
    const rest = p.anyOf.filter((x) => x.type !== "null");
    nullable = rest.length < p.anyOf.length;
    if (rest.length === 1) s = Object.assign({}, deref(rest[0]), { description: p.description, default: p.default, title: p.title });
    else if (rest.every((x) => x.type === "number" || x.type === "integer" || x.const !== undefined || x.type === "string"))
      return { type: "text", nullable, schema: p };       // float | "auto" and the like: typed as text, parsed below
    else return { type: "json", nullable, schema: p };
  }
  if (s.enum || s.const !== undefined) return { type: "select", nullable, options: s.enum || [s.const], schema: s };
  if (s.type === "boolean") return { type: "boolean", nullable, schema: s };
  if (s.type === "integer" || s.type === "number") return { type: s.type, nullable, schema: s };
  if (s.type === "array") {
    const items = deref(s.items || (s.prefixItems && s.prefixItems[0]) || {});
    if (items.type === "number" || items.type === "integer" || items.type === "string" || items.enum)
      return { type: "list", nullable, items, tuple: !!s.prefixItems, schema: s };
    return { type: "json", nullable, schema: s };
  }
  if (s.type === "object" && s.properties) return { type: "object", nullable, schema: s };
  if (s.type === "object") return { type: "json", nullable, schema: s };
  return { type: "text", nullable, schema: s };
}

// fields that name a part of the rig: choices of the layout's names (GET /api/rig), not free text
const LAYOUT_FIELDS = { actuator: "actuators", limb: "limbs", limbs: "limbs" };
function layoutNames(name, k) {
  const layout = state.rig && state.rig.layout, of = LAYOUT_FIELDS[name];
  if (!layout || !of || (name === "limbs" ? k.type !== "list" : k.type !== "text")) return null;
  return layout[of].map((x) => x.name);
}

function el(tag, attrs = {}, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== undefined && v !== null) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

function showValue(v) { return Array.isArray(v) ? v.join(", ") : v === null || v === undefined ? "" : String(v); }

/**
 * Fill ``container`` with a form for ``schema``. ``opts``: prefix (the path of these fields in the
 * request, e.g. "params"), omit (names filled elsewhere), values (initial values), order.
 */
export function buildForm(container, schema, opts = {}) {
  container.replaceChildren();
  container.classList.add("schema-form");
  container.dataset.prefix = opts.prefix || "";
  addFields(container, schema, opts.prefix || "", opts);
  const general = el("div", { class: "form-error small", "data-field-error": "" });
  container.append(general);
}

function addFields(container, schema, prefix, opts) {
  const omit = new Set(opts.omit || []);
  const required = new Set(schema.required || []);
  for (const [name, p0] of Object.entries(schema.properties || {})) {
    if (omit.has(name)) continue;
    const path = prefix ? `${prefix}.${name}` : name;
    const k = fieldKind(p0), p = k.schema;
    const unit = unitOf(name, p);
    const label = el("label", { class: "field", "data-path": path, "data-kind": k.type, title: p.description || "" });
    const caption = el("span", { class: "caption" }, name + (unit ? ` (${unit})` : "") + (required.has(name) ? " *" : ""));
    label.append(caption);
    let input;
    const initial = opts.values && opts.values[name];
    if (k.type === "object") {
      const fs = el("fieldset", { class: "sub", "data-path": path });
      fs.append(el("legend", {}, `${name}${p.description ? ": " + p.description : ""} (all empty: not sent)`));
      addFields(fs, p, path, { values: initial || {} });
      container.append(fs);
      continue;
    }
    const names = layoutNames(name, k);
    if (names && k.type === "list") {            // several of the layout's names: pick any
      input = el("select", { name: path, multiple: "", size: String(Math.min(names.length, 4)) });
      for (const n of names) input.append(el("option", { value: n }, n));
      if (Array.isArray(initial)) for (const o of input.options) o.selected = initial.includes(o.value);
      input.dataset.kind = "names";
    } else if (names) {                            // one of them, or none (the server's default)
      input = el("select", { name: path });
      input.append(el("option", { value: "" }, p.default !== undefined && p.default !== null ? `default (${p.default})` : "default"));
      for (const n of names) input.append(el("option", { value: JSON.stringify(n) }, n));
      if (initial !== undefined) input.value = JSON.stringify(initial);
      input.dataset.kind = "select";
    } else if (k.type === "select") {
      input = el("select", { name: path });
      if (k.nullable || !required.has(name)) input.append(el("option", { value: "" }, p.default !== undefined && p.default !== null ? `default (${p.default})` : "default"));
      for (const o of k.options) input.append(el("option", { value: JSON.stringify(o) }, String(o)));
      if (initial !== undefined) input.value = JSON.stringify(initial);
    } else if (k.type === "boolean") {
      input = el("select", { name: path });
      input.append(el("option", { value: "" }, `default (${p.default === undefined ? "—" : p.default ? "yes" : "no"})`),
        el("option", { value: "true" }, "yes"), el("option", { value: "false" }, "no"));
      if (initial !== undefined) input.value = String(initial);
    } else if (k.type === "integer" || k.type === "number") {
      input = el("input", { name: path, type: "number", inputmode: "decimal",
        step: k.type === "integer" ? "1" : "any",
        min: p.minimum ?? p.exclusiveMinimum, max: p.maximum ?? p.exclusiveMaximum,
        placeholder: p.default === undefined ? (required.has(name) ? "required" : "") : showValue(p.default) || "none" });
      if (initial !== undefined) input.value = showValue(initial);
    } else if (k.type === "json") {
      input = el("textarea", { name: path, rows: "1", placeholder: p.default === undefined || p.default === null ? "JSON, or empty" : JSON.stringify(p.default) });
      if (initial !== undefined) input.value = JSON.stringify(initial);
    } else {
      const ph = k.type === "list" ? (showValue(p.default) || (k.tuple ? "lo, hi" : "comma-separated")) : showValue(p.default);
      input = el("input", { name: path, type: "text", placeholder: ph || (required.has(name) ? "required" : "") });
      if (initial !== undefined) input.value = showValue(initial);
      if (k.type === "text" && Array.isArray(p0.examples) && p0.examples.length) {   // suggestions, any name allowed
        const list = el("datalist", { id: `suggest-${path.replace(/\W/g, "-")}` });
        for (const v of p0.examples) list.append(el("option", { value: v }));
        input.setAttribute("list", list.id);
        label.append(list);
      }
    }
    input.dataset.kind = input.dataset.kind || k.type;
    if (k.type === "list") input.dataset.items = k.items.type || "string";
    const limits = [p.minimum !== undefined ? `≥ ${p.minimum}` : p.exclusiveMinimum !== undefined ? `> ${p.exclusiveMinimum}` : "",
      p.maximum !== undefined ? `≤ ${p.maximum}` : p.exclusiveMaximum !== undefined ? `< ${p.exclusiveMaximum}` : ""].filter((x) => x).join(", ");
    label.append(input);
    if (limits) label.append(el("span", { class: "limits muted" }, limits));
    label.append(el("span", { class: "field-error", "data-field-error": path }));
    container.append(label);
  }
}

class FieldError extends Error {
  constructor(field, message) { super(message); this.field = field; }
}

function parseOne(text, type, path) {
  if (type === "number" || type === "integer") {
    const v = Number(text);
    if (text === "" || !Number.isFinite(v)) throw new FieldError(path, `"${text}" is not a number`);
    if (type === "integer" && !Number.isInteger(v)) throw new FieldError(path, `"${text}" is not a whole number`);
    return v;
  }
  return text;
}

/** The request body the user filled in (only filled fields); a FieldError names a field that cannot be read. */
export function readForm(container) {
  const out = {};
  const prefix = container.dataset.prefix ? container.dataset.prefix + "." : "";
  for (const input of container.querySelectorAll("[name]")) {
    const path = input.name, text = input.value.trim();
    if (text === "") continue;
    let v;
    const kind = input.dataset.kind;
    if (kind === "names") v = [...input.selectedOptions].map((o) => o.value);
    else if (kind === "select") v = JSON.parse(text);
    else if (kind === "boolean") v = text === "true";
    else if (kind === "integer" || kind === "number") v = parseOne(text, kind, path);
    else if (kind === "list") v = text.split(/[ ,;]+/).filter((x) => x !== "").map((x) => parseOne(x, input.dataset.items, path));
    else if (kind === "json") {
      try { v = JSON.parse(text); } catch (e) { throw new FieldError(path, "not valid JSON"); }
    } else v = text !== "" && Number.isFinite(Number(text)) ? Number(text) : text;   // e.g. float | "auto"
    let node = out;
    const parts = (prefix && path.startsWith(prefix) ? path.slice(prefix.length) : path).split(".");
    for (const part of parts.slice(0, -1)) node = node[part] = node[part] || {};
    node[parts[parts.length - 1]] = v;
  }
  return out;
}

export function clearErrors(container) {
  for (const e of container.querySelectorAll("[data-field-error]")) e.textContent = "";
  for (const e of container.querySelectorAll(".has-error")) e.classList.remove("has-error");
}

/** The request paths an error names: ParamError's ``field``, or FastAPI's ``loc`` list. */
function errorFields(err) {
  if (err.field) return [[err.field, err.message]];
  if (Array.isArray(err.detail)) return err.detail.map((d) => [(d.loc || []).filter((x) => x !== "body").join("."), d.msg]);
  return [];
}

/** Put ``err`` on the field it names (the longest path in the form that the named one starts with). */
export function showError(container, err) {
  clearErrors(container);
  const fields = err instanceof FieldError ? [[err.field, err.message]] : errorFields(err);
  let placed = false;
  for (const [field, text] of fields) {
    let best = null;
    for (const label of container.querySelectorAll("[data-path]")) {
      const p = label.dataset.path;
      if ((field === p || field.startsWith(p + ".")) && (!best || p.length > best.dataset.path.length)) best = label;
    }
    if (best) {
      best.classList.add("has-error");
      const slot = best.querySelector(`[data-field-error="${CSS.escape(best.dataset.path)}"]`) || best.querySelector("[data-field-error]");
      if (slot) slot.textContent = text;
      placed = true;
    }
  }
  if (!placed) container.querySelector(".form-error").textContent = err.message;
  return placed;
}

/** Read the form, call ``send(body)``, and show any error on its field; the reply, or null after an error. */
export async function submit(container, send) {
  clearErrors(container);
  let body;
  try { body = readForm(container); } catch (e) { showError(container, e); return null; }
  try { return await send(body); } catch (e) { showError(container, e); return null; }
}

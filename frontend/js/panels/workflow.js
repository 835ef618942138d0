// The Workflow view: the paper's pipeline in order, from GET /api/workflow. Each step shows whether this
// database has done it (with links to its runs and models), why it cannot start yet, and a Start button
// that sends the step's requests with their defaults (and the values typed into its fields).

import { api } from "../api.js";
import { $, esc } from "../dom.js";
import { openReview } from "../review.js";
import { state } from "../state.js";
import { refreshCampaigns } from "./campaigns.js";
import { refreshModels } from "./models.js";
import { refreshRig } from "./rig.js";
import { refreshRuns } from "./runs.js";
import { refreshThermal } from "./thermal.js";

const edited = {};          // step name -> {field path: text typed}, kept across refreshes
let last = "";
let busy = false;

function duration(s) {
  if (s === null || s === undefined) return "";
  const speed = (state.rig && state.rig.sim && state.rig.sim.speed) || 1;
  const human = (x) => x >= 5400 ? `${(x / 3600).toFixed(1)} h` : x >= 90 ? `${Math.round(x / 60)} min` : `${Math.round(x)} s`;
  return `about ${human(s)} of rig time` + (speed !== 1 ? ` (${human(s / speed)} at ×${speed})` : "");
}

function resultLink(r) {
  if (r.type === "run") return `<a href="#" data-open-run="${r.id}">${esc(r.label)}</a>`;
  if (r.type === "model") return `<a href="/api/models/${r.id}/download?format=json" download>${esc(r.label)}</a>`;
  if (r.type === "thermal_model") return `<a href="/api/thermal-models/${r.id}" target="_blank">${esc(r.label)}</a>`;
  if (r.type === "campaign") return `<span>${esc(r.label)}</span>`;
  return esc(r.label);
}

function fieldText(step, f) {
  const typed = (edited[step.name] || {})[f.path];
  if (typed !== undefined) return typed;
  return Array.isArray(f.value) ? f.value.join(", ") : String(f.value);
}

function stepHtml(step, next) {
  const stateText = step.done ? "done" : step.running ? step.running.label : step.blocked ? step.blocked : step.name === next ? "next" : "to do";
  const fields = step.fields.map((f) => `<label>${esc(f.label)}${f.unit ? ` (${esc(f.unit)})` : ""}
      <input data-field="${esc(f.path)}" data-list="${Array.isArray(f.value)}" value="${esc(fieldText(step, f))}"
        size="${Array.isArray(f.value) ? 18 : 6}"></label>`).join(" ");
  const canStart = step.requests.length && !step.blocked && !step.running;
  const label = step.done ? "Again" : "Start";
  return `<div class="wf-head"><span class="wf-mark">${step.done ? "✓" : step.name === next ? "→" : "·"}</span>
      <strong>${esc(step.title)}</strong> <span class="wf-state small">${esc(stateText)}</span></div>
    <div class="small muted">${esc(step.what)}</div>
    ${step.results.length ? `<div class="wf-results small">${step.results.map(resultLink).join(" · ")}</div>` : ""}
    ${step.requests.length ? `<div class="wf-form control small">${fields}
      <button class="wf-start" data-step="${esc(step.name)}" ${canStart ? "" : "disabled"}>${label}</button>
      <span class="muted">${esc(duration(step.expected_run_s))}</span></div>` : ""}
    <div class="wf-msg small"></div>`;
}

export async function refreshWorkflow() {
  let wf;
  try { wf = await api("GET", "/api/workflow"); } catch (e) { console.warn("refresh (workflow):", e); return; }
  const key = JSON.stringify(wf) + ((state.rig && state.rig.sim && state.rig.sim.speed) || 1);
  if (key === last) return;
  const list = $("wf-steps");
  if (list.contains(document.activeElement) && document.activeElement.tagName === "INPUT") return;  // typing
  last = key;
  state.workflow = wf;
  const summary = $("wf-summary");
  const next = wf.steps.find((s) => s.name === wf.next);
  summary.dataset.done = String(wf.done);
  summary.dataset.next = wf.next || "";
  summary.textContent = `${wf.done} of ${wf.steps.length} steps done` + (next ? ` · next: ${next.title}` : " · the pipeline is complete");
  list.innerHTML = wf.steps.map((s) => `<li class="wf-step" data-step="${esc(s.name)}" data-done="${s.done}"
    data-next="${s.name === wf.next}" data-blocked="${!!s.blocked}" data-running="${!!s.running}">${stepHtml(s, wf.next)}</li>`).join("");
}

function setPath(body, path, value) {
  const keys = path.split(".");
  let node = body;
  for (const k of keys.slice(0, -1)) node = node[k] = node[k] || {};
  node[keys[keys.length - 1]] = value;
}

function parseField(input) {
  const text = input.value.trim();
  if (input.dataset.list === "true") {
    const items = text.split(/[,\s]+/).filter(Boolean).map(Number);
    if (!items.length || items.some((x) => !Number.isFinite(x))) throw new Error(`${input.closest("label").textContent.trim()}: numbers separated by commas`);
    return items;
  }
  const x = Number(text);
  if (text === "" || !Number.isFinite(x)) throw new Error(`${input.closest("label").textContent.trim()}: a number`);
  return x;
}

async function start(name) {
  const step = state.workflow.steps.find((s) => s.name === name);
  const li = document.querySelector(`.wf-step[data-step="${CSS.escape(name)}"]`);
  const out = li.querySelector(".wf-msg");
  out.textContent = ""; out.classList.remove("warn");
  busy = true;
  try {
    const values = {};
    for (const input of li.querySelectorAll("input[data-field]")) values[input.dataset.field] = parseField(input);
    const done = [];
    for (const req of step.requests) {
      const body = JSON.parse(JSON.stringify(req.body));
      for (const [path, v] of Object.entries(values)) setPath(body, path, v);
      const res = await api(req.method, req.path, body);
      done.push(res && res.id !== undefined ? `${res.kind || "done"} ${res.id}` : "done");
    }
    delete edited[name];
    out.textContent = `started: ${done.join(", ")}`;
    refreshRig(); refreshRuns(); refreshThermal(); refreshModels(); refreshCampaigns();
  } catch (e) {
    out.textContent = e.message; out.classList.add("warn");
  } finally {
    busy = false;
    last = "";
    refreshWorkflow();
  }
}

export function wireWorkflow() {
  const list = $("wf-steps");
  list.addEventListener("click", (ev) => {
    const btn = ev.target.closest("button.wf-start");
    if (btn && !busy) { start(btn.dataset.step); return; }
    const link = ev.target.closest("a[data-open-run]");
    if (link) { ev.preventDefault(); openReview(Number(link.dataset.openRun)); window.scrollTo({ top: 0, behavior: "smooth" }); }
  });
  list.addEventListener("input", (ev) => {
    const input = ev.target.closest("input[data-field]");
    if (!input) return;
    const name = input.closest(".wf-step").dataset.step;
    (edited[name] = edited[name] || {})[input.dataset.field] = input.value;
  });
  list.addEventListener("focusout", () => setTimeout(refreshWorkflow, 0));
}

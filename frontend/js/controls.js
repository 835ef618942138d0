// Every control's handler, wired once at start-up.

import { api, authHeaders, followJob } from "./api.js";
import { $, msg } from "./dom.js";
import { bodySchema, buildForm, campaignParamsSchema, layoutOmits, runParamsSchema, submit } from "./forms.js";
import { fetchView, wireReview } from "./review.js";
import { state } from "./state.js";
import { refreshCampaigns } from "./panels/campaigns.js";
import { extrapolationNote, refreshModels, showFamilies, showHysteresis, showModel, showSweep } from "./panels/models.js";
import { refreshRig } from "./panels/rig.js";
import { addAnnotation, pickedRuns, refreshRuns, showEnded, wireRunFilters } from "./panels/runs.js";
import { clearBuffers, seedSoon } from "./charts.js";
import { refreshThermal, showThermal } from "./panels/thermal.js";

// A form can be asked for again before the last request's schema arrives (the kind changed, the stream's
// hello told the layout): only the newest request builds it, and every caller's promise settles once the
// newest has built it, so a stale answer never replaces the form and nobody waits on the wrong build.
function newestBuilds(container, ask) {
  let asked = 0, built = Promise.resolve();
  return () => {
    const mine = ++asked, multi = state.multi;
    const [schema, opts] = ask(multi);
    built = schema.then((s) => {
      if (mine !== asked) return built;
      buildForm($(container), s, opts);
      $(container).dataset.severalActuators = String(multi);
    });
    return built;
  };
}

/** The run form for the chosen kind, from its params schema (one for every layout, less what this one ignores). */
export const runForm = newestBuilds("run-form", (multi) => [runParamsSchema($("run-kind").value),
  { prefix: "params", omit: layoutOmits(multi) }]);

/** The campaign's shared babbling parameters: the campaign sets T_max, the plate and its limb itself. */
export const campaignForm = newestBuilds("camp-params", (multi) => [campaignParamsSchema(),
  { prefix: "params", omit: ["T_max", "plate_mm", "limbs", ...layoutOmits(multi)] }]);

// body[data-forms="ready"] (what scripts and tests wait for) only while no form is being rebuilt
let formsBuilt = false, rebuilding = 0;

/** The run and campaign forms again, for the layout the stream's hello told. */
export function rebuildForLayout() {
  rebuilding++;
  document.body.dataset.forms = "building";
  return Promise.all([runForm(), campaignForm()]).finally(() => {
    if (--rebuilding === 0 && formsBuilt) document.body.dataset.forms = "ready";
  });
}

/** Every request form, from the OpenAPI document (run_ids come from the ticked runs, not a field). */
export async function buildForms() {
  await runForm();
  buildForm($("camp-grid"), await bodySchema("post", "/api/campaigns"), { omit: ["params"] });
  await campaignForm();
  buildForm($("tm-fit-form"), await bodySchema("post", "/api/thermal-models"), { omit: ["run_ids"] });
  buildForm($("tm-sup-form"), await bodySchema("post", "/api/thermal-models/{model_id}/activate"));
  buildForm($("fit-form"), await bodySchema("post", "/api/models"), { omit: ["run_ids"] });
  buildForm($("th-form"), await bodySchema("post", "/api/models/{model_id}/threshold"), { omit: ["run_ids"] });
  buildForm($("ol-form"), await bodySchema("post", "/api/analysis/operating-limit"), { omit: ["run_ids"] });
  formsBuilt = true;
  if (rebuilding === 0) document.body.dataset.forms = "ready";
}

/** The limb (and side) a scenario change names: every simulated rig takes them (its only limb by name too). */
function simWhere(withSide) {
  const r = state.rig;
  if (!r || !r.sim) return {};
  const out = { limb: $("sim-limb").value };
  if (withSide) out.side = parseInt($("sim-side").value, 10);
  return out;
}

export function wire() {
  wireRunFilters();
  wireReview();
  $("voltage-slider").oninput = () => { state.voltageEdited = true; $("voltage-input").value = $("voltage-slider").value; };
  $("voltage-input").oninput = () => { state.voltageEdited = true; $("voltage-slider").value = $("voltage-input").value; };
  $("reflex-arm").onclick = async () => {
    const body = { limit_N: Number($("reflex-limit").value) };
    if (!$("reflex-limb-row").classList.contains("hidden")) body.limb = $("reflex-limb").value;
    if (!$("reflex-retract-row").classList.contains("hidden") && $("reflex-retract").checked) {
      body.retract = true;
      body.retract_s = Number($("reflex-retract-s").value);
    }
    try {
      const r = await api("POST", "/api/reflex", body);
      msg("reflex-msg", r.warning ? `armed — ${r.warning}` : `armed at ${body.limit_N} N`);
      refreshRig();
    } catch (e) { msg("reflex-msg", e.message); }
  };
  $("reflex-release").onclick = async () => {
    try { await api("DELETE", "/api/reflex"); msg("reflex-msg", "released"); refreshRig(); }
    catch (e) { msg("reflex-msg", e.message); }
  };
  $("apply-voltage").onclick = async () => {
    const value = parseFloat($("voltage-input").value);
    const board = state.rig && state.rig.rig.board;
    try {
      const r = await api("POST", "/api/rig/output", board ? { duty: value } : { voltage: value });
      state.voltageEdited = false;
      const name = Object.keys(r.voltage)[0];
      msg("output-msg", board ? `commanded duty ${r.duty[name]} (${r.voltage[name].toFixed(3)} V of the same power)`
        : `commanded ${r.voltage[name] ?? r.voltage} V`);
    } catch (e) { msg("output-msg", e.message); }
  };
  $("estop").onclick = async () => {
    try { await api("POST", "/api/rig/stop"); $("voltage-input").value = 0; $("voltage-slider").value = 0;
      msg("output-msg", "emergency stop: output at the floor"); refreshRig(); } catch (e) { msg("output-msg", e.message); }
  };
  $("run-kind").onchange = () => runForm().catch((e) => msg("run-msg", e.message));
  $("start-run").onclick = async () => {
    const r = await submit($("run-form"), (params) => api("POST", "/api/runs", { kind: $("run-kind").value, params }));
    if (r) {
      msg("run-msg", `run ${r.id} (${r.kind}) started${r.notice ? `: ${r.notice}` : ""}`);
      if (r.notice) msg("output-msg", r.notice);
      refreshRig();
    } else msg("run-msg", "");
  };
  $("camp-start").onclick = async () => {
    const c = await submit($("camp-form"), (body) => api("POST", "/api/campaigns", body));
    if (c) { $("camp-state").textContent = `campaign ${c.id} started: ${c.n_runs} runs`; refreshCampaigns(); }
  };
  $("camp-stop").onclick = async () => { if (state.campaignId) { await api("POST", `/api/campaigns/${state.campaignId}/stop`).catch((e) => msg("camp-state", e.message)); refreshCampaigns(); } };
  $("camp-confirm").onclick = async () => { if (state.campaignId) { await api("POST", `/api/campaigns/${state.campaignId}/confirm`); refreshCampaigns(); } };
  $("fit-model").onclick = async () => {
    msg("fit-msg", "fitting…");
    const m = await submit($("fit-form"), (body) => api("POST", "/api/models", { ...body, run_ids: pickedRuns() }));
    if (!m) { msg("fit-msg", ""); return; }
    msg("fit-msg", `model ${m.id}: CV MAE ${(m.validation.mae ?? m.validation.mae_N).toFixed(4)} ${m.validation.unit || "N"} on ${m.training.n_samples} samples ${extrapolationNote(m.validation.extrapolation, m.validation.unit || "N")}`);
    await refreshModels(); showModel(m.id);
  };
  $("fam-compare").onclick = async () => {
    msg("fit-msg", "comparing families (every family fitted on every fold)…");
    const job = await submit($("fit-form"), (body) => {
      const keep = ["kind", "inputs", "target", "degree", "folds", "shuffle", "history"];
      const req = Object.fromEntries(Object.entries(body).filter(([k]) => keep.includes(k)));
      return api("POST", "/api/analysis/families", { ...req, run_ids: pickedRuns() });
    });
    if (!job) { msg("fit-msg", ""); return; }
    let r;
    try { r = await followJob(job, "fit-msg", "comparing families"); } catch (e) { msg("fit-msg", e.message); return; }
    msg("fit-msg", `best: ${r.best}` + (r.gain_over_poly ? `, ${r.gain_over_poly.toFixed(2)}× lower error than poly` : ""));
    showFamilies(r);
  };
  $("hy-show").onclick = showHysteresis;
  $("ol-run").onclick = async () => {
    msg("ol-msg", "sweeping…");
    const job = await submit($("ol-form"), (body) => api("POST", "/api/analysis/operating-limit", { ...body, run_ids: pickedRuns() }));
    if (!job) { msg("ol-msg", ""); return; }
    let r;
    try { r = await followJob(job, "ol-msg", "sweeping T_max"); } catch (e) { msg("ol-msg", e.message); return; }
    msg("ol-msg", `limit: ${r.limit_T_max === null ? "none" : r.limit_T_max + " °C"} (${r.rule})`); showSweep(r);
  };
  $("import-btn").onclick = async () => {
    const f = $("import-file").files[0];
    if (!f) { msg("import-msg", "choose a file first"); return; }
    const form = new FormData(); form.append("file", f);
    const headers = authHeaders();
    const res = await fetch("/api/datasets", { method: "POST", body: form, headers });
    const data = await res.json().catch(() => ({}));
    msg("import-msg", res.ok ? `imported as run ${data.id} (${data.n_samples} samples)` : (data.detail || res.statusText));
    refreshRuns();
  };
  $("tm-fit").onclick = async () => {
    const m = await submit($("tm-fit-form"), (body) => api("POST", "/api/thermal-models", { ...body, run_ids: pickedRuns() }));
    if (!m) return;
    msg("tm-msg", `model ${m.id} (${m.input}): a1 = ${m.a1.toFixed(5)}, RMSE ${m.rmse_C.toFixed(3)} °C`); await refreshThermal(); showThermal(m.id);
  };
  $("tm-deactivate").onclick = async () => {
    try { await api("POST", "/api/thermal-models/deactivate"); msg("tm-msg", "supervisor released: the hard trip alone bounds manual output");
      refreshRig(); refreshThermal(); } catch (e) { msg("tm-msg", e.message); }
  };
  $("stop-run").onclick = async () => {
    if (!state.runId) { msg("run-msg", "no run is recording"); return; }
    try { const r = await api("POST", `/api/runs/${state.runId}/stop`); msg("run-msg", `run ${r.id} ${r.status}, ${r.n_samples} samples`);
      if (r.status !== "running") showEnded(r.id, r.status, r.end_reason);   // the stream says so too, unless it is reconnecting
      refreshRig(); refreshRuns(); }
    catch (e) { msg("run-msg", e.message); }
  };
  for (const id of ["plate-input", "ambient-input"]) $(id).addEventListener("input", () => { state.scenarioEdited = true; });
  $("set-plate").onclick = async () => {
    const v = $("plate-input").value, amb = $("ambient-input").value;
    const body = { plate_mm: v === "" ? null : parseFloat(v), noise: $("noise-input").checked, ...simWhere(true) };
    if (amb !== "") body.T_amb_C = parseFloat(amb);
    try { const r = await api("PUT", "/api/rig/sim", body);
      state.scenarioEdited = false;
      const plate = r.plates[body.limb], several = Object.keys(r.plates).length > 1;
      msg("sim-msg", (several ? `${body.limb}: ` : "") + (!plate || plate.plate_mm === null ? "no plate" : `plate at ${plate.plate_mm} mm` +
        (plate.side ? ` on side ${plate.side > 0 ? "+1" : "−1"}` : "")) + `, ambient ${r.T_amb_C} °C, noise ${r.noise ? "on" : "off"}`);
    } catch (e) { msg("sim-msg", e.message); }
  };
  $("push").onclick = async () => {
    const mode = $("push-mode").value, duration_s = parseFloat($("push-duration").value);
    const body = { ...(mode === "pad" ? { mode, depth_mm: parseFloat($("push-depth").value), duration_s } : { mode, force_N: parseFloat($("push-force").value), duration_s }),
      ...simWhere(mode === "pad") };
    try { const r = await api("POST", "/api/rig/sim/push", body);
      msg("sim-msg", mode === "pad" ? `pad pressed ${r.depth_mm} mm for ${r.duration_s} s` : `push ${r.force_N} N for ${r.duration_s} s`);
    } catch (e) { msg("sim-msg", e.message); }
  };
  $("window-s").onchange = () => {
    state.windowS = parseFloat($("window-s").value); state.dirty = true;
    $("window-note").textContent = "";
    clearBuffers();                           // another bucket width: the past is fetched again at it
    if (state.review) { state.review.stale = true; fetchView(); }
    seedSoon();
  };
  $("pause").onclick = () => {
    state.paused = !state.paused;
    $("pause").dataset.paused = String(state.paused);
    $("pause").textContent = state.paused ? "Resume" : "Pause";
    state.dirty = true;                     // rows kept arriving while paused: the resumed view has them all
  };
  $("ann-add").onclick = async () => {
    // on the run under review at its cursor, else on the recording run now; or at the times typed
    const text = $("ann-text").value.trim();
    const review = state.review;
    const runId = review ? review.run.id : state.annotationsRun;
    if (!text || runId === null || runId === undefined) { msg("run-msg", "notes go on a run: start one or open one first"); return; }
    const now = review ? review.cursor : Math.max(0, (state.last && state.last.t) || 0);
    const t = $("ann-t").value === "" ? now : Number($("ann-t").value);
    const body = { t, text, t_end: $("ann-t-end").value === "" ? null : Number($("ann-t-end").value) };
    try {
      const a = await api("POST", `/api/runs/${runId}/annotations`, body);
      $("ann-text").value = ""; $("ann-t").value = ""; $("ann-t-end").value = "";
      if (review) { review.annotations.push(a); state.dirty = true; }
      addAnnotation(a);
      msg("run-msg", "");
    } catch (e) { msg("run-msg", e.message); }
  };
  $("unlock").onclick = () => {
    const t = prompt("The API token:");
    if (t) { localStorage.setItem("smasense-token", t); refreshRig(); }
  };
}

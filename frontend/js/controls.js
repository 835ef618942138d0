// Every control's handler, wired once at start-up.

import { api, authHeaders, token } from "./api.js";
import { $, esc, fmt, msg, parseList, parseParams, PLOT_CONFIG, VIEW_LAYOUT } from "./dom.js";
import { state } from "./state.js";
import { refreshCampaigns } from "./panels/campaigns.js";
import { refreshModels, showHysteresis, showModel, showSweep } from "./panels/models.js";
import { refreshRig } from "./panels/rig.js";
import { addAnnotation, refreshRuns } from "./panels/runs.js";
import { refreshHistory } from "./charts.js";
import { refreshThermal, showThermal } from "./panels/thermal.js";

export function wire() {
  $("voltage-slider").oninput = () => { state.voltageEdited = true; $("voltage-input").value = $("voltage-slider").value; };
  $("voltage-input").oninput = () => { state.voltageEdited = true; $("voltage-slider").value = $("voltage-input").value; };
  $("apply-voltage").onclick = async () => {
    try { const r = await api("POST", "/api/rig/output", { voltage: parseFloat($("voltage-input").value) });
      state.voltageEdited = false; msg("output-msg", `commanded ${r.voltage} V`); } catch (e) { msg("output-msg", e.message); }
  };
  $("estop").onclick = async () => {
    try { await api("POST", "/api/rig/stop"); $("voltage-input").value = 0; $("voltage-slider").value = 0;
      msg("output-msg", "emergency stop: output at the floor"); refreshRig(); } catch (e) { msg("output-msg", e.message); }
  };
  $("start-run").onclick = async () => {
    try {
      const r = await api("POST", "/api/runs", { kind: $("run-kind").value, params: parseParams("run-params") });
      msg("run-msg", `run ${r.id} (${r.kind}) started`); refreshRig();
    } catch (e) { msg("run-msg", e.message); }
  };
  $("camp-start").onclick = async () => {
    try {
      const c = await api("POST", "/api/campaigns", { plate_mm: parseList($("camp-plates").value), T_max: parseList($("camp-tmax").value), params: parseParams("camp-params") });
      $("camp-state").textContent = `campaign ${c.id} started: ${c.n_runs} runs`; refreshCampaigns();
    } catch (e) { $("camp-state").textContent = e.message; }
  };
  $("camp-stop").onclick = async () => { if (state.campaignId) { await api("POST", `/api/campaigns/${state.campaignId}/stop`).catch((e) => msg("camp-state", e.message)); refreshCampaigns(); } };
  $("camp-confirm").onclick = async () => { if (state.campaignId) { await api("POST", `/api/campaigns/${state.campaignId}/confirm`); refreshCampaigns(); } };
  $("fit-model").onclick = async () => {
    const body = { kind: $("fit-kind").value, run_ids: parseList($("fit-runs").value),
      inputs: $("fit-inputs").value.split(/[ ,;]+/).filter((x) => x), degree: parseInt($("fit-degree").value),
      target: $("fit-target").value || null,
      folds: parseInt($("fit-folds").value), shuffle: $("fit-shuffle").checked, regimes: $("fit-regimes").value,
      T_max: $("fit-tmax").value === "" ? null : parseFloat($("fit-tmax").value) };
    msg("fit-msg", "fitting…");
    try { const m = await api("POST", "/api/models", body);
      msg("fit-msg", `model ${m.id}: CV MAE ${(m.validation.mae ?? m.validation.mae_N).toFixed(4)} ${m.validation.unit || "N"} on ${m.training.n_samples} samples`); await refreshModels(); showModel(m.id);
    } catch (e) { msg("fit-msg", e.message); }
  };
  $("hy-show").onclick = showHysteresis;
  $("ol-run").onclick = async () => {
    msg("ol-msg", "sweeping…");
    try { const r = await api("POST", "/api/analysis/operating-limit", { run_ids: parseList($("ol-runs").value) });
      msg("ol-msg", `limit: ${r.limit_T_max === null ? "none" : r.limit_T_max + " °C"} (${r.rule})`); showSweep(r);
    } catch (e) { msg("ol-msg", e.message); }
  };
  $("import-btn").onclick = async () => {
    const f = $("import-file").files[0];
    if (!f) { msg("import-msg", "choose a file first"); return; }
    const form = new FormData(); form.append("file", f);
    const headers = token() ? { Authorization: "Bearer " + token() } : {};
    const res = await fetch("/api/datasets", { method: "POST", body: form, headers });
    const data = await res.json().catch(() => ({}));
    msg("import-msg", res.ok ? `imported as run ${data.id} (${data.n_samples} samples)` : (data.detail || res.statusText));
    refreshRuns();
  };
  $("tm-fit").onclick = async () => {
    try { const m = await api("POST", "/api/thermal-models", { run_ids: parseList($("tm-runs").value), input: $("tm-input").value });
      msg("tm-msg", `model ${m.id} (${m.input}): a1 = ${m.a1.toFixed(5)}, RMSE ${m.rmse_C.toFixed(3)} °C`); await refreshThermal(); showThermal(m.id);
    } catch (e) { msg("tm-msg", e.message); }
  };
  $("tm-deactivate").onclick = async () => {
    try { await api("POST", "/api/thermal-models/deactivate"); msg("tm-msg", "supervisor released: the hard trip alone bounds manual output");
      refreshRig(); refreshThermal(); } catch (e) { msg("tm-msg", e.message); }
  };
  $("stop-run").onclick = async () => {
    if (!state.runId) return;
    try { const r = await api("POST", `/api/runs/${state.runId}/stop`); msg("run-msg", `run ${r.id} ${r.status}, ${r.n_samples} samples`); refreshRig(); refreshRuns(); }
    catch (e) { msg("run-msg", e.message); }
  };
  $("set-plate").onclick = async () => {
    const v = $("plate-input").value, amb = $("ambient-input").value;
    const body = { plate_mm: v === "" ? null : parseFloat(v), noise: $("noise-input").checked };
    if (amb !== "") body.T_amb_C = parseFloat(amb);
    try { const r = await api("PUT", "/api/rig/sim", body);
      msg("sim-msg", (r.plate_mm === null ? "no plate" : `plate at ${r.plate_mm} mm`) + `, ambient ${r.T_amb_C} °C, noise ${r.noise ? "on" : "off"}`);
    } catch (e) { msg("sim-msg", e.message); }
  };
  $("push").onclick = async () => {
    const mode = $("push-mode").value, duration_s = parseFloat($("push-duration").value);
    const body = mode === "pad" ? { mode, depth_mm: parseFloat($("push-depth").value), duration_s } : { mode, force_N: parseFloat($("push-force").value), duration_s };
    try { const r = await api("POST", "/api/rig/sim/push", body);
      msg("sim-msg", mode === "pad" ? `pad pressed ${r.depth_mm} mm for ${r.duration_s} s` : `push ${r.force_N} N for ${r.duration_s} s`);
    } catch (e) { msg("sim-msg", e.message); }
  };
  $("window-s").onchange = () => {
    state.windowS = parseFloat($("window-s").value); state.history = null; state.historyEnd = null; state.dirty = true;
    $("window-note").textContent = "";
    refreshHistory().catch((e) => msg("window-note", e.message));
  };
  $("pause").onclick = () => {
    state.paused = !state.paused;
    $("pause").dataset.paused = String(state.paused);
    $("pause").textContent = state.paused ? "Resume" : "Pause";
    state.dirty = true;                     // rows kept arriving while paused: the resumed view has them all
  };
  $("ann-add").onclick = async () => {
    const text = $("ann-text").value.trim();
    const runId = state.annotationsRun;
    if (!text || runId === null || runId === undefined) { msg("run-msg", "notes go on a run: start one or open one first"); return; }
    try {
      const a = await api("POST", `/api/runs/${runId}/annotations`, { t: Math.max(0, (state.last && state.last.t) || 0), text });
      $("ann-text").value = "";
      addAnnotation(a);
    } catch (e) { msg("run-msg", e.message); }
  };
  $("unlock").onclick = () => {
    const t = prompt("The API token:");
    if (t) { localStorage.setItem("smasense-token", t); refreshRig(); }
  };
}

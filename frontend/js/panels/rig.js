// The rig: live readout, output, supervisor line, status at a glance, read-only mode.

import { api, token } from "../api.js";
import { $, esc, fmt } from "../dom.js";
import { state } from "../state.js";
import { showProgress } from "./runs.js";

export function showReadout(s) {
  if (!s) return;
  const rows = [["t", fmt(s.t, 2), "s"], ["u", fmt(s.u, 3), "V"], ["i", fmt(s.i, 3), "A"], ["R", fmt(s.R, 4), "Ω"],
    ["T", fmt(s.T, 2), "°C"], ["θ", fmt(s.theta, 2), "deg"], ["F_sma", fmt(s.F_sma, 3), "N"], ["F_ext", fmt(s.F_ext, 3), "N"],
    ["F_hat", fmt(s.F_hat, 3), "N"]];
  $("readout").innerHTML = rows.map((r) => `<tr><td>${esc(r[0])}</td><td>${esc(r[1])}</td><td>${esc(r[2])}</td></tr>`).join("");
  const levels = (state.rig && state.rig.contact_levels) || [];    // the server's names (columns.CONTACT_LEVELS)
  const st = s.contact === null || s.contact === undefined ? "unknown" : levels[s.contact] || "unknown";
  const el = $("contact");
  if (el.dataset.contactState !== st) { el.dataset.contactState = st; el.textContent = st; }
  $("contact-detail").textContent = st === "unknown" ? "no estimator active" : `F_hat = ${fmt(s.F_hat, 3)} N`;
}

// --- stream -------------------------------------------------------------------------------

export async function refreshRig() {
  try {
    const rig = await api("GET", "/api/rig");
    state.rig = rig;
    showStatus(rig);
    setReadOnly(rig.access.writes_need_token && !token());
    $("rig-name").textContent = rig.rig.name;
    const speed = rig.sim && rig.sim.speed && rig.sim.speed !== 1 ? ` (sim ×${rig.sim.speed})` : "";
    $("loop-rate").textContent = rig.achieved_rate_hz ? `loop ${rig.achieved_rate_hz.toFixed(1)} ticks/s${speed}` : "";
    for (const id of ["voltage-input", "voltage-slider"]) {
      $(id).max = rig.rig.V_max_V;
      if (document.activeElement !== $(id) && !state.voltageEdited) $(id).value = rig.manual_V;
    }
    state.runId = rig.run ? rig.run.id : null;
    $("run-state").textContent = rig.run ? `run ${rig.run.id} (${rig.run.kind}) recording` : "no run";
    if (rig.run && rig.run.progress) showProgress(rig.run.progress, rig.run.id);
    $("start-run").disabled = !!rig.run;
    $("stop-run").disabled = !rig.run;
    $("sim-card").classList.toggle("hidden", !rig.sim);
    if (rig.sim && document.activeElement !== $("plate-input")) $("plate-input").value = rig.sim.plate_mm ?? "";
    if (rig.sim && document.activeElement !== $("ambient-input")) $("ambient-input").value = rig.sim.T_amb_C;
    if (rig.fault) { $("fault").textContent = "Fault: " + rig.fault; $("fault").classList.remove("hidden"); }
    showSupervisor(rig.supervisor);
  } catch (e) { if (state.ws) console.warn("refreshRig:", e); }
}

export function showSupervisor(sup) {
  const el = $("supervisor");
  const s = sup && (sup.run || sup.active);
  const st = !s ? "off" : sup.limiting ? "limiting" : "armed";
  el.dataset.supervisorState = st;
  el.textContent = !s ? "supervisor: none (hard trip only)"
    : `supervisor: thermal model ${s.thermal_model_id ?? "(run's)"} (${s.input}), T_max ${s.T_max} °C, γ ${s.gamma}` +
      (sup.run ? " — the run's own" : "") + (sup.limiting ? " — LIMITING" : "");
  el.classList.toggle("limiting", !!sup && sup.limiting);
}

let dbShown = false;

/** Status at a glance: which rig, the supervisor's model, the estimator, stream continuity, the database. */
export function showStatus(rig) {
  const kind = rig.rig.kind === "sim" ? "simulated" : rig.sim ? "emulated" : "hardware";
  const el = $("st-rig");
  el.dataset.rigKind = kind;
  el.textContent = `rig: ${kind}` + (rig.rig.kind === "hardware" && rig.rig.psu_channel ? `, supply channel ${rig.rig.psu_channel}` : "") +
    (rig.achieved_rate_hz ? `, loop ${rig.achieved_rate_hz.toFixed(1)} / ${rig.rate_hz} Hz` : "");
  const sup = rig.supervisor.run || rig.supervisor.active;
  $("st-thermal").textContent = sup ? `thermal model ${sup.thermal_model_id ?? "(run's)"} (${sup.input}), T_max ${sup.T_max} °C` +
    (rig.supervisor.limiting ? ", limiting" : "") : "no thermal model active";
  const est = rig.estimator || {};
  const parts = Object.entries(est).filter(([, v]) => v !== null && v !== undefined).map(([k, v]) => `${k} ${typeof v === "object" ? JSON.stringify(v) : v}`);
  $("st-estimator").textContent = parts.length ? `estimator: ${parts.join(", ")}` : "no estimator active";
  const st = $("st-stream");
  st.dataset.gaps = state.gaps; st.dataset.dropped = state.dropped;
  st.textContent = `stream: ${state.gaps} gaps, ${state.dropped} messages dropped` + (state.paused ? " (view paused)" : "");
  if (!dbShown) {
    dbShown = true;
    api("GET", "/api/health").then((h) => { $("st-db").textContent = `database: ${h.db}`; }).catch(() => { dbShown = false; });
  }
}

/** Without the token a guarded server asks for, the page shows no controls and keeps streaming. */
export function setReadOnly(readOnly) {
  state.readOnly = readOnly;
  document.body.classList.toggle("read-only", readOnly);
  $("unlock").classList.toggle("hidden", !readOnly);
}

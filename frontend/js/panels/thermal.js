// Thermal models: the table, the fit plot, the supervisor's activation.

import { api } from "../api.js";
import { $, esc, msg } from "../dom.js";
import { submit } from "../forms.js";
import { state } from "../state.js";
import { refreshRig } from "./rig.js";
import { pickedRuns } from "./runs.js";

export async function refreshThermal() {
  try {
    const models = await api("GET", "/api/thermal-models");
    $("tm-table").querySelector("tbody").innerHTML = models.map((m) => `<tr data-tm-id="${esc(m.id)}" class="${state.rig && state.rig.supervisor.active && state.rig.supervisor.active.thermal_model_id === m.id ? "active-model" : ""}"><td>${esc(m.id)}</td><td>${esc(m.input)}${m.structure === "two_node" ? " · two-node" : ""}</td>
      <td>${m.a1.toFixed(6)}</td><td>${m.a2.toExponential(4)}</td><td>${m.a3.toExponential(4)}</td><td>${m.rate_hz.toFixed(1)} Hz</td>
      <td>${(m.tau_s || NaN).toFixed(1)}</td><td>${m.rmse_C.toFixed(3)}</td><td>${esc(m.run_ids.join(", "))}</td>
      <td><a href="#" data-show-tm="${esc(m.id)}">fit plot</a><span class="control"> · <a href="#" data-supervise-tm="${esc(m.id)}">supervise</a></span></td></tr>`).join("");
    for (const a of document.querySelectorAll("[data-show-tm]")) a.onclick = (ev) => { ev.preventDefault(); showThermal(a.dataset.showTm); };
    for (const a of document.querySelectorAll("[data-supervise-tm]")) a.onclick = async (ev) => {
      ev.preventDefault();
      const s = await submit($("tm-sup-form"), (body) => api("POST", `/api/thermal-models/${a.dataset.superviseTm}/activate`, body));
      if (!s) return;
      msg("tm-msg", `thermal model ${s.thermal_model_id} supervises ${s.actuator}: the ${s.guard === "wire" ? "wire's estimate" : "thermocouple"} ≤ ${s.T_max} °C, γ ${s.gamma}`);
      refreshRig(); refreshThermal();
    };
  } catch (e) { console.warn("refresh (thermal):", e); }
}

export async function showThermal(id) {
  const m = await api("GET", `/api/thermal-models/${id}`);
  const el = $("chart-thermal");
  el.classList.remove("hidden");
  const p = m.preview;
  const traces = [
    { x: p.k, y: p.T_next, name: "measured T[k+1]", mode: "lines", line: { color: "#dc2626", width: 1 } },
    { x: p.k, y: p.T_pred, name: "a1 T[k] + a2 u[k] + a3", mode: "lines", line: { color: "#2563eb", width: 1, dash: "dot" } },
  ];
  const two = m.structure === "two_node" ? m.two_node : null;
  if (two) traces.push(   // the two-node model run from each run's start: its reading and the wire it implies
    { x: two.preview.k, y: two.preview.T_tc_sim, name: "two-node: thermocouple", mode: "lines", line: { color: "#059669", width: 1, dash: "dash" } },
    { x: two.preview.k, y: two.preview.T_wire_sim, name: `two-node: wire (ρ ${two.model.rho})`, mode: "lines", line: { color: "#f59e0b", width: 1 } });
  Plotly.newPlot(el, traces, { title: { text: `Thermal model ${m.id}: one-step prediction (RMSE ${m.rmse_C.toFixed(3)} °C)` +
    (two ? `; two-node simulated RMSE ${two.rmse_C.toFixed(2)} °C` : ""), font: { size: 13 } },
       height: 300, margin: { l: 48, r: 10, t: 30, b: 30 }, xaxis: { title: { text: "sample k" } }, yaxis: { title: { text: "T (°C)" } } },
     { displaylogo: false, responsive: true });
}

/** Fit a thermal model; release the supervisor. */
export function wireThermal() {
  $("tm-fit").onclick = async () => {
    const m = await submit($("tm-fit-form"), (body) => api("POST", "/api/thermal-models", { ...body, run_ids: pickedRuns() }));
    if (!m) return;
    msg("tm-msg", `model ${m.id} (${m.input}): a1 = ${m.a1.toFixed(5)}, RMSE ${m.rmse_C.toFixed(3)} °C`); await refreshThermal(); showThermal(m.id);
  };
  $("tm-deactivate").onclick = async () => {
    try { await api("POST", "/api/thermal-models/deactivate"); msg("tm-msg", "supervisor released: the hard trip alone bounds manual output");
      refreshRig(); refreshThermal(); } catch (e) { msg("tm-msg", e.message); }
  };
}

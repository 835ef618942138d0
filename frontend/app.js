// smasense dashboard: live strip charts over /ws/stream, rig controls, runs.
// Buffers are bounded, so the page stays smooth however long it stays open.
"use strict";

const MAX_POINTS = 16000;       // per series: 5 min at SUBSCRIBE_HZ (the server thins rows to it)
const DRAW_POINTS = 2000;       // per trace and redraw: longer windows are strided
const SUBSCRIBE_HZ = 50;
const REDRAW_MS = 150;

const CHARTS = {
  "chart-R": { title: "Resistance R (Ω)", series: ["R"] },
  "chart-T": { title: "Temperature T (°C)", series: ["T"] },
  "chart-theta": { title: "Bending angle θ (deg)", series: ["theta", "setpoint"] },
  "chart-F": { title: "Forces (N)", series: ["F_sma", "F_ext", "F_hat", "F_sma_hat"] },
  "chart-u": { title: "Command (V)", series: ["u_nom", "u", "V"] },
};
const COLORS = { R: "#7c3aed", T: "#dc2626", theta: "#2563eb", setpoint: "#94a3b8", F_sma: "#059669",
  F_ext: "#111827", F_hat: "#f59e0b", F_sma_hat: "#0ea5e9", u_nom: "#94a3b8", u: "#2563eb", V: "#16a34a" };

const state = {
  sessionId: null, runId: null, rateHz: null, windowS: 60, rig: null, dirty: false,
  t: [], series: {}, last: null, ws: null, retryMs: 500,
};
for (const c of Object.values(CHARTS)) for (const s of c.series) state.series[s] = [];
window.smasense = state;   // for users' scripts and the browser tests

const $ = (id) => document.getElementById(id);
// every server string placed into innerHTML goes through esc(): a run's reason or a file name is text, not markup
const ESCAPES = { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" };
const esc = (v) => String(v ?? "").replace(/[&<>"']/g, (c) => ESCAPES[c]);

function token() { return localStorage.getItem("smasense-token"); }
async function api(method, path, body) {
  const headers = { "Content-Type": "application/json" };
  if (token()) headers["Authorization"] = "Bearer " + token();
  let res = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  if (res.status === 401) {
    const t = prompt("This server needs its API token:");
    if (t) { localStorage.setItem("smasense-token", t); return api(method, path, body); }
  }
  const text = await res.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch (e) { data = { detail: text }; }
  if (!res.ok) throw new Error((data && data.detail && (typeof data.detail === "string" ? data.detail : JSON.stringify(data.detail))) || res.statusText);
  return data;
}

// --- charts -------------------------------------------------------------------------------
function initCharts() {
  for (const [id, c] of Object.entries(CHARTS)) {
    const traces = c.series.map((s) => ({ x: [], y: [], name: s, mode: "lines", type: "scatter",
      line: { width: 1.5, color: COLORS[s], dash: s === "setpoint" || s === "u_nom" ? "dot" : "solid" },
      connectgaps: false }));
    Plotly.newPlot(id, traces, {
      title: { text: c.title, font: { size: 13 }, x: 0.02 }, height: 240, margin: { l: 48, r: 10, t: 30, b: 28 },
      xaxis: { title: { text: "t (s)", standoff: 2 } }, showlegend: c.series.length > 1,
      legend: { orientation: "h", y: 1.15, x: 1, xanchor: "right", font: { size: 11 } },
      uirevision: "keep",
    }, { displaylogo: false, responsive: true });
  }
}

function clearBuffers() {
  state.t = [];
  for (const k of Object.keys(state.series)) state.series[k] = [];
  state.dirty = true;
}

function addRows(rows) {
  for (const row of rows) {
    if (state.t.length && row.t < state.t[state.t.length - 1]) {
      // time base changed (run start/end): keep the chart continuous by starting fresh
      clearBuffers();
    }
    state.t.push(row.t);
    for (const k of Object.keys(state.series)) state.series[k].push(row[k] ?? null);
    state.last = row;
  }
  const excess = state.t.length - MAX_POINTS;
  if (excess > 0) {
    state.t.splice(0, excess);
    for (const k of Object.keys(state.series)) state.series[k].splice(0, excess);
  }
  state.dirty = true;
}

function redraw() {
  if (!state.dirty || !state.t.length) return;
  state.dirty = false;
  const tEnd = state.t[state.t.length - 1];
  let i0 = 0;
  while (i0 < state.t.length && state.t[i0] < tEnd - state.windowS) i0++;
  const stride = Math.max(1, Math.ceil((state.t.length - i0) / DRAW_POINTS));
  const pick = (arr) => { const out = []; for (let i = i0; i < arr.length; i += stride) out.push(arr[i]); return out; };
  const x = pick(state.t);
  for (const [id, c] of Object.entries(CHARTS)) {
    const el = $(id);
    const ys = c.series.map((s) => pick(state.series[s]));
    Plotly.update(el, { x: c.series.map(() => x), y: ys }, { "xaxis.range": [Math.max(0, tEnd - state.windowS), tEnd] });
  }
  showReadout(state.last);
}

function fmt(v, d = 3) { return v === null || v === undefined ? "—" : Number(v).toFixed(d); }

function showReadout(s) {
  if (!s) return;
  const rows = [["t", fmt(s.t, 2), "s"], ["u", fmt(s.u, 3), "V"], ["i", fmt(s.i, 3), "A"], ["R", fmt(s.R, 4), "Ω"],
    ["T", fmt(s.T, 2), "°C"], ["θ", fmt(s.theta, 2), "deg"], ["F_sma", fmt(s.F_sma, 3), "N"], ["F_ext", fmt(s.F_ext, 3), "N"],
    ["F_hat", fmt(s.F_hat, 3), "N"]];
  $("readout").innerHTML = rows.map((r) => `<tr><td>${esc(r[0])}</td><td>${esc(r[1])}</td><td>${esc(r[2])}</td></tr>`).join("");
  const levels = ["none", "contact", "high"];
  const st = s.contact === null || s.contact === undefined ? "unknown" : levels[s.contact] || "unknown";
  const el = $("contact");
  if (el.dataset.contactState !== st) { el.dataset.contactState = st; el.textContent = st; }
  $("contact-detail").textContent = st === "unknown" ? "no estimator active" : `F_hat = ${fmt(s.F_hat, 3)} N`;
}

// --- stream -------------------------------------------------------------------------------
function setConnection(connected) {
  const el = $("connection");
  el.dataset.connectionState = connected ? "connected" : "disconnected";
  el.textContent = connected ? "connected" : "disconnected";
}

function connect() {
  const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws/stream" +
    (token() ? "?token=" + encodeURIComponent(token()) : "");
  const ws = new WebSocket(url);
  state.ws = ws;
  ws.onopen = () => { state.retryMs = 500; ws.send(JSON.stringify({ type: "subscribe", max_hz: SUBSCRIBE_HZ })); };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "hello") {
      if (state.sessionId !== msg.session_id) clearBuffers();
      state.sessionId = msg.session_id; state.rateHz = msg.rate_hz;
      setConnection(true);
      refreshRig(); refreshRuns(); refreshThermal(); refreshCampaigns(); refreshModels();
    } else if (msg.type === "samples") {
      addRows(msg.rows);
    } else if (msg.type === "event") {
      onEvent(msg);
    }
  };
  ws.onclose = () => {
    setConnection(false);
    state.ws = null;
    setTimeout(connect, state.retryMs);
    state.retryMs = Math.min(3000, state.retryMs * 2);
  };
  ws.onerror = () => ws.close();
}

function onEvent(msg) {
  if (msg.event === "run_started" || msg.event === "run_ended") { refreshRig(); refreshRuns(); }
  if (msg.event === "run_ended") { $("run-progress").classList.add("hidden"); $("run-progress").value = 0; $("run-progress-text").textContent = `run ${msg.run_id} ${msg.status}: ${msg.reason}`; }
  if (msg.event === "progress") showProgress(msg);
  if (msg.event && msg.event.startsWith("campaign")) refreshCampaigns(msg);
  if (msg.event === "fault") { $("fault").textContent = "Fault: " + msg.reason; $("fault").classList.remove("hidden"); }
  if (msg.event === "fault_cleared") $("fault").classList.add("hidden");
}

function showProgress(p) {
  const bar = $("run-progress");
  bar.classList.remove("hidden");
  bar.max = p.total_s; bar.value = Math.min(p.elapsed_s, p.total_s);
  const extra = p.setpoint !== undefined ? `, setpoint ${p.setpoint.toFixed(1)}°` : p.voltage !== undefined ? `, step ${p.step + 1}/${p.n_steps} at ${p.voltage} V` : "";
  $("run-progress-text").textContent = `${p.elapsed_s.toFixed(0)} / ${p.total_s.toFixed(0)} s${extra}`;
}

async function refreshCampaigns(msg) {
  try {
    const list = await api("GET", "/api/campaigns");
    const c = list[0];
    const active = c && (c.status === "running" || c.status === "waiting_operator");
    $("camp-stop").disabled = !active;
    $("camp-start").disabled = !!active;
    $("camp-confirm").classList.toggle("hidden", !(c && c.status === "waiting_operator"));
    $("camp-state").textContent = !c ? "" : `campaign ${c.id} ${c.status}: run ${Math.min(c.index + 1, c.n_runs)}/${c.n_runs}` +
      (c.current ? ` (plate ${c.current.plate_mm} mm, T_max ${c.current.T_max} °C)` : "") +
      (c.status === "waiting_operator" ? ` — move the plate to ${c.current.plate_mm} mm, then continue` : "") + (c.reason ? ` — ${c.reason}` : "");
    state.campaignId = c ? c.id : null;
  } catch (e) { /* ignore */ }
}

async function refreshThermal() {
  try {
    const models = await api("GET", "/api/thermal-models");
    $("tm-table").querySelector("tbody").innerHTML = models.map((m) => `<tr data-tm-id="${esc(m.id)}" class="${state.rig && state.rig.supervisor.active && state.rig.supervisor.active.thermal_model_id === m.id ? "active-model" : ""}"><td>${esc(m.id)}</td><td>${esc(m.input)}</td>
      <td>${m.a1.toFixed(6)}</td><td>${m.a2.toExponential(4)}</td><td>${m.a3.toExponential(4)}</td><td>${m.rate_hz.toFixed(1)} Hz</td>
      <td>${(m.tau_s || NaN).toFixed(1)}</td><td>${m.rmse_C.toFixed(3)}</td><td>${esc(m.run_ids.join(", "))}</td>
      <td><a href="#" data-show-tm="${esc(m.id)}">fit plot</a> · <a href="#" data-supervise-tm="${esc(m.id)}">supervise</a></td></tr>`).join("");
    for (const a of document.querySelectorAll("[data-show-tm]")) a.onclick = (ev) => { ev.preventDefault(); showThermal(a.dataset.showTm); };
    for (const a of document.querySelectorAll("[data-supervise-tm]")) a.onclick = async (ev) => {
      ev.preventDefault();
      try {
        const s = await api("POST", `/api/thermal-models/${a.dataset.superviseTm}/activate`,
          { T_max: Number($("tm-tmax").value), gamma: Number($("tm-gamma").value) });
        msg("tm-msg", `thermal model ${s.thermal_model_id} supervises the loop: T_max ${s.T_max} °C, γ ${s.gamma}`);
        refreshRig(); refreshThermal();
      } catch (e) { msg("tm-msg", e.message); }
    };
  } catch (e) { /* ignore */ }
}

async function showThermal(id) {
  const m = await api("GET", `/api/thermal-models/${id}`);
  const el = $("chart-thermal");
  el.classList.remove("hidden");
  const p = m.preview;
  Plotly.newPlot(el, [
    { x: p.k, y: p.T_next, name: "measured T[k+1]", mode: "lines", line: { color: "#dc2626", width: 1 } },
    { x: p.k, y: p.T_pred, name: "a1 T[k] + a2 u[k] + a3", mode: "lines", line: { color: "#2563eb", width: 1, dash: "dot" } },
  ], { title: { text: `Thermal model ${m.id}: one-step prediction (RMSE ${m.rmse_C.toFixed(3)} °C)`, font: { size: 13 } },
       height: 300, margin: { l: 48, r: 10, t: 30, b: 30 }, xaxis: { title: { text: "sample k" } }, yaxis: { title: { text: "T (°C)" } } },
     { displaylogo: false, responsive: true });
}

async function refreshModels() {
  try {
    const models = await api("GET", "/api/models");
    $("models-table").querySelector("tbody").innerHTML = models.map((m) => `<tr data-model-id="${esc(m.id)}" class="${m.active ? "active-model" : ""}">
      <td>${esc(m.id)}</td><td>${esc(m.kind)}</td><td>${esc(m.inputs.join(", "))}</td><td>${esc(m.degree)}</td><td>${esc(m.regimes.join("/"))}</td>
      <td>${(m.validation.mae ?? m.validation.mae_N).toFixed(4)}${m.validation.unit && m.validation.unit !== "N" ? " " + m.validation.unit : ""}</td><td>${m.validation.normalised_error === null ? "—" : (100 * m.validation.normalised_error).toFixed(1) + " %"}</td>
      <td>${m.training.n_samples}</td><td>${m.classifier ? m.classifier.thresholds_N.map((x) => x.toFixed(3)).join(", ") : "—"}</td>
      <td><button data-act="view">view</button><button data-act="activate">${m.active ? "active" : "activate"}</button>
      ${m.kind === "contact_force" ? '<button data-act="threshold">calibrate</button>' : ""}
      <a href="/api/models/${m.id}/download?format=json" download>json</a><a href="/api/models/${m.id}/download?format=c" download>C</a><a href="/api/models/${m.id}/download?format=py" download>py</a></td></tr>`).join("");
    for (const tr of document.querySelectorAll("#models-table tbody tr")) {
      const id = tr.dataset.modelId;
      for (const b of tr.querySelectorAll("button")) b.onclick = () => modelAction(id, b.dataset.act);
    }
  } catch (e) { /* ignore */ }
}

async function modelAction(id, act) {
  try {
    if (act === "activate") { await api("POST", `/api/models/${id}/activate`); msg("fit-msg", `model ${id} active: the live loop now fills its columns`); refreshModels(); }
    if (act === "threshold") { const r = await api("POST", `/api/models/${id}/threshold`, { objective: "f1" });
      msg("fit-msg", `model ${id}: thresholds ${r.classifier.thresholds_N.map((x) => x.toFixed(3)).join(", ")} N (F1 ${r.classifier.f1_optimal.f1.toFixed(3)})`);
      showCurve(r.curve, id); refreshModels(); }
    if (act === "view") showModel(id);
  } catch (e) { msg("fit-msg", e.message); }
}

const VIEW_LAYOUT = (title, extra) => Object.assign({ title: { text: title, font: { size: 13 } }, height: 340, margin: { l: 50, r: 10, t: 36, b: 40 } }, extra || {});

async function showModel(id) {
  const m = await api("GET", `/api/models/${id}`);
  const s = await api("GET", `/api/models/${id}/surface`);
  const el = $("chart-surface"); el.classList.remove("hidden");
  if (s.y) {
    Plotly.newPlot(el, [{ type: "surface", x: s.x, y: s.y, z: s.z, surfacecolor: s.regime, colorscale: [[0, "#2563eb"], [1, "#f97316"]],
      cmin: 0, cmax: Math.max(1, s.regimes.length - 1), showscale: false, name: "fit" }],
      VIEW_LAYOUT(`Model ${id}: ${m.target} over (${s.inputs[0]}, ${s.inputs[1]}); colour: regime (${s.regimes.join(", ")})`,
        { scene: { xaxis: { title: { text: s.inputs[0] } }, yaxis: { title: { text: s.inputs[1] } }, zaxis: { title: { text: m.target + " (N)" } } } }),
      { displaylogo: false, responsive: true });
  } else {
    Plotly.newPlot(el, [{ x: s.x, y: s.z, mode: "lines" }], VIEW_LAYOUT(`Model ${id} over ${s.inputs[0]}`), { displaylogo: false, responsive: true });
  }
  const p = (m.extra || {}).preview;
  if (p) {
    const el2 = $("chart-pred"); el2.classList.remove("hidden");
    const k = p.t.map((_, i) => i);
    Plotly.newPlot(el2, [{ x: k, y: p.measured, name: "measured", mode: "lines", line: { width: 1, color: "#111827" } },
      { x: k, y: p.predicted, name: "predicted (out of fold)", mode: "lines", line: { width: 1, color: "#f59e0b" } }],
      VIEW_LAYOUT(`Model ${id}: measured vs cross-validated prediction of ${m.target}`, { xaxis: { title: { text: "sample (time order, strided)" } } }),
      { displaylogo: false, responsive: true });
  }
  if ((m.extra || {}).threshold_curve) showCurve(m.extra.threshold_curve, id);
}

function showCurve(c, id) {
  const el = $("chart-prf"); el.classList.remove("hidden");
  Plotly.newPlot(el, ["precision", "recall", "f1"].map((k) => ({ x: c.threshold_N, y: c[k], name: k, mode: "lines" })),
    VIEW_LAYOUT(`Model ${id}: precision / recall / F1 over F_thresh`, { xaxis: { title: { text: "F_thresh (N)" } } }), { displaylogo: false, responsive: true });
}

async function showHysteresis() {
  const run = $("hy-run").value.trim(), model = $("hy-model").value.trim();
  try {
    const q = `x=T&y=${$("hy-y").value}` + (model ? `&model_id=${model}` : "");
    const h = await api("GET", `/api/runs/${run}/hysteresis?${q}`);
    const el = $("chart-hyst"); el.classList.remove("hidden");
    const pts = h.points, sel = (b) => pts.branch.map((v, i) => (v === b ? i : -1)).filter((i) => i >= 0);
    const traces = [[1, "heating", "#dc2626"], [-1, "cooling", "#2563eb"], [0, "neither", "#94a3b8"]].map(([b, name, color]) => {
      const idx = sel(b);
      return { x: idx.map((i) => pts.x[i]), y: idx.map((i) => pts.y[i]), name, mode: "markers", marker: { size: 3, color } };
    });
    if (h.model) traces.push({ x: pts.x, y: h.model.predicted, name: `model ${h.model.id} (${h.model.inputs.join(", ")})`, mode: "markers", marker: { size: 2, color: "#111827" } });
    const gap = h.gap.length ? ` — heating/cooling gap ${(h.gap.reduce((a, g) => a + g.gap, 0) / h.gap.length).toFixed(1)} °C` : "";
    const err = h.model ? `; model error heating ${h.model.mean_error_heating?.toFixed(2)}, cooling ${h.model.mean_error_cooling?.toFixed(2)}` : "";
    Plotly.newPlot(el, traces, VIEW_LAYOUT(`Run ${run}: ${h.y} against T${gap}${err}`, { xaxis: { title: { text: "T (°C)" } }, yaxis: { title: { text: h.y } } }),
      { displaylogo: false, responsive: true });
    msg("hy-msg", "");
  } catch (e) { msg("hy-msg", e.message); }
}

function showSweep(r) {
  const el = $("chart-sweep"); el.classList.remove("hidden");
  const x = r.sweep.map((row) => row.T_max);
  const shapes = r.limit_T_max === null ? [] : [{ type: "line", x0: r.limit_T_max, x1: r.limit_T_max, yref: "paper", y0: 0, y1: 1, line: { dash: "dot" } }];
  Plotly.newPlot(el, [{ x, y: r.sweep.map((row) => row.mae_T_theta_N), name: "{T, θ}", mode: "lines+markers" },
    { x, y: r.sweep.map((row) => row.mae_R_theta_N), name: "{R, θ}", mode: "lines+markers" }],
    VIEW_LAYOUT(`T_max sweep: limit ${r.limit_T_max === null ? "none" : r.limit_T_max + " °C"}`, { xaxis: { title: { text: "T_max (°C)" } }, yaxis: { title: { text: "CV MAE (N)" } }, shapes }),
    { displaylogo: false, responsive: true });
}

async function viewRun(id) {
  const [run, data] = await Promise.all([api("GET", `/api/runs/${id}`), api("GET", `/api/runs/${id}/samples?format=json`)]);
  const units = run.units || data.units || {};
  const el = $("chart-run"); el.classList.remove("hidden");
  const rows = data.rows, stride = Math.max(1, Math.floor(rows.length / 5000));
  const pick = rows.filter((_, i) => i % stride === 0), t = pick.map((r) => r.t);
  const present = ["T", "theta", "R", "u", "u_nom", "F_sma", "F_ext", "F_hat"].filter((c) => pick.some((r) => r[c] !== null));
  const traces = present.map((c, k) => ({ x: t, y: pick.map((r) => r[c]), name: `${c} (${units[c] || ""})`, mode: "lines",
    yaxis: k === 0 ? "y" : "y" + (k + 1), line: { width: 1 } }));
  const layout = VIEW_LAYOUT(`Run ${id} (${run.kind}${run.params.source ? ", " + run.params.source : ""}): ${rows.length} samples`,
    { height: 360, xaxis: { title: { text: "t (s)" }, domain: [0, 0.8] }, legend: { x: 1.02 } });
  present.forEach((c, k) => {
    const key = k === 0 ? "yaxis" : "yaxis" + (k + 1);
    layout[key] = Object.assign({ title: { text: `${c} (${units[c] || ""})`, font: { size: 10 } } },
      k === 0 ? {} : { overlaying: "y", side: "right", anchor: "free", position: 0.8 + 0.04 * (k - 1), showgrid: false });
  });
  Plotly.newPlot(el, traces, layout, { displaylogo: false, responsive: true });
  el.dataset.runId = id;
  el.dataset.units = JSON.stringify(units);
}

function parseList(text) { return text.split(/[ ,;]+/).filter((x) => x !== "").map(Number); }
function parseParams(id) { const t = $(id).value.trim(); return t ? JSON.parse(t) : {}; }

// --- rig, runs ----------------------------------------------------------------------------
async function refreshRig() {
  try {
    const rig = await api("GET", "/api/rig");
    state.rig = rig;
    $("rig-name").textContent = rig.rig.name;
    const speed = rig.sim && rig.sim.speed && rig.sim.speed !== 1 ? ` (sim ×${rig.sim.speed})` : "";
    $("loop-rate").textContent = rig.achieved_rate_hz ? `loop ${rig.achieved_rate_hz.toFixed(1)} ticks/s${speed}` : "";
    for (const id of ["voltage-input", "voltage-slider"]) {
      $(id).max = rig.rig.V_max_V;
      if (document.activeElement !== $(id) && !state.voltageEdited) $(id).value = rig.manual_V;
    }
    state.runId = rig.run ? rig.run.id : null;
    $("run-state").textContent = rig.run ? `run ${rig.run.id} (${rig.run.kind}) recording` : "no run";
    if (rig.run && rig.run.progress) showProgress(rig.run.progress);
    $("start-run").disabled = !!rig.run;
    $("stop-run").disabled = !rig.run;
    $("sim-card").classList.toggle("hidden", !rig.sim);
    if (rig.sim && document.activeElement !== $("plate-input")) $("plate-input").value = rig.sim.plate_mm ?? "";
    if (rig.sim && document.activeElement !== $("ambient-input")) $("ambient-input").value = rig.sim.T_amb_C;
    if (rig.fault) { $("fault").textContent = "Fault: " + rig.fault; $("fault").classList.remove("hidden"); }
    showSupervisor(rig.supervisor);
  } catch (e) { /* server away: the stream's reconnect handles it */ }
}

function showSupervisor(sup) {
  const el = $("supervisor");
  const s = sup && (sup.run || sup.active);
  const st = !s ? "off" : sup.limiting ? "limiting" : "armed";
  el.dataset.supervisorState = st;
  el.textContent = !s ? "supervisor: none (hard trip only)"
    : `supervisor: thermal model ${s.thermal_model_id ?? "(run's)"} (${s.input}), T_max ${s.T_max} °C, γ ${s.gamma}` +
      (sup.run ? " — the run's own" : "") + (sup.limiting ? " — LIMITING" : "");
  el.classList.toggle("limiting", !!sup && sup.limiting);
}

async function refreshRuns() {
  try {
    const runs = await api("GET", "/api/runs?limit=50");
    $("runs-table").querySelector("tbody").innerHTML = runs.map((r) => `<tr data-run-id="${esc(r.id)}">
      <td>${esc(r.id)}</td><td>${esc(r.kind)}</td><td>${esc(r.status)}</td><td>${esc((r.started_at || "").replace("T", " ").slice(0, 19))}</td>
      <td>${esc(r.n_samples)}</td><td>${esc(r.end_reason)}</td>
      <td><a href="#" data-view-run="${r.id}">view</a> · <a href="/api/runs/${r.id}/samples?format=csv" download>CSV</a> · <a href="/api/runs/${r.id}/samples?format=parquet" download>Parquet</a></td></tr>`).join("");
    for (const a of document.querySelectorAll("[data-view-run]")) a.onclick = (ev) => { ev.preventDefault(); viewRun(a.dataset.viewRun); };
  } catch (e) { /* ignore */ }
}

function msg(id, text) { $(id).textContent = text; }

function wire() {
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
  $("window-s").onchange = () => { state.windowS = parseFloat($("window-s").value); state.dirty = true; };
}

initCharts();
wire();
connect();
setInterval(redraw, REDRAW_MS);
setInterval(refreshRig, 3000);
setInterval(refreshRuns, 10000);

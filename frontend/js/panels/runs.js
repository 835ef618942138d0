// Runs: progress, the runs table, a recorded run's view.

import { api, authHeaders } from "../api.js";
import { $, esc, fmt, msg, VIEW_LAYOUT } from "../dom.js";
import { runSupervisor } from "../charts.js";
import { openReview, overlayChoices } from "../review.js";
import { state } from "../state.js";

export function showProgress(p, runId) {
  if (state.endedRuns.has(runId)) return;     // a late reply about a run that has ended must not bring it back
  state.progressRun = runId;
  const bar = $("run-progress");
  bar.classList.remove("hidden");
  bar.max = p.total_s; bar.value = Math.min(p.elapsed_s, p.total_s);
  const perLimb = p.setpoints ? Object.entries(p.setpoints).map(([l, v]) => `${l} ${v === null ? "—" : v.toFixed(1) + "°"}`).join(", ") : null;
  const extra = p.setpoint !== undefined ? `, setpoint ${p.setpoint.toFixed(1)}°` : perLimb ? `, setpoints ${perLimb}`
    : p.voltage !== undefined ? `, ${p.actuator ? p.actuator + " " : ""}step ${p.step + 1}/${p.n_steps} at ${p.voltage} V` : "";
  $("run-progress-text").textContent = `${p.elapsed_s.toFixed(0)} / ${p.total_s.toFixed(0)} s${extra}`;
}

/** A run has ended (told by the stream, or by the reply to a stop): its progress gives way to its outcome. */
export function showEnded(runId, status, reason) {
  state.endedRuns.add(runId);
  $("run-progress").classList.add("hidden"); $("run-progress").value = 0;
  $("run-progress-text").textContent = `run ${runId} ${status}: ${reason}`;
}

/** The run whose progress is shown has ended unseen (its event dropped for a slow page, or sent while the
 * stream reconnected): its record says how. */
export async function settleRun(runId) {
  try {
    const r = await api("GET", `/api/runs/${runId}`);
    if (r.status !== "running" && r.status !== "pending") showEnded(runId, r.status, r.end_reason);
  } catch (e) { /* gone: nothing to show */ }
}

/** The filters' query: kind, status and dates on the server; plate and T_max (in the params) here. */
function runQuery() {
  const q = new URLSearchParams({ limit: "500" });
  if ($("rf-kind").value) q.set("kind", $("rf-kind").value);
  if ($("rf-status").value) q.set("status", $("rf-status").value);
  if ($("rf-since").value) q.set("since", $("rf-since").value);
  if ($("rf-until").value) {             // "to" a day includes that day
    const d = new Date($("rf-until").value + "T00:00:00Z"); d.setUTCDate(d.getUTCDate() + 1);
    q.set("until", d.toISOString().slice(0, 19));
  }
  return q.toString();
}

function plateOf(r) { return r.params && r.params.plate_mm !== undefined ? r.params.plate_mm : null; }
function tmaxOf(r) {
  if (r.params && r.params.T_max !== undefined) return r.params.T_max;
  const sup = runSupervisor(r);
  return sup ? sup.T_max ?? null : null;
}

function near(value, wanted) { return wanted === "" || (value !== null && Math.abs(Number(value) - Number(wanted)) < 1e-6); }

export async function refreshRuns() {
  try {
    const runs = (await api("GET", `/api/runs?${runQuery()}`))
      .filter((r) => near(plateOf(r), $("rf-plate").value) && near(tmaxOf(r), $("rf-tmax").value));
    state.runs = runs;
    $("runs-table").querySelector("tbody").innerHTML = runs.map((r) => `<tr data-run-id="${esc(r.id)}" class="${state.pickedRuns.has(r.id) ? "picked" : ""}">
      <td><input type="checkbox" data-pick-run="${esc(r.id)}" ${state.pickedRuns.has(r.id) ? "checked" : ""} aria-label="tick run ${esc(r.id)}"></td>
      <td>${esc(r.id)}</td><td>${esc(r.kind)}</td><td>${esc(r.status)}</td><td>${esc((r.started_at || "").replace("T", " ").slice(0, 19))}</td>
      <td>${esc(plateOf(r) ?? "")}</td><td>${esc(tmaxOf(r) ?? "")}</td>
      <td>${esc(r.n_samples)}</td><td>${esc(r.end_reason)}</td>
      <td><a href="#" data-replay-run="${esc(r.id)}">replay</a> · <a href="#" data-view-run="${esc(r.id)}">overview</a></td>
      <td><a href="/api/runs/${esc(r.id)}/samples?format=csv" download>CSV</a> · <a href="/api/runs/${esc(r.id)}/samples?format=parquet" download>Parquet</a></td></tr>`).join("");
    for (const a of document.querySelectorAll("[data-view-run]")) a.onclick = (ev) => { ev.preventDefault(); viewRun(a.dataset.viewRun); };
    for (const a of document.querySelectorAll("[data-replay-run]")) a.onclick = (ev) => { ev.preventDefault(); openReview(Number(a.dataset.replayRun)); };
    for (const box of document.querySelectorAll("[data-pick-run]")) box.onchange = () => pickRun(Number(box.dataset.pickRun), box.checked);
    showPicked();
    overlayChoices(runs);
  } catch (e) { console.warn("refresh (runs):", e); }
}

export function pickRun(id, on) {
  if (on) state.pickedRuns.add(id); else state.pickedRuns.delete(id);
  const tr = document.querySelector(`#runs-table tr[data-run-id="${id}"]`);
  if (tr) tr.classList.toggle("picked", on);
  showPicked();
}

function showPicked() {
  const ids = [...state.pickedRuns];
  const el = $("runs-picked");
  el.dataset.picked = ids.join(",");
  el.textContent = ids.length ? `ticked: ${ids.join(", ")}` : "tick runs to fit, sweep or compare them";
}

/** The ticked runs, or an error saying to tick some. */
export function pickedRuns() {
  const ids = [...state.pickedRuns];
  if (!ids.length) throw new Error("tick one or more runs in the runs table first");
  return ids;
}

export function wireRunFilters() {
  for (const id of ["rf-kind", "rf-status", "rf-since", "rf-until", "rf-plate", "rf-tmax"]) $(id).onchange = refreshRuns;
  $("runs-clear").onclick = () => { state.pickedRuns.clear(); refreshRuns(); };
  $("runs-all").onchange = () => { for (const r of state.runs) pickRun(r.id, $("runs-all").checked); refreshRuns(); };
}

export async function viewRun(id) {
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

/** The markers and notes of the run on screen (the live run's, while one records). */
export async function loadAnnotations(runId) {
  state.annotations = [];
  state.annotationsRun = runId ?? null;
  if (runId !== null && runId !== undefined) {
    try { state.annotations = await api("GET", `/api/runs/${runId}/annotations`); } catch (e) { /* a run gone: none */ }
  }
  showAnnotations();
}

export function addAnnotation(a) {
  if (a.run_id !== state.annotationsRun) return;
  state.annotations.push(a);
  showAnnotations();
}

export function showAnnotations() {
  const rows = state.annotations.slice(-200);
  $("ann-table").querySelector("tbody").innerHTML = rows.map((a) => `<tr data-kind="${esc(a.kind)}"><td>${esc(fmt(a.t, 2))}` +
    `${a.t_end !== null && a.t_end !== undefined ? "–" + esc(fmt(a.t_end, 2)) : ""}</td><td>${esc(a.kind)}</td><td>${esc(a.text)}</td></tr>`).join("");
  state.dirty = true;
}

/** Import a recording; add a note to a run. */
export function wireRuns() {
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
}

// Estimators: the table and its actions, the model views, the hysteresis view, the T_max sweep.

import { api, followJob } from "../api.js";
import { $, esc, msg, PLOT_CONFIG, VIEW_LAYOUT } from "../dom.js";
import { submit } from "../forms.js";
import { pickedRuns } from "./runs.js";
import { state } from "../state.js";

/** What a cross-validated figure rests on: the folds whose test rows left their training range. */
export function extrapolationNote(ext, unit = "N") {
  if (!ext || !ext.folds || !ext.folds.length) return "";
  const folds = ext.per_fold.filter((f) => f.extrapolates).map((f) => {
    const by = Object.entries(f.outside).filter(([, n]) => n > 0).map(([k, n]) => `${k} ${n}`).join(", ");
    return `fold ${f.fold + 1}: ${f.n_outside} of ${f.n_test} rows outside the training range (${by})`;
  });
  const inside = ext.mae_inside === null ? "—" : `${ext.mae_inside.toPrecision(3)} ${unit}`;
  return `⚠ extrapolates — ${folds.join("; ")}. MAE without those rows: ${inside} (the headline is over every held-out row).`;
}

export async function refreshModels() {
  try {
    const models = await api("GET", "/api/models");
    $("models-table").querySelector("tbody").innerHTML = models.map((m) => `<tr data-model-id="${esc(m.id)}" class="${m.active ? "active-model" : ""}">
      <td>${esc(m.id)}</td><td>${esc(m.kind)}</td><td>${esc(m.family)}</td><td>${esc(m.inputs.join(", "))}</td><td>${esc(m.degree ?? "—")}</td><td>${esc(m.regimes.join("/") || "—")}</td>
      <td ${m.validation.extrapolation && m.validation.extrapolation.folds.length ? `data-extrapolates="${m.validation.extrapolation.folds.map((k) => k + 1).join(",")}" title="${esc(extrapolationNote(m.validation.extrapolation, m.validation.unit))}"` : ""}>${(m.validation.mae ?? m.validation.mae_N).toFixed(4)}${m.validation.unit && m.validation.unit !== "N" ? " " + m.validation.unit : ""}${m.validation.extrapolation && m.validation.extrapolation.folds.length ? " ⚠" : ""}</td><td>${m.validation.normalised_error === null ? "—" : (100 * m.validation.normalised_error).toFixed(1) + " %"}</td>
      <td>${m.training.n_samples}</td><td>${m.classifier ? m.classifier.thresholds_N.map((x) => x.toFixed(3)).join(", ") : "—"}</td>
      <td><input type="radio" name="pick-model" data-pick-model="${esc(m.id)}" ${state.pickedModel === m.id ? "checked" : ""} aria-label="pick model ${esc(m.id)}"></td>
      <td><button data-act="view">view</button><button class="control" data-act="activate">${m.active ? "active" : "activate"}</button>
      ${m.kind === "contact_force" ? '<button class="control" data-act="threshold">calibrate</button>' : ""}
      <a href="/api/models/${m.id}/download?format=json" download>json</a><a href="/api/models/${m.id}/download?format=c" download>C</a><a href="/api/models/${m.id}/download?format=py" download>py</a></td></tr>`).join("");
    for (const tr of document.querySelectorAll("#models-table tbody tr")) {
      const id = tr.dataset.modelId;
      for (const b of tr.querySelectorAll("button")) b.onclick = () => modelAction(id, b.dataset.act);
      tr.classList.toggle("picked-model", state.pickedModel === Number(id));
    }
    for (const r of document.querySelectorAll("[data-pick-model]")) r.onchange = () => { state.pickedModel = Number(r.dataset.pickModel); refreshModels(); };
  } catch (e) { console.warn("refresh (models):", e); }
}

export async function modelAction(id, act) {
  try {
    if (act === "activate") { await api("POST", `/api/models/${id}/activate`); msg("fit-msg", `model ${id} active: the live loop now fills its columns`); refreshModels(); }
    if (act === "threshold") {
      const r = await submit($("th-form"), (body) => api("POST", `/api/models/${id}/threshold`, body));
      if (!r) return;
      const ext = r.classifier.calibrated_on.extrapolation;
      const warn = ext && ext.folds.length ? ` ⚠ calibrated on out-of-fold predictions with ${ext.n_outside} rows outside their fold's training range (fold ${ext.folds.map((k) => k + 1).join(", ")})` : "";
      msg("fit-msg", `model ${id}: thresholds ${r.classifier.thresholds_N.map((x) => x.toFixed(3)).join(", ")} N (F1 ${r.classifier.f1_optimal.f1.toFixed(3)})${warn}`);
      showCurve(r.curve, id); refreshModels(); }
    if (act === "view") showModel(id);
  } catch (e) { msg("fit-msg", e.message); }
}

export async function showModel(id) {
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

export function showCurve(c, id) {
  const el = $("chart-prf"); el.classList.remove("hidden");
  Plotly.newPlot(el, ["precision", "recall", "f1"].map((k) => ({ x: c.threshold_N, y: c[k], name: k, mode: "lines" })),
    VIEW_LAYOUT(`Model ${id}: precision / recall / F1 over F_thresh`, { xaxis: { title: { text: "F_thresh (N)" } } }), { displaylogo: false, responsive: true });
}

export async function showHysteresis() {
  try {
    const run = pickedRuns()[0], model = state.pickedModel;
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

export function showSweep(r) {
  const el = $("chart-sweep"); el.classList.remove("hidden");
  const x = r.sweep.map((row) => row.T_max);
  const shapes = r.limit_T_max === null ? [] : [{ type: "line", x0: r.limit_T_max, x1: r.limit_T_max, yref: "paper", y0: 0, y1: 1, line: { dash: "dot" } }];
  // a level whose CV extrapolated (a fold's test rows outside its training range) is drawn as a cross
  const ext = (set) => r.sweep.map((row) => row[`extrapolation_${set}`]);
  const trace = (set, name) => ({ x, y: r.sweep.map((row) => row[`mae_${set}_N`]), name, mode: "lines+markers",
    marker: { symbol: ext(set).map((e) => (e && e.folds.length ? "x" : "circle")), size: ext(set).map((e) => (e && e.folds.length ? 10 : 6)) },
    text: ext(set).map((e) => (e && e.folds.length ? `extrapolates: ${e.n_outside} rows outside (folds ${e.folds.map((k) => k + 1).join(", ")}); MAE without ${e.mae_inside === null ? "—" : e.mae_inside.toPrecision(3)} N` : "")) });
  Plotly.newPlot(el, [trace("T_theta", "{T, θ}"), trace("R_theta", "{R, θ}")],
    VIEW_LAYOUT(`T_max sweep: limit ${r.limit_T_max === null ? "none" : r.limit_T_max + " °C"}`, { xaxis: { title: { text: "T_max (°C)" } }, yaxis: { title: { text: "CV MAE (N)" } }, shapes }),
    { displaylogo: false, responsive: true });
}

const FAMILY_COLORS = { poly: "#64748b", history: "#f59e0b", gbm: "#059669", mlp: "#7c3aed" };

/** Every family on the same rows and folds: errors per fold, and predictions over time on both branches. */
export function showFamilies(r) {
  const ok = r.families.filter((f) => f.mae !== undefined);
  const folds = $("chart-fam-folds"); folds.classList.remove("hidden");
  const nFolds = Math.max(0, ...ok.map((f) => f.per_fold.length));
  // a fold whose test rows left their training range is marked ⚠ on its axis label, and said in words below the
  // chart (a hatch pattern on its bars cost seconds of rendering in software rendering)
  const marked = (f) => new Set((f.extrapolation && f.extrapolation.folds) || []);
  const traces = ok.map((f) => ({ type: "bar", name: `${f.family} (${f.mae.toPrecision(3)})`,
    marker: { color: FAMILY_COLORS[f.family] },
    x: [...f.per_fold.map((_, k) => `fold ${k + 1}${marked(f).has(k) ? " ⚠" : ""}`), "heating", "cooling"], y: [...f.per_fold, f.mae_heating, f.mae_cooling] }));
  const note = $("fam-extrapolation");
  const notes = ok.map((f) => [f.family, extrapolationNote(f.extrapolation, r.unit)]).filter(([, t]) => t);
  const foldsMarked = [...new Set(ok.flatMap((f) => [...marked(f)]))].sort().map((k) => k + 1);
  note.dataset.extrapolatingFolds = foldsMarked.join(",");
  note.textContent = notes.map(([fam, t]) => `${fam}: ${t}`).join(" ");
  note.classList.toggle("hidden", !notes.length);
  const failed = r.families.filter((f) => f.error).map((f) => `${f.family}: ${f.error}`).join("; ");
  Plotly.newPlot(folds, traces, VIEW_LAYOUT(`${r.target} from ${r.inputs.join(", ")}: CV MAE (${r.unit}) per fold and branch — best ${r.best}` +
    (r.gain_over_poly ? `, ${r.gain_over_poly.toFixed(1)}× better than poly` : "") + (failed ? ` (${failed})` : ""),
    { barmode: "group", yaxis: { title: { text: `MAE (${r.unit})` } }, xaxis: { categoryorder: "array",
      categoryarray: [...Array(nFolds).keys()].map((k) => `fold ${k + 1}${foldsMarked.includes(k + 1) ? " ⚠" : ""}`).concat(["heating", "cooling"]) } }), PLOT_CONFIG);
  const p = r.preview;
  if (!p) return;
  const pred = $("chart-fam-pred"); pred.classList.remove("hidden");
  const k = p.t.map((_, i) => i);
  const branch = (b) => k.filter((i) => p.branch[i] === b);
  const lines = [[1, "measured, heating", "#dc2626"], [-1, "measured, cooling", "#2563eb"], [0, "measured, neither", "#94a3b8"]].map(([b, name, color]) => {
    const idx = branch(b);
    return { x: idx, y: idx.map((i) => p.measured[i]), name, mode: "markers", marker: { size: 3, color } };
  });
  for (const [family, y] of Object.entries(p.predicted)) {
    lines.push({ x: k, y, name: `${family} (out of fold)`, mode: "lines", line: { width: 1, color: FAMILY_COLORS[family] } });
  }
  Plotly.newPlot(pred, lines, VIEW_LAYOUT(`${r.target}: measured (by branch) and each family's out-of-fold prediction`,
    { xaxis: { title: { text: "sample (time order, strided)" } }, yaxis: { title: { text: `${r.target} (${r.unit})` } } }), PLOT_CONFIG);
}

/** Fit a model, compare the families, show the hysteresis, sweep the operating limit. */
export function wireModels() {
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
}

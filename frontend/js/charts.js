// The live strip charts: buffers of one point a pixel per series (min/max per two-pixel bucket), seeded
// from the server for the window's past, seq gaps drawn as gaps, pause, the T_max line and run markers.

import { api } from "./api.js";
import { $ } from "./dom.js";
import { splitColumn, state } from "./state.js";

// the charts and their series: the one-coil set, rebuilt from the stream's columns on a rig of several
export const CHARTS = {
  "chart-R": { title: "Resistance R (Ω)", series: ["R"] },
  "chart-T": { title: "Temperature (°C): thermocouple T, wire estimate T̂_wire, wire (simulator)", series: ["T", "T_wire_hat", "T_wire"] },
  "chart-theta": { title: "Bending angle θ (deg): camera, pose estimate θ̂, bend sensor", series: ["theta", "theta_hat", "bend", "setpoint"] },
  "chart-F": { title: "Forces (N)", series: ["F_sma", "F_ext", "F_hat", "F_sma_hat"] },
  "chart-u": { title: "Command (V)", series: ["u_nom", "u", "V"] },
};
export const COLORS = { R: "#7c3aed", T: "#dc2626", T_wire_hat: "#f59e0b", T_wire: "#111827", theta: "#2563eb", theta_hat: "#f59e0b", bend: "#059669", setpoint: "#94a3b8", F_sma: "#059669",
  F_ext: "#111827", F_hat: "#f59e0b", F_sma_hat: "#0ea5e9", u_nom: "#94a3b8", u: "#2563eb", V: "#16a34a" };
const ONE_COIL_CHARTS = JSON.parse(JSON.stringify(CHARTS));
for (const c of Object.values(CHARTS)) for (const s of c.series) state.series[s] = [];   // the one-coil series, until a hello

// a rig with several actuators or limbs: each chart shows its bases over every actuator or limb, one colour
// per owner and a dash per base, with fewer bases than the one-coil charts so four coils do not crowd them
const MULTI_BASES = { "chart-R": ["R"], "chart-T": ["T", "T_wire_hat"], "chart-theta": ["theta", "theta_hat", "setpoint"],
  "chart-F": ["F_ext", "F_hat"], "chart-u": ["u"] };
const OWNER_COLORS = ["#2563eb", "#dc2626", "#059669", "#d97706", "#7c3aed", "#0ea5e9", "#111827", "#db2777"];
export const DASH = { setpoint: "dot", u_nom: "dot", F_hat: "dash", theta_hat: "dash", bend: "dashdot", T_wire_hat: "dash", T_wire: "dot" };

/** Chart series from the stream's hello columns; true when they changed (the charts are then rebuilt). */
export function layoutCharts(columns) {
  const multi = columns.some((c) => c.includes("."));
  const owners = [];
  for (const c of columns) { const o = splitColumn(c)[1]; if (o !== null && !owners.includes(o)) owners.push(o); }
  const next = {};
  for (const [id, c] of Object.entries(ONE_COIL_CHARTS)) {
    const bases = multi ? MULTI_BASES[id] : c.series;
    next[id] = { title: c.title, series: columns.filter((col) => bases.includes(splitColumn(col)[0]) && col !== "t") };
    if (!multi) next[id].series = c.series;
  }
  const same = JSON.stringify(next) === JSON.stringify(CHARTS);
  if (same) return false;
  for (const id of Object.keys(CHARTS)) delete CHARTS[id];
  Object.assign(CHARTS, next);
  for (const col of columns) {
    const [base, owner] = splitColumn(col);
    if (owner !== null) COLORS[col] = OWNER_COLORS[owners.indexOf(owner) % OWNER_COLORS.length];
    else if (!(col in COLORS)) COLORS[col] = COLORS[base] || "#64748b";
  }
  state.series = {};
  for (const c of Object.values(CHARTS)) for (const s of c.series) state.series[s] = [];
  state.multi = multi;
  return true;
}

export function initCharts() {
  for (const [id, c] of Object.entries(CHARTS)) {
    if (!$(id)) {                               // each chart's place, made here once from CHARTS
      const div = document.createElement("div");
      div.className = "chart";
      div.id = id;
      document.querySelector("section.charts").append(div);
    }
    if ($(id).data) Plotly.purge(id);           // rebuilt for another rig's columns (the stream's hello)
    // SVG traces: decimated to at most one point a pixel, they draw fast; WebGL (scattergl) helped nothing at
    // that size and crawled on software GL (headless Chromium, remote desktops), so it is not used here.
    const traces = c.series.map((s) => ({ x: [], y: [], name: s, mode: "lines", type: "scatter",
      line: { width: 1.5, color: COLORS[s], dash: DASH[splitColumn(s)[0]] || "solid" },
      connectgaps: false }));
    // the same series of an overlaid recorded run (empty unless a review overlays one)
    const overlay = c.series.map((s) => ({ x: [], y: [], name: `${s} (overlay)`, mode: "lines", type: "scatter",
      line: { width: 1.2, color: COLORS[s], dash: "dash" }, opacity: 0.55, showlegend: false, connectgaps: false }));
    Plotly.newPlot(id, [...traces, ...overlay], {
      // the toolbar upright in a right margin of its own, so it never covers the end of a long title
      title: { text: c.title, font: { size: 13 }, x: 0.02 }, height: 240, margin: { l: 48, r: 40, t: 30, b: 28 },
      modebar: { orientation: "v" },
      xaxis: { title: { text: "t (s)", standoff: 2 } }, showlegend: c.series.length > 1,
      // under the time axis, so the title above the plot stays readable (the margin grows to fit it)
      legend: { orientation: "h", y: -0.3, yanchor: "top", x: 0, xanchor: "left", font: { size: 11 } },
      uirevision: "keep",
    }, { displaylogo: false, responsive: true });
  }
}

/**
 * The page's buffers hold one point a pixel for the window on screen, never more: each streamed
 * row is merged into its time bucket (two pixels of the window wide, aligned to multiples of that
 * width), keeping each series' minimum and maximum in the order they came, so peaks survive, and
 * buckets that leave the window are dropped. A new window is seeded from the server (the recording
 * run's samples, or the live session's recent samples), decimated there to the same budget.
 */
let open = null;        // the newest bucket, still filling: its extremes; its points are the buffers' last open.n
let seedToken = 0;

function plotPixels() { return Math.max(...Object.keys(CHARTS).map(plotWidth)); }

/** Min/max buckets for a plot ``px`` wide: two points each, so no more points than pixels. */
function bucketsFor(px) { return Math.max(1, Math.floor(px / 2)); }

/** The most points a window may hold or fetch: two per bucket of the widest plot (≤ its pixels). */
export function pointBudget() { return 2 * bucketsFor(plotPixels()); }

function bucketWidth() { return state.windowS / bucketsFor(plotPixels()); }

export function clearBuffers() {
  state.t = [];
  for (const k of Object.keys(state.series)) state.series[k] = [];
  open = null;
  state.dirty = true;
}

function pushPoint(t, get) {
  state.t.push(t);
  for (const k of Object.keys(state.series)) state.series[k].push(get(k));
}

function writeOpen() {
  const o = open;
  if (o.tFirst === o.tLast) { pushPoint(o.tFirst, (k) => o.lo[k]); o.n = 1; return; }
  pushPoint(o.tFirst, (k) => (o.tlo[k] <= o.thi[k] ? o.lo[k] : o.hi[k]));
  pushPoint(o.tLast, (k) => (o.tlo[k] <= o.thi[k] ? o.hi[k] : o.lo[k]));
  o.n = 2;
}

/** Merge one row into its bucket (a new bucket when its time has moved on). */
function mergeRow(row) {
  const b = Math.floor(row.t / bucketWidth());
  const names = Object.keys(state.series);
  if (open && open.b === b) {
    state.t.length -= open.n;
    for (const k of names) state.series[k].length -= open.n;
    for (const k of names) {
      const v = row[k] ?? null;
      if (v === null) continue;
      if (open.lo[k] === null || v < open.lo[k]) { open.lo[k] = v; open.tlo[k] = row.t; }
      if (open.hi[k] === null || v > open.hi[k]) { open.hi[k] = v; open.thi[k] = row.t; }
    }
    open.tLast = row.t;
  } else {
    open = { b, tFirst: row.t, tLast: row.t, n: 0, lo: {}, hi: {}, tlo: {}, thi: {} };
    for (const k of names) {
      const v = row[k] ?? null;
      open.lo[k] = open.hi[k] = v;
      open.tlo[k] = open.thi[k] = row.t;
    }
  }
  writeOpen();
}

function dropOld() {
  const tEnd = state.t[state.t.length - 1];
  let i = 0;
  while (i < state.t.length && state.t[i] < tEnd - state.windowS) i++;
  if (i > 0 && (open === null || i <= state.t.length - open.n)) {
    state.t.splice(0, i);
    for (const k of Object.keys(state.series)) state.series[k].splice(0, i);
  }
}

/** Append streamed rows; ``gap`` (a seq jump before them) breaks every line at the join. */
export function addRows(rows, gap = false, runId = null) {
  if (runId !== state.streamRun) {           // a run started or ended: another time base, another past
    state.streamRun = runId;
    clearBuffers();
    if (runId === null) state.needSeed = true;
  }
  for (const [i, row] of rows.entries()) {
    if (state.t.length && row.t < state.t[state.t.length - 1]) clearBuffers();   // a new time base
    if (i === 0 && gap && state.t.length) { open = null; pushPoint((state.t[state.t.length - 1] + row.t) / 2, () => null); }
    mergeRow(row);
    state.last = row;
  }
  if (state.t.length) dropOld();
  if (state.needSeed && state.t.length) { state.needSeed = false; seed().catch((e) => console.warn("seed:", e)); }
  if (!state.review) state.dirty = true;
}

/** Seed the window's past (seed() itself waits for the rows that say what "now" is). */
export function seedSoon() {
  seed().catch((e) => console.warn("seed:", e));
}

/** Fill the window's past from the server: what the buffers do not hold yet, at the same budget. */
export async function seed() {
  const token = ++seedToken;
  if (!state.t.length) { state.needSeed = true; return; }
  const tEnd = state.t[state.t.length - 1];
  const path = state.streamRun !== null && state.streamRun !== undefined
    ? `/api/runs/${state.streamRun}/samples?format=json&` : "/api/stream/history?";
  const res = await api("GET", `${path}t0=${Math.max(0, tEnd - state.windowS)}&t1=${tEnd}&max_points=${pointBudget()}`);
  if (token !== seedToken) return;                                   // a newer seed (or window) took over
  const first = state.t.length ? state.t[0] : Infinity;
  const past = res.rows.filter((r) => r.t < first);
  const live = { t: state.t, series: { ...state.series } };
  clearBuffers();
  for (const row of past) mergeRow(row);
  open = null;                                                      // the live points follow as they are
  live.t.forEach((t, i) => pushPoint(t, (k) => live.series[k][i]));
  if (state.t.length) dropOld();
  state.seeded = { rows: past.length, held_rows: res.held_rows ?? null };
  const heldS = res.held_rows ? res.held_rows / (state.rateHz || 20) : null;
  $("window-note").textContent = `${past.length} points of the past from the server` +
    (heldS !== null && heldS < state.windowS - 1 ? ` (the server holds ${(heldS / 60).toFixed(1)} min)` : "");
  state.dirty = true;
}

/** Min and max of each series per bucket, in time order: at most 2 points a bucket, peaks kept. */
export function minmaxBuckets(t, ys, i0, n_buckets) {
  const n = t.length - i0;
  if (n <= 2 * n_buckets) return { x: t.slice(i0), ys: ys.map((y) => y.slice(i0)) };
  const t0 = t[i0], span = (t[t.length - 1] - t0) || 1;
  const x = [], out = ys.map(() => []);
  let start = i0;
  while (start < t.length) {
    const b = Math.min(n_buckets - 1, Math.floor(((t[start] - t0) / span) * n_buckets));
    let end = start + 1;
    while (end < t.length && Math.min(n_buckets - 1, Math.floor(((t[end] - t0) / span) * n_buckets)) === b) end++;
    x.push(t[start], t[end - 1]);
    ys.forEach((y, j) => {
      let lo = null, hi = null, ilo = -1, ihi = -1;
      for (let i = start; i < end; i++) {
        const v = y[i];
        if (v === null || v === undefined) continue;
        if (lo === null || v < lo) { lo = v; ilo = i; }
        if (hi === null || v > hi) { hi = v; ihi = i; }
      }
      if (ilo <= ihi) out[j].push(lo, hi); else out[j].push(hi, lo);
    });
    start = end;
  }
  return { x, ys: out };
}

function plotWidth(id) { return Math.max(200, Math.round(($(id).clientWidth || 800) - 60)); }

const MARKER_COLORS = { fault: "#dc2626", note: "#7c3aed", contact: "#0ea5e9", supervisor: "#b45309", reflex: "#db2777" };

/** A run's supervisor as its record keeps it: per actuator (``{"actuators": {name: ...}}``; runs recorded
 * before one shape served every layout kept one coil's flat), the first actuator's for the T_max line. */
export function runSupervisor(run) {
  const tm = run && run.thermal_model;
  if (!tm) return null;
  return tm.actuators ? Object.values(tm.actuators)[0] || null : tm;
}

function shapes(id, x0, x1, markers) {
  const out = [];
  const sup = state.rig && state.rig.supervisor;
  const active = state.review ? runSupervisor(state.review.run) : sup && (sup.run || sup.active);
  if (id === "chart-T" && active && active.T_max !== undefined && active.T_max !== null) {
    out.push({ type: "line", xref: "paper", x0: 0, x1: 1, y0: active.T_max, y1: active.T_max,
      line: { color: !state.review && sup.limiting ? "#b45309" : "#dc2626", width: 1, dash: "dash" }, name: "T_max" });
  }
  for (const a of markers) {
    const end = a.t_end ?? a.t;
    if (end >= x0 && a.t <= x1) {
      const line = { color: MARKER_COLORS[a.kind] || "#94a3b8", width: 1, dash: "dot" };
      out.push(a.t_end !== null && a.t_end !== undefined
        ? { type: "rect", x0: a.t, x1: a.t_end, yref: "paper", y0: 0, y1: 1, line, fillcolor: line.color, opacity: 0.08 }
        : { type: "line", x0: a.t, x1: a.t, yref: "paper", y0: 0, y1: 1, line });
    }
  }
  return out;
}

/** What the charts show: a recorded run under review, or the live buffers. */
function source() {
  if (state.review) {
    const v = state.review.view;
    return v && { t: v.t, series: v.series, overlay: v.overlay, x0: v.x0, x1: v.x1, markers: state.review.annotations };
  }
  if (state.paused) return null;
  const t = state.t;
  if (!t.length) return null;
  const tEnd = t[t.length - 1];
  // the recording run's markers (outside a run the buffers are on the session's clock: none)
  return { t, series: state.series, overlay: null, x0: Math.max(0, tEnd - state.windowS), x1: tEnd,
    markers: state.streamRun !== null && state.streamRun !== undefined ? state.annotations : [] };
}

let drawing = false;
// The page draws at most every REDRAW_MS, and never spends more than about 1/DRAW_BUDGET of the time
// drawing: after a redraw whose charts took C ms of script, the next waits at least DRAW_BUDGET x C ms.
// On a slow machine (or a bench PC that also runs the server) the charts then update less often instead
// of taking a core: Chromium without a GPU spent 1.26 cores on one live page at 150 ms redraws.
const DRAW_BUDGET = 8;
let lastCost = 0, lastEnd = 0;

/**
 * Redraw every chart from the current source, one chart per task (each yields to the browser
 * before the next), so no single task holds the page for all five charts; each task's duration
 * is kept in state.frameMs (bench/dashboard_bench.py reads them).
 */
export function redraw() {
  if (!state.dirty || drawing) return;
  if (performance.now() - lastEnd < DRAW_BUDGET * lastCost) return;      // still inside the last draw's budget
  const src = source();
  if (!src) return;
  state.dirty = false;
  drawing = true;
  let i0 = 0;
  while (i0 < src.t.length && src.t[i0] < src.x0) i0++;
  const ids = Object.keys(CHARTS);
  let k = 0, cost = 0;
  state.drawn = 0;
  const step = () => {
    const started = performance.now();
    try {
      drawChart(ids[k], src, i0);
    } catch (e) {
      drawing = false;
      throw e;
    } finally {
      const ms = performance.now() - started;
      cost += ms;
      state.frameMs.push(ms);
      if (state.frameMs.length > 2000) state.frameMs.shift();
    }
    k += 1;
    if (k < ids.length) setTimeout(step, 0);
    else { drawing = false; lastCost = cost; lastEnd = performance.now(); }
  };
  step();
}

/** The y range of what is drawn (and of any horizontal line), padded: cheaper than Plotly's autorange. */
function yRange(ys, shapeList) {
  let lo = Infinity, hi = -Infinity;
  for (const y of ys) for (const v of y) if (v !== null && v !== undefined) { if (v < lo) lo = v; if (v > hi) hi = v; }
  for (const sh of shapeList) if (sh.xref === "paper" && sh.y0 === sh.y1) { lo = Math.min(lo, sh.y0); hi = Math.max(hi, sh.y0); }
  if (!Number.isFinite(lo)) return null;
  const pad = hi > lo ? 0.06 * (hi - lo) : Math.max(Math.abs(hi) * 0.05, 1e-3);
  return [lo - pad, hi + pad];
}

function drawChart(id, src, i0) {
  const c = CHARTS[id], nb = bucketsFor(plotWidth(id));
  const d = minmaxBuckets(src.t, c.series.map((s) => src.series[s]), i0, nb);
  const o = src.overlay ? minmaxBuckets(src.overlay.t, c.series.map((s) => src.overlay.series[s]), 0, nb) : null;
  state.drawn = Math.max(state.drawn, d.x.length + (o ? o.x.length : 0));
  const marks = shapes(id, src.x0, src.x1, src.markers);
  const yr = yRange(o ? [...d.ys, ...o.ys] : d.ys, marks);
  Plotly.update(id, { x: [...c.series.map(() => d.x), ...c.series.map(() => (o ? o.x : []))],
    y: [...d.ys, ...(o ? o.ys : c.series.map(() => []))] },
    Object.assign({ "xaxis.range": [src.x0, src.x1], shapes: marks }, yr ? { "yaxis.range": yr } : { "yaxis.autorange": true }));
}


// The live strip charts: ring buffers per series, min/max decimation to the pixels there are, seq
// gaps drawn as gaps, pause, long windows from the server's history, the T_max line and run markers.

import { api } from "./api.js";
import { $ } from "./dom.js";
import { CHARTS, COLORS, MAX_POINTS, state } from "./state.js";

export const LIVE_WINDOW_MAX_S = 300;   // longer windows are served by /api/stream/history, decimated there

export function initCharts() {
  for (const [id, c] of Object.entries(CHARTS)) {
    // SVG traces: decimated to at most two points a pixel, they draw fast; WebGL (scattergl) helped nothing at
    // that size and crawled on software GL (headless Chromium, remote desktops), so it is not used here.
    const traces = c.series.map((s) => ({ x: [], y: [], name: s, mode: "lines", type: "scatter",
      line: { width: 1.5, color: COLORS[s], dash: s === "setpoint" || s === "u_nom" ? "dot" : "solid" },
      connectgaps: false }));
    // the same series of an overlaid recorded run (empty unless a review overlays one)
    const overlay = c.series.map((s) => ({ x: [], y: [], name: `${s} (overlay)`, mode: "lines", type: "scatter",
      line: { width: 1.2, color: COLORS[s], dash: "dash" }, opacity: 0.55, showlegend: false, connectgaps: false }));
    Plotly.newPlot(id, [...traces, ...overlay], {
      title: { text: c.title, font: { size: 13 }, x: 0.02 }, height: 240, margin: { l: 48, r: 10, t: 30, b: 28 },
      xaxis: { title: { text: "t (s)", standoff: 2 } }, showlegend: c.series.length > 1,
      legend: { orientation: "h", y: 1.15, x: 1, xanchor: "right", font: { size: 11 } },
      uirevision: "keep",
    }, { displaylogo: false, responsive: true });
  }
}

export function clearBuffers() {
  state.t = [];
  for (const k of Object.keys(state.series)) state.series[k] = [];
  state.dirty = true;
}

function pushRow(row) {
  state.t.push(row.t);
  for (const k of Object.keys(state.series)) state.series[k].push(row[k] ?? null);
}

/** Append streamed rows; ``gap`` (a seq jump before them) breaks every line at the join. */
export function addRows(rows, gap = false) {
  for (const [i, row] of rows.entries()) {
    if (state.t.length && row.t < state.t[state.t.length - 1]) clearBuffers();   // a new time base (run start/end)
    if (i === 0 && gap && state.t.length) pushRow({ t: (state.t[state.t.length - 1] + row.t) / 2 });   // all null
    pushRow(row);
    state.last = row;
  }
  const excess = state.t.length - MAX_POINTS;
  if (excess > 0) {
    state.t.splice(0, excess);
    for (const k of Object.keys(state.series)) state.series[k].splice(0, excess);
  }
  if (!state.history && !state.review) state.dirty = true;   // those views change when their data is fetched
}

/** Min and max of each series per pixel-wide bucket, in time order: at most 2 points a pixel, peaks kept. */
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

const MARKER_COLORS = { fault: "#dc2626", note: "#7c3aed", contact: "#0ea5e9", supervisor: "#b45309" };

function shapes(id, x0, x1, markers) {
  const out = [];
  const sup = state.rig && state.rig.supervisor;
  const active = state.review ? state.review.run.thermal_model : sup && (sup.run || sup.active);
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

/** What the charts show: a recorded run under review, the server's history, or the live buffers. */
function source() {
  if (state.review) {
    const v = state.review.view;
    return v && { t: v.t, series: v.series, overlay: v.overlay, x0: v.x0, x1: v.x1, markers: state.review.annotations };
  }
  if (state.paused) return null;
  const h = state.history;
  const t = h ? h.t : state.t;
  if (!t.length) return null;
  const tEnd = t[t.length - 1];
  // the live run's markers; the history spans runs (each with its own time base), so it shows none
  return { t, series: h ? h.series : state.series, overlay: null, x0: Math.max(h ? t[0] : 0, tEnd - state.windowS), x1: tEnd,
    markers: h ? [] : state.annotations };
}

let drawing = false;

/**
 * Redraw every chart from the current source, one chart per task (each yields to the browser
 * before the next), so no single task holds the page for all five charts; each task's duration
 * is kept in state.frameMs (bench/dashboard_bench.py reads them).
 */
export function redraw() {
  if (!state.dirty || drawing) return;
  const src = source();
  if (!src) return;
  state.dirty = false;
  drawing = true;
  let i0 = 0;
  while (i0 < src.t.length && src.t[i0] < src.x0) i0++;
  const ids = Object.keys(CHARTS);
  let k = 0;
  state.drawn = 0;
  const step = () => {
    const started = performance.now();
    try {
      drawChart(ids[k], src, i0);
    } catch (e) {
      drawing = false;
      throw e;
    } finally {
      state.frameMs.push(performance.now() - started);
      if (state.frameMs.length > 2000) state.frameMs.shift();
    }
    k += 1;
    if (k < ids.length) setTimeout(step, 0); else drawing = false;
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
  const c = CHARTS[id], px = plotWidth(id);
  const d = minmaxBuckets(src.t, c.series.map((s) => src.series[s]), i0, px);
  const o = src.overlay ? minmaxBuckets(src.overlay.t, c.series.map((s) => src.overlay.series[s]), 0, px) : null;
  state.drawn = Math.max(state.drawn, d.x.length + (o ? o.x.length : 0));
  const marks = shapes(id, src.x0, src.x1, src.markers);
  const yr = yRange(o ? [...d.ys, ...o.ys] : d.ys, marks);
  Plotly.update(id, { x: [...c.series.map(() => d.x), ...c.series.map(() => (o ? o.x : []))],
    y: [...d.ys, ...(o ? o.ys : c.series.map(() => []))] },
    Object.assign({ "xaxis.range": [src.x0, src.x1], shapes: marks }, yr ? { "yaxis.range": yr } : { "yaxis.autorange": true }));
}

/** A window longer than the live buffer: the server's decimated history, refetched as time goes on. */
export async function refreshHistory() {
  if (state.windowS <= LIVE_WINDOW_MAX_S || state.paused) { state.history = null; return; }
  if (state.review) return;
  const px = Math.max(...Object.keys(CHARTS).map(plotWidth));
  const h = await api("GET", `/api/stream/history?max_points=${2 * px}` +
    (state.historyEnd ? `&t0=${state.historyEnd - state.windowS}` : ""));
  const series = {};
  for (const c of Object.values(CHARTS)) for (const s of c.series) series[s] = h.rows.map((r) => r[s]);
  const t = h.rows.map((r) => r.t);
  state.history = { t, series, held_rows: h.held_rows, capacity_rows: h.capacity_rows };
  state.historyEnd = t.length ? t[t.length - 1] : null;
  const held = h.held_rows / (state.rateHz || 20);
  $("window-note").textContent = `from the server's history: ${h.rows.length} points for ${h.held_rows} samples` +
    (held < state.windowS - 1 ? ` (it holds ${(held / 60).toFixed(1)} min)` : "");
  state.dirty = true;
}

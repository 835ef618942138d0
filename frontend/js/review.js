// A recorded run in the live charts: scrub it, replay it at a chosen speed, overlay a second run
// aligned at their starts or at an event, and read its parameters and provenance. The window is the
// page's window ending at the cursor; each view is fetched from /api/runs/{id}/samples decimated to
// the pixels there are, so a day-long run costs what a minute does.

import { api } from "./api.js";
import { CHARTS, clearBuffers, initCharts, layoutCharts, pointBudget, seedSoon } from "./charts.js";
import { $ } from "./dom.js";
import { REDRAW_MS, state } from "./state.js";

function chartSeries() { return [...new Set(Object.values(CHARTS).flatMap((c) => c.series))]; }

/** The charts in ``columns``' layout (a run recorded on another rig: the lab's two limbs on a one-coil
 * server), the command chart titled in the run's own unit (PWM duty, or volts). */
function chartsFor(columns, units) {
  if (columns && columns.length && layoutCharts(columns)) {
    initCharts();
    clearBuffers();                              // the live buffers (and their open bucket) were the other layout's
    if (!state.review) seedSoon();             // back live: the live buffers refilled from the server
  }
  const unit = (units || {})[Object.keys(units || {}).find((c) => c.split(".")[0] === "u") || "u"];
  const title = unit && unit !== "V" ? `Command (${unit})` : "Command (V)";
  if (CHARTS["chart-u"] && CHARTS["chart-u"].title !== title) {
    CHARTS["chart-u"].title = title;
    Plotly.relayout("chart-u", { "title.text": title });
  }
}

async function runSpan(runId) {
  const d = await api("GET", `/api/runs/${runId}/samples?format=json&max_points=2`);
  const t = d.rows.map((r) => r.t);
  return t.length ? [Math.min(...t), Math.max(...t)] : [0, 0];
}

/** A run as the review reads it, in one round of requests: its record, its annotations and its time span. */
async function loadRun(runId) {
  const [run, annotations, span] = await Promise.all([api("GET", `/api/runs/${runId}`),
    api("GET", `/api/runs/${runId}/annotations`), runSpan(runId)]);
  return { run, annotations, span };
}

/** Open ``runId`` in the charts (the live stream keeps arriving behind it). */
export async function openReview(runId) {
  const { run, annotations, span } = await loadRun(runId);
  state.review = { run, annotations, t0: span[0], t1: span[1], cursor: Math.min(span[1], span[0] + state.windowS),
    speed: Number($("review-speed").value), playing: false, overlay: null, view: null, inflight: false, stale: true };
  chartsFor(run.columns, run.units);            // a run replays in its own layout on any server
  const bar = $("review-bar");
  bar.classList.remove("hidden");
  bar.dataset.reviewRun = String(runId);
  $("review-title").textContent = `run ${runId} (${run.kind}, ${run.status}): ${(span[1] - span[0]).toFixed(1)} s`;
  const scrub = $("review-scrub");
  scrub.min = span[0]; scrub.max = span[1]; scrub.value = state.review.cursor;
  setPlaying(false);
  showInfo(run);
  overlayChoices(state.runs);
  if ($("review-overlay").value) await setOverlay($("review-overlay").value);
  await fetchView();
}

export function closeReview() {
  state.review = null;
  chartsFor(state.liveColumns, null);          // back to the live rig's charts
  $("review-bar").classList.add("hidden");
  $("review-bar").dataset.reviewRun = "";
  state.dirty = true;
}

function setPlaying(on) {
  const r = state.review;
  if (r) r.playing = on;
  $("review-play").dataset.playing = String(on);
  $("review-play").textContent = on ? "Pause replay" : "Play";
}

export function seek(t) {
  const r = state.review;
  if (!r) return;
  r.cursor = Math.min(r.t1, Math.max(r.t0, t));
  $("review-scrub").value = r.cursor;
  r.stale = true;
  fetchView();
}

function eventTime(annotations, kind) {
  const hit = annotations.find((a) => a.kind === kind &&
    !(kind === "contact" && /released|: none/.test(a.text)) && !(kind === "supervisor" && /released/.test(a.text)));
  return hit ? hit.t : null;
}

/** The overlay run, shifted so that its start (or its first event of the chosen kind) meets ours. */
async function setOverlay(id) {
  const r = state.review;
  if (!r) return;
  if (!id) { r.overlay = null; r.stale = true; return fetchView(); }
  const { run, annotations, span } = await loadRun(id);
  const align = $("review-align").value;
  let offset = span[0] - r.t0, note = "at their starts";
  if (align !== "start") {
    const a = eventTime(r.annotations, align), b = eventTime(annotations, align);
    if (a === null || b === null) note = `at their starts (no ${align} marker in run ${a === null ? r.run.id : id})`;
    else { offset = b - a; note = `at the first ${align} marker (${a.toFixed(2)} s and ${b.toFixed(2)} s)`; }
  }
  r.overlay = { run, offset, note };
  $("review-align").title = note;
  $("review-bar").dataset.overlayOffset = String(offset);
  r.stale = true;
  return fetchView();
}

function columns(rows, shift = 0) {
  const series = {};
  for (const s of chartSeries()) series[s] = rows.map((row) => row[s] ?? null);
  return { t: rows.map((row) => row.t - shift), series };
}

/** Fetch the window ending at the cursor (one request at a time; a newer cursor refetches after). */
export async function fetchView() {
  const r = state.review;
  if (!r || r.inflight || !r.stale) return;
  r.inflight = true; r.stale = false;
  const run = r.run.id, cursor = r.cursor, t0 = Math.max(r.t0, cursor - state.windowS), px = pointBudget();
  try {
    const q = (a, b) => `format=json&t0=${a}&t1=${b}&max_points=${px}`;
    const main = api("GET", `/api/runs/${run}/samples?${q(t0, cursor)}`);
    const over = r.overlay ? api("GET", `/api/runs/${r.overlay.run.id}/samples?${q(t0 + r.overlay.offset, cursor + r.overlay.offset)}`) : null;
    const [a, b] = await Promise.all([main, over]);
    if (state.review !== r) return;
    r.view = { ...columns(a.rows), overlay: b ? columns(b.rows, r.overlay.offset) : null, x0: t0, x1: cursor };
    $("review-time").textContent = `${cursor.toFixed(1)} / ${r.t1.toFixed(1)} s` +
      (r.overlay ? ` — dashed: run ${r.overlay.run.id}, aligned ${r.overlay.note}` : "");
    state.dirty = true;
  } catch (e) {
    $("review-time").textContent = `cannot load: ${e.message}`;
  } finally {
    r.inflight = false;
    if (r.stale) fetchView();
  }
}

/** The runs that can be overlaid: the listed ones, ticked ones first. */
export function overlayChoices(runs) {
  const sel = $("review-overlay"), keep = sel.value;
  const current = state.review ? state.review.run.id : null;
  const ticked = [...state.pickedRuns];
  const ids = [...ticked, ...runs.map((r) => r.id).filter((id) => !state.pickedRuns.has(id))].filter((id) => id !== current);
  const kinds = new Map(runs.map((r) => [r.id, r.kind]));
  sel.replaceChildren(new Option("none", ""), ...ids.map((id) => new Option(`run ${id}${kinds.has(id) ? " (" + kinds.get(id) + ")" : ""}`, String(id))));
  sel.value = ids.map(String).includes(keep) ? keep : "";
}

function showInfo(run) {
  const dl = $("review-dl");
  const rows = [["kind", run.kind], ["status", `${run.status}${run.end_reason ? ": " + run.end_reason : ""}`],
    ["created / started / ended", [run.created_at, run.started_at, run.ended_at].map((x) => x || "—").join("  /  ")],
    ["samples", String(run.n_samples)], ["parameters", run.params], ["thermal model", run.thermal_model],
    ["estimator", run.estimator], ["rig (provenance)", { rig_id: run.rig_id, ...run.rig }], ["units", run.units]];
  dl.replaceChildren(...rows.flatMap(([k, v]) => {
    const dt = document.createElement("dt"), dd = document.createElement("dd");
    dt.textContent = k;
    dd.textContent = v === null || v === undefined ? "none" : typeof v === "object" ? JSON.stringify(v, null, 1) : v;
    dd.dataset.info = k;
    return [dt, dd];
  }));
}

export function wireReview() {
  $("review-live").onclick = closeReview;
  $("review-play").onclick = () => {
    const r = state.review;
    if (!r) return;
    if (!r.playing && r.cursor >= r.t1) seek(r.t0 + Math.min(state.windowS, r.t1 - r.t0));
    setPlaying(!r.playing);
  };
  $("review-speed").onchange = () => { if (state.review) state.review.speed = Number($("review-speed").value); };
  $("review-scrub").oninput = () => { setPlaying(false); seek(Number($("review-scrub").value)); };
  $("review-overlay").onchange = () => setOverlay($("review-overlay").value);
  $("review-align").onchange = () => setOverlay($("review-overlay").value);
  let last = performance.now();
  setInterval(() => {
    const now = performance.now(), dt = (now - last) / 1000;
    last = now;
    const r = state.review;
    if (!r || !r.playing) return;
    seek(r.cursor + r.speed * dt);
    if (r.cursor >= r.t1) setPlaying(false);
  }, REDRAW_MS);
}

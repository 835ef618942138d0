// The page's one mutable state, shared by every module. It is also window.smasense: the documented
// hook that users' scripts and the browser tests read (t, series, last, windowS, paused, drops, ...).

export const SUBSCRIBE_HZ = 50;
export const REDRAW_MS = 150;
export const RETRY_MIN_MS = 500;       // the stream's first reconnection delay, doubled per failure
export const RETRY_MAX_MS = 3000;      // up to this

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

/** A column's base and owner: "T.limb0_fwd" -> ["T", "limb0_fwd"], "T" -> ["T", null]. */
export function splitColumn(name) {
  const i = name.indexOf(".");
  return i < 0 ? [name, null] : [name.slice(0, i), name.slice(i + 1)];
}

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

export const state = {
  sessionId: null, runId: null, rateHz: null, windowS: 60, rig: null, dirty: false,
  t: [], series: {}, last: null,         // t/series: one point a pixel for the window (charts.js)
  ws: null,
  retryMs: RETRY_MIN_MS,  // the delay before the next reconnection attempt
  reconnects: [],         // the delays (ms) of the attempts since the last connection, in order
  paused: false,          // the view is frozen; rows keep arriving into the buffers
  lastSeq: null, gaps: 0, dropped: 0,  // stream continuity: seq gaps seen, messages the server dropped for us
  streamRun: null,        // the run the stream's rows belong to (null: the session's own clock)
  seeded: null,           // {rows, held_rows}: the window's past as the server gave it
  needSeed: false,        // fetch the window's past once the next rows say what "now" is
  annotations: [],        // markers of the run on screen: [{t, kind, text}]
  readOnly: false,        // writes need a token this page does not have: no controls
  campaignId: null, voltageEdited: false,
  scenarioEdited: false,  // the plate or ambient typed and not yet set: refreshes leave them as typed
  endedRuns: new Set(),   // runs whose run_ended event came: late progress about them is ignored
  progressRun: null,      // the run whose progress the bar shows (settled from its record if its end went unseen)
  runs: [],               // the runs table as filtered
  pickedRuns: new Set(),  // run ids ticked in the runs table (fits, sweeps, hysteresis, overlay use them)
  pickedModel: null,      // the estimator picked in the models table
  frameMs: [],            // how long each of the last 2000 redraws took, ms
  review: null,           // a recorded run open in the charts: {run, duration, cursor, speed, playing, overlay, view}
  multi: false,           // the rig has several actuators or limbs (columns <column>.<name>, from the hello)
};
for (const c of Object.values(CHARTS)) for (const s of c.series) state.series[s] = [];
window.smasense = state;

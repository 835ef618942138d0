// The page's one mutable state, shared by every module. It is also window.smasense: the documented
// hook that users' scripts and the browser tests read (t, series, last, windowS, paused, drops, ...).

export const SUBSCRIBE_HZ = 50;
export const REDRAW_MS = 150;
export const RETRY_MIN_MS = 500;       // the stream's first reconnection delay, doubled per failure
export const RETRY_MAX_MS = 3000;      // up to this

export const CHARTS = {
  "chart-R": { title: "Resistance R (Ω)", series: ["R"] },
  "chart-T": { title: "Temperature T (°C)", series: ["T"] },
  "chart-theta": { title: "Bending angle θ (deg)", series: ["theta", "setpoint"] },
  "chart-F": { title: "Forces (N)", series: ["F_sma", "F_ext", "F_hat", "F_sma_hat"] },
  "chart-u": { title: "Command (V)", series: ["u_nom", "u", "V"] },
};
export const COLORS = { R: "#7c3aed", T: "#dc2626", theta: "#2563eb", setpoint: "#94a3b8", F_sma: "#059669",
  F_ext: "#111827", F_hat: "#f59e0b", F_sma_hat: "#0ea5e9", u_nom: "#94a3b8", u: "#2563eb", V: "#16a34a" };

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
  endedRuns: new Set(),   // runs whose run_ended event came: late progress about them is ignored
  runs: [],               // the runs table as filtered
  pickedRuns: new Set(),  // run ids ticked in the runs table (fits, sweeps, hysteresis, overlay use them)
  pickedModel: null,      // the estimator picked in the models table
  frameMs: [],            // how long each of the last 2000 redraws took, ms
  review: null,           // a recorded run open in the charts: {run, duration, cursor, speed, playing, overlay, view}
};
for (const c of Object.values(CHARTS)) for (const s of c.series) state.series[s] = [];
window.smasense = state;

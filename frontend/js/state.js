// The page's one mutable state, shared by every module. It is also window.smasense: the documented
// hook that users' scripts and the browser tests read (t, series, last, windowS, paused, drops, ...).

export const SUBSCRIBE_HZ = 50;
export const REDRAW_MS = 150;
export const RETRY_MIN_MS = 500;       // the stream's first reconnection delay, doubled per failure
export const RETRY_MAX_MS = 3000;      // up to this

/** A column's base and owner: "T.limb0_fwd" -> ["T", "limb0_fwd"], "T" -> ["T", null]. */
export function splitColumn(name) {
  const i = name.indexOf(".");
  return i < 0 ? [name, null] : [name.slice(0, i), name.slice(i + 1)];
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
window.smasense = state;

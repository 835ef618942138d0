// What the page does with the stream's events.

import { $ } from "./dom.js";
import { state } from "./state.js";
import { refreshCampaigns } from "./panels/campaigns.js";
import { refreshRig } from "./panels/rig.js";
import { addAnnotation, loadAnnotations, refreshRuns, showEnded, showProgress } from "./panels/runs.js";
import { refreshWorkflow } from "./panels/workflow.js";

let lastRigRefresh = 0;   // limiting can toggle every tick: refresh the rig's state at most once a second

export function onEvent(msg) {
  if (msg.event === "run_started") loadAnnotations(msg.run_id);
  if (msg.event === "annotation") addAnnotation(msg);
  if (msg.event === "supervisor" && Date.now() - lastRigRefresh > 1000) { lastRigRefresh = Date.now(); refreshRig(); }
  if (msg.event === "run_started" || msg.event === "run_ended") { refreshRig(); refreshRuns(); refreshWorkflow(); }
  if (msg.event === "run_ended") showEnded(msg.run_id, msg.status, msg.reason);
  if (msg.event === "progress") showProgress(msg, msg.run_id);
  if (msg.event && msg.event.startsWith("campaign")) { refreshCampaigns(msg); refreshWorkflow(); }
  if (msg.event === "fault") { $("fault").textContent = "Fault: " + msg.reason; $("fault").classList.remove("hidden"); }
  if (msg.event === "fault_cleared") $("fault").classList.add("hidden");
  if (msg.event === "dropped") { refreshRig(); refreshRuns(); }   // events may have been among the dropped
}

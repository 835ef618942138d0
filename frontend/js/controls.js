// The request forms, built from the OpenAPI document, and every control's handler, wired once at start-up:
// each panel wires its own (panels/*.js, wire...), this module the run's, the charts' and the token's.

import { api } from "./api.js";
import { $, msg } from "./dom.js";
import { bodySchema, buildForm, campaignParamsSchema, layoutOmits, runParamsSchema, submit } from "./forms.js";
import { fetchView, wireReview } from "./review.js";
import { state } from "./state.js";
import { wireCampaigns } from "./panels/campaigns.js";
import { wireModels } from "./panels/models.js";
import { refreshRig, wireRig } from "./panels/rig.js";
import { refreshRuns, showEnded, wireRunFilters, wireRuns } from "./panels/runs.js";
import { clearBuffers, seedSoon } from "./charts.js";
import { wireThermal } from "./panels/thermal.js";

// A form can be asked for again before the last request's schema arrives (the kind changed, the stream's
// hello told the layout): only the newest request builds it, and every caller's promise settles once the
// newest has built it, so a stale answer never replaces the form and nobody waits on the wrong build.
function newestBuilds(container, ask) {
  let asked = 0, built = Promise.resolve();
  return () => {
    const mine = ++asked, multi = state.multi;
    const [schema, opts] = ask(multi);
    built = schema.then((s) => {
      if (mine !== asked) return built;
      buildForm($(container), s, opts);
      $(container).dataset.severalActuators = String(multi);
    });
    return built;
  };
}

/** The run form for the chosen kind, from its params schema (one for every layout, less what this one ignores). */
export const runForm = newestBuilds("run-form", (multi) => [runParamsSchema($("run-kind").value),
  { prefix: "params", omit: layoutOmits(multi) }]);

/** The campaign's shared babbling parameters: the campaign sets T_max, the plate and its limb itself. */
export const campaignForm = newestBuilds("camp-params", (multi) => [campaignParamsSchema(),
  { prefix: "params", omit: ["T_max", "plate_mm", "limbs", ...layoutOmits(multi)] }]);

// body[data-forms="ready"] (what scripts and tests wait for) only while no form is being rebuilt
let formsBuilt = false, rebuilding = 0;

/** The run and campaign forms again, for the layout the stream's hello told. */
export function rebuildForLayout() {
  rebuilding++;
  document.body.dataset.forms = "building";
  return Promise.all([runForm(), campaignForm()]).finally(() => {
    if (--rebuilding === 0 && formsBuilt) document.body.dataset.forms = "ready";
  });
}

/** Every request form, from the OpenAPI document (run_ids come from the ticked runs, not a field). */
export async function buildForms() {
  await runForm();
  buildForm($("camp-grid"), await bodySchema("post", "/api/campaigns"), { omit: ["params"] });
  await campaignForm();
  buildForm($("tm-fit-form"), await bodySchema("post", "/api/thermal-models"), { omit: ["run_ids"] });
  buildForm($("tm-sup-form"), await bodySchema("post", "/api/thermal-models/{model_id}/activate"));
  buildForm($("fit-form"), await bodySchema("post", "/api/models"), { omit: ["run_ids"] });
  buildForm($("th-form"), await bodySchema("post", "/api/models/{model_id}/threshold"), { omit: ["run_ids"] });
  buildForm($("ol-form"), await bodySchema("post", "/api/analysis/operating-limit"), { omit: ["run_ids"] });
  formsBuilt = true;
  if (rebuilding === 0) document.body.dataset.forms = "ready";
}

/** Every control's handler: each panel's own (its module's wire), then the run's, the charts' and the token's. */
export function wire() {
  wireRunFilters();
  wireReview();
  wireRig();
  wireCampaigns();
  wireModels();
  wireThermal();
  wireRuns();
  $("run-kind").onchange = () => runForm().catch((e) => msg("run-msg", e.message));
  $("start-run").onclick = async () => {
    const r = await submit($("run-form"), (params) => api("POST", "/api/runs", { kind: $("run-kind").value, params }));
    if (r) {
      msg("run-msg", `run ${r.id} (${r.kind}) started${r.notice ? `: ${r.notice}` : ""}`);
      if (r.notice) msg("output-msg", r.notice);
      refreshRig();
    } else msg("run-msg", "");
  };
  $("stop-run").onclick = async () => {
    if (!state.runId) { msg("run-msg", "no run is recording"); return; }
    try { const r = await api("POST", `/api/runs/${state.runId}/stop`);
      const ended = r.status !== "running";
      msg("run-msg", `run ${r.id} ${ended ? r.status : "stopping"}, ${r.n_samples} samples`);
      // the stream says so too, unless it is reconnecting; a run still closing (its record is finished behind its
      // samples) is settled from its record by the rig's poll (panels/rig.js) once it has closed
      if (ended) showEnded(r.id, r.status, r.end_reason);
      refreshRig(); refreshRuns(); }
    catch (e) { msg("run-msg", e.message); }
  };
  $("window-s").onchange = () => {
    state.windowS = parseFloat($("window-s").value); state.dirty = true;
    $("window-note").textContent = "";
    clearBuffers();                           // another bucket width: the past is fetched again at it
    if (state.review) { state.review.stale = true; fetchView(); }
    seedSoon();
  };
  $("pause").onclick = () => {
    state.paused = !state.paused;
    $("pause").dataset.paused = String(state.paused);
    $("pause").textContent = state.paused ? "Resume" : "Pause";
    state.dirty = true;                     // rows kept arriving while paused: the resumed view has them all
  };
  $("unlock").onclick = () => {
    const t = prompt("The API token:");
    if (t) { localStorage.setItem("smasense-token", t); refreshRig(); }
  };
}

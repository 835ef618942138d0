// smasense dashboard: live strip charts over /ws/stream, rig controls, runs. ES modules, no build step:
// state.js (the one state, window.smasense), api.js, stream.js, charts.js, one module per panel.

import { initCharts, redraw } from "./charts.js";
import { buildForms, rebuildForLayout, wire } from "./controls.js";
import { onEvent } from "./events.js";
import { refreshCampaigns } from "./panels/campaigns.js";
import { refreshModels } from "./panels/models.js";
import { refreshRig, showReadout } from "./panels/rig.js";
import { loadAnnotations, refreshRuns } from "./panels/runs.js";
import { refreshThermal } from "./panels/thermal.js";
import { refreshWorkflow, wireWorkflow } from "./panels/workflow.js";
import { $ } from "./dom.js";
import { REDRAW_MS, state } from "./state.js";
import { connect } from "./stream.js";

initCharts();
wire();
wireWorkflow();
// the forms offer the layout's names as choices: built once the rig is known
refreshRig().finally(() => buildForms().catch((e) => console.error("forms:", e)));
connect({
  onHello: (hello) => {
    if ($("run-form").dataset.severalActuators !== String(state.multi) || $("camp-params").dataset.severalActuators !== String(state.multi))
      rebuildForLayout().catch((e) => console.error("forms:", e));
    refreshRig().then(() => loadAnnotations(hello.run_id)); refreshRuns(); refreshThermal(); refreshCampaigns(); refreshModels(); refreshWorkflow();
  },
  onSamples: () => {},
  onEvent,
});
setInterval(() => { redraw(); showReadout(state.last); }, REDRAW_MS);
setInterval(refreshRig, 3000);
setInterval(refreshRuns, 10000);
setInterval(refreshWorkflow, 4000);

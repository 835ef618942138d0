// Campaigns: the current one's state and its buttons.

import { api } from "../api.js";
import { $, msg } from "../dom.js";
import { submit } from "../forms.js";
import { state } from "../state.js";

export async function refreshCampaigns(msg) {
  try {
    const list = await api("GET", "/api/campaigns");
    const c = list[0];
    const active = c && (c.status === "running" || c.status === "waiting_operator");
    $("camp-stop").disabled = !active;
    $("camp-start").disabled = !!active;
    $("camp-confirm").classList.toggle("hidden", !(c && c.status === "waiting_operator"));
    $("camp-state").textContent = !c ? "" : `campaign ${c.id} ${c.status}: run ${Math.min(c.index + 1, c.n_runs)}/${c.n_runs}` +
      (c.current ? ` (plate ${c.current.plate_mm} mm, T_max ${c.current.T_max} °C)` : "") +
      (c.status === "waiting_operator" ? ` — move the plate to ${c.current.plate_mm} mm, then continue` : "") + (c.reason ? ` — ${c.reason}` : "");
    state.campaignId = c ? c.id : null;
  } catch (e) { console.warn("refresh (campaigns):", e); }
}

/** Start, stop and confirm a campaign. */
export function wireCampaigns() {
  $("camp-start").onclick = async () => {
    const c = await submit($("camp-form"), (body) => api("POST", "/api/campaigns", body));
    if (c) { $("camp-state").textContent = `campaign ${c.id} started: ${c.n_runs} runs`; refreshCampaigns(); }
  };
  $("camp-stop").onclick = async () => { if (state.campaignId) { await api("POST", `/api/campaigns/${state.campaignId}/stop`).catch((e) => msg("camp-state", e.message)); refreshCampaigns(); } };
  $("camp-confirm").onclick = async () => { if (state.campaignId) { await api("POST", `/api/campaigns/${state.campaignId}/confirm`); refreshCampaigns(); } };
}

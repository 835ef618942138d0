// The rig: live readout, output, supervisor line, status at a glance, read-only mode.

import { api, token } from "../api.js";
import { $, esc, fmt, msg } from "../dom.js";
import { splitColumn, state } from "../state.js";
import { settleRun, showProgress } from "./runs.js";

const READOUT_BASES = [["u", 3, "V"], ["i", 3, "A"], ["R", 4, "Ω"], ["T", 2, "°C"], ["T_wire_hat", 1, "°C"], ["T_wire", 1, "°C"], ["theta", 2, "deg"], ["theta_hat", 2, "deg"], ["bend", 2, "deg"],
  ["F_ext", 3, "N"], ["F_hat", 3, "N"]];

/** Several actuators or limbs: every named column of the readout's bases, and a contact level per limb. */
function showMultiReadout(s) {
  const cols = (state.rig && state.rig.columns) || Object.keys(s);
  const rows = [["t", fmt(s.t, 2), "s"]];
  for (const [base, d, unit] of READOUT_BASES) {
    for (const c of cols) if (splitColumn(c)[0] === base) rows.push([c, fmt(s[c], d), unit]);
  }
  $("readout").innerHTML = rows.map((r) => `<tr><td>${esc(r[0])}</td><td>${esc(r[1])}</td><td>${esc(r[2])}</td></tr>`).join("");
  const levels = (state.rig && state.rig.contact_levels) || [];
  const limbs = ((state.rig && state.rig.layout && state.rig.layout.limbs) || []).map((l) => l.name);
  const box = $("contact-limbs");
  box.classList.toggle("hidden", limbs.length === 0);
  const worst = { level: -1 };
  for (const limb of limbs) {
    const col = cols.find((c) => c === `contact.${limb}`) || (limbs.length === 1 ? "contact" : null);
    const v = col ? s[col] : null;
    const st = v === null || v === undefined ? "unknown" : levels[v] || "unknown";
    let el = box.querySelector(`[data-limb="${CSS.escape(limb)}"]`);
    if (!el) {
      el = document.createElement("div");
      el.className = "contact"; el.dataset.limb = limb; box.appendChild(el);
    }
    if (el.dataset.contactState !== st) { el.dataset.contactState = st; el.textContent = `${limb}: ${st}`; }
    if (v !== null && v !== undefined && v > worst.level) { worst.level = v; worst.st = st; }
  }
  const main = $("contact"), st = worst.level < 0 ? "unknown" : worst.st;
  if (main.dataset.contactState !== st) { main.dataset.contactState = st; main.textContent = st; }
  const why = limbs.map((l) => unknownWhy(l)).find((w) => w && w !== NO_ESTIMATOR);
  $("contact-detail").textContent = st === "unknown" ? why || "no estimator active on any limb" : "the most severe of the limbs";
}

const NO_ESTIMATOR = "no estimator active";

/** Why a limb's contact level is unknown: no contact model, or its inputs outside what it was trained on
 * (the server then gives no estimate rather than a guess). */
function unknownWhy(limb) {
  const limbs = (state.rig && state.rig.estimator && state.rig.estimator.limbs) || {};
  const est = limb ? limbs[limb] : Object.values(limbs)[0];
  if (!est || est.contact_force_model_id === null || est.contact_force_model_id === undefined) return NO_ESTIMATOR;
  const outside = est.outside_training || [];
  return outside.length ? `outside training: ${outside.join(", ")}` : "no threshold calibrated";
}

export function showReadout(s) {
  if (!s) return;
  if (state.multi) { showMultiReadout(s); return; }
  const rows = [["t", fmt(s.t, 2), "s"], ["u", fmt(s.u, 3), "V"], ["i", fmt(s.i, 3), "A"], ["R", fmt(s.R, 4), "Ω"],
    ["T", fmt(s.T, 2), "°C"], ["T̂ wire (observer)", fmt(s.T_wire_hat, 1), "°C"], ["T wire (simulator's truth)", fmt(s.T_wire, 1), "°C"],
    ["θ", fmt(s.theta, 2), "deg"], ["θ̂ (pose model)", fmt(s.theta_hat, 2), "deg"],
    ["bend sensor", fmt(s.bend, 2), "deg"], ["F_sma", fmt(s.F_sma, 3), "N"], ["F_ext", fmt(s.F_ext, 3), "N"],
    ["F_hat", fmt(s.F_hat, 3), "N"]];
  $("readout").innerHTML = rows.map((r) => `<tr><td>${esc(r[0])}</td><td>${esc(r[1])}</td><td>${esc(r[2])}</td></tr>`).join("");
  const levels = (state.rig && state.rig.contact_levels) || [];    // the server's names (columns.CONTACT_LEVELS)
  const st = s.contact === null || s.contact === undefined ? "unknown" : levels[s.contact] || "unknown";
  const el = $("contact");
  if (el.dataset.contactState !== st) { el.dataset.contactState = st; el.textContent = st; }
  $("contact-detail").textContent = st === "unknown" ? unknownWhy(null) : `F_hat = ${fmt(s.F_hat, 3)} N`;
}

// --- stream -------------------------------------------------------------------------------

let rigAsked = 0, rigDrawn = 0;    // replies can arrive out of order: one older than the one drawn is dropped

export async function refreshRig() {
  const asked = ++rigAsked;
  try {
    const rig = await api("GET", "/api/rig");
    if (asked < rigDrawn) return;              // a later question's answer is already on the page
    rigDrawn = asked;
    state.rig = rig;
    showStatus(rig);
    setReadOnly(rig.access.writes_need_token && !token());
    $("rig-name").textContent = rig.rig.name;
    const speed = rig.sim && rig.sim.speed && rig.sim.speed !== 1 ? ` (sim ×${rig.sim.speed})` : "";
    $("loop-rate").textContent = rig.achieved_rate_hz ? loopRate(rig) + speed : "";
    const multi = rig.layout.actuators.length > 1;
    $("one-output").classList.toggle("hidden", multi);
    $("actuators").classList.toggle("hidden", !multi);
    if (multi) showActuators(rig);
    else {
      // a board rig is commanded in its own unit, PWM duty (docs/firmware.md); a supply in volts
      const Vs = rig.rig.board ? rig.rig.supply_V : null;
      $("output-unit").textContent = Vs ? `Duty (0-${rig.rig.duty_cap})` : "Voltage (V)";
      const V = rig.manual_V[rig.layout.actuators[0].name] || 0;
      for (const id of ["voltage-input", "voltage-slider"]) {
        $(id).max = Vs ? rig.rig.duty_cap : rig.rig.V_max_V;
        $(id).step = Vs ? 0.005 : 0.05;
        if (document.activeElement !== $(id) && !state.voltageEdited) $(id).value = Vs ? ((V / Vs) ** 2).toFixed(3) : V;
      }
    }
    showSimLimbs(rig);
    state.runId = rig.run ? rig.run.id : null;
    const source = rig.run && rig.run.kind === "babbling" ? `, angle from ${ANGLE_SOURCES[rig.run.theta_source] || rig.run.theta_source}` : "";
    $("run-state").textContent = rig.run ? `run ${rig.run.id} (${rig.run.kind}) recording${source}` : "no run";
    $("run-state").dataset.thetaSource = rig.run ? rig.run.theta_source : "";
    showReflex(rig);
    if (rig.run && rig.run.progress) showProgress(rig.run.progress, rig.run.id);
    const shown = state.progressRun;
    if (shown !== null && !state.endedRuns.has(shown) && (!rig.run || rig.run.id !== shown)) settleRun(shown);
    $("start-run").disabled = !!rig.run;
    $("stop-run").disabled = !rig.run;
    $("sim-card").classList.toggle("hidden", !rig.sim);
    const typing = state.scenarioEdited;         // what the operator typed stays until it is set
    if (rig.sim && !typing && document.activeElement !== $("ambient-input")) $("ambient-input").value = rig.sim.T_amb_C;
    if (rig.fault) { $("fault").textContent = "Fault: " + rig.fault; $("fault").classList.remove("hidden"); }
    showSupervisor(rig.supervisor);
  } catch (e) { if (state.ws) console.warn("refreshRig:", e); }
}

const ANGLE_SOURCES = { camera: "the camera (θ)", bend: "the bend sensor", estimate: "the pose estimate θ̂ (no camera in the loop)" };

/** The armed reflexes: each limb's limit, whether it cuts now, its last firing. */
export function showReflex(rig) {
  const r = rig.reflex || { armed: {}, limbs: [] };
  const armed = Object.entries(r.armed);
  const el = $("reflex-state");
  el.dataset.reflexState = !armed.length ? "off" : armed.some(([, a]) => a.cut) ? "cut" : "armed";
  el.textContent = !armed.length ? "reflex: off" : armed.map(([limb, a]) => {
    const last = a.firings.length ? a.firings[a.firings.length - 1] : null;
    return `${r.limbs.length > 1 ? limb + ": " : ""}limit ${a.limit_N} N${a.confirm_s ? ` for ${a.confirm_s} s` : ""} — ${a.cut ? "CUT (heating at the floor)" : "armed"}` +
      `, ${a.firings.length} firing${a.firings.length === 1 ? "" : "s"}` +
      (last && last.detection_latency_s !== null ? `, last detected ${last.detection_latency_s.toFixed(2)} s after onset` : "");
  }).join("; ");
  el.classList.toggle("limiting", el.dataset.reflexState === "cut");
  const row = $("reflex-limb-row"), sel = $("reflex-limb");
  row.classList.toggle("hidden", r.limbs.length < 2);
  if (sel.options.length !== r.limbs.length) {
    sel.innerHTML = "";
    for (const limb of r.limbs) { const o = document.createElement("option"); o.value = o.textContent = limb; sel.appendChild(o); }
  }
  // retraction: only where the chosen limb has a coil on each side
  const limb = r.limbs.length > 1 ? sel.value : r.limbs[0];
  const sides = new Set(((rig.layout && rig.layout.actuators) || []).filter((a) => a.limb === limb).map((a) => a.side));
  $("reflex-retract-row").classList.toggle("hidden", !(sides.has(1) && sides.has(-1)));
  // the newest firing of any limb, with its cause and what followed
  const firings = armed.flatMap(([name, a]) => a.firings.map((f) => [name, a, f])).sort((x, y) => x[2].t_s - y[2].t_s);
  const newest = firings.length ? firings[firings.length - 1] : null;
  $("reflex-last").textContent = !newest ? "" : (([name, a, f]) =>
    `last firing${r.limbs.length > 1 ? " on " + name : ""} at t ${f.t_s.toFixed(1)} s: F̂ ${f.F_hat_N.toFixed(3)} N over ` +
    `the ${a.limit_N} N limit with contact indicated` +
    (f.fall_50_s !== null ? `; measured force to 50 % in ${f.fall_50_s.toFixed(2)} s` : "") +
    (f.retracted_with && f.retracted_with.length ? `; pulled back with ${f.retracted_with.join(", ")} for ` +
      `${(f.retract_s || 0).toFixed(2)} s (its thermocouple's peak ` +
      `${f.retract_peak_T_C === null ? "n/a" : f.retract_peak_T_C.toFixed(1) + " °C"})` : ""))(newest);
}

/** Which temperature a supervisor's law bounds, as the page says it. */
export function guardText(s) {
  return s.guard === "wire" ? "guarding the wire (estimate)" : "guarding the thermocouple" +
    (s.structure === "two_node" ? ", wire estimated" : "");
}

export function showSupervisor(sup) {
  const el = $("supervisor");
  const s = sup && (sup.run || sup.active);
  const st = !s ? "off" : sup.limiting ? "limiting" : "armed";
  el.dataset.supervisorState = st;
  el.textContent = !s ? "supervisor: none (hard trip only)"
    : `supervisor: thermal model ${s.thermal_model_id ?? "(run's)"} (${s.input}), ${guardText(s)}, T_max ${s.T_max} °C, γ ${s.gamma}` +
      (sup.run ? " — the run's own" : "") + (sup.limiting ? " — LIMITING" : "");
  el.classList.toggle("limiting", !!sup && sup.limiting);
}

let dbShown = false;

/** The loop's rate in one form everywhere: ticks a second of wall time against the rate it is set to. */
export function loopRate(rig) {
  return `loop ${rig.achieved_rate_hz.toFixed(1)} ticks/s (set ${rig.rate_hz} Hz)`;
}

/** One limb's estimator as a reader says it: its models and family, thresholds in N, and a warning while the
 * contact model's inputs are outside what it was trained on. */
export function estimatorText(est) {
  const fam = est.families || {};
  const models = [["contact_force", "contact model"], ["no_contact", "no-contact model"], ["pose", "pose model"]]
    .filter(([kind]) => est[`${kind}_model_id`] !== null && est[`${kind}_model_id`] !== undefined)
    .map(([kind, label]) => `${label} ${est[`${kind}_model_id`]}${fam[kind] ? ` (${fam[kind]})` : ""}`);
  const th = est.thresholds_N;
  const thresholds = th && th.length ? `, contact above ${th.map((v) => v.toFixed(3)).join(" / ")} N` : "";
  const outside = est.outside_training && est.outside_training.length
    ? `, ⚠ ${est.outside_training.join(", ")} outside what the contact model was trained on` : "";
  return models.join(", ") + thresholds + outside;
}

/** A board rig (docs/firmware.md) as a reader says it: its firmware, each channel's duty, its trips and the
 * lines lost or garbled on the way. */
export function boardText(rig) {
  const b = rig.rig.board, st = rig.board || {};
  const duty = Object.entries(st.duty || {}).map(([a, d]) => `${a} ${d === null ? "–" : d.toFixed(3)}`).join(", ");
  const trips = Object.entries(st.trips || {});
  return `, board ${b.board} (firmware ${b.version}, PWM ${b.pwm_hz} Hz), duty ${duty || "–"}` +
    (trips.length ? `, TRIPPED ${trips.map(([c, why]) => `channel ${c} ${why.replace(/_/g, " ")}`).join("; ")}` : "") +
    `, lines lost ${st.lost ?? 0}, garbled ${st.garbled ?? 0} here / ${st.board_garbled ?? 0} at the board`;
}

/** Status at a glance: which rig, the supervisor's model, the estimator, stream continuity, the database. */
export function showStatus(rig) {
  const kind = rig.rig.kind === "sim" ? "simulated" : rig.sim ? "emulated" : "hardware";
  const el = $("st-rig");
  el.dataset.rigKind = kind;
  const channels = Object.entries(rig.rig.channels || {});
  const supply = channels.length === 1 ? `, supply channel ${channels[0][1]}`
    : channels.length ? `, supply channels ${channels.map(([a, ch]) => `${a} ${ch}`).join(", ")}` : "";
  // the supply's own protection as read back at connect (and after a trip): docs/hardware.md
  const prot = Object.entries(rig.rig.protection || {});
  const guard = prot.length ? ", supply protection " + prot.map(([a, p]) => (prot.length > 1 ? `${a} ` : "") +
    (p.ovp_tripped || p.ocp_tripped ? `TRIPPED (${p.ovp_tripped ? "over-voltage" : "over-current"})`
      : `OVP ${p.ovp_V} V, OCP ${p.ocp_A === null ? "at the current limit" : `${p.ocp_A} A`}`)).join("; ") : "";
  el.textContent = `rig: ${kind}` + (rig.rig.board ? boardText(rig) : rig.rig.kind === "hardware" ? supply + guard : "") +
    (rig.achieved_rate_hz ? `, ${loopRate(rig)}` : "");
  const sup = rig.supervisor.run || rig.supervisor.active;
  $("st-thermal").textContent = sup ? `thermal model ${sup.thermal_model_id ?? "(run's)"} (${sup.input}), T_max ${sup.T_max} °C` +
    (rig.supervisor.limiting ? ", limiting" : "") : "no thermal model active";
  const limbs = Object.entries((rig.estimator || {}).limbs || {});
  const parts = limbs.map(([limb, est]) => (limbs.length > 1 ? `${limb}: ` : "") + estimatorText(est));
  $("st-estimator").textContent = parts.length ? `estimator: ${parts.join("; ")}` : "no estimator active";
  const st = $("st-stream");
  st.dataset.gaps = state.gaps; st.dataset.dropped = state.dropped;
  st.textContent = `stream: ${state.gaps} gaps, ${state.dropped} messages dropped` + (state.paused ? " (view paused)" : "");
  if (!dbShown) {
    dbShown = true;
    api("GET", "/api/health").then((h) => { $("st-db").textContent = `database: ${h.db}`; }).catch(() => { dbShown = false; });
  }
}

/** Without the token a guarded server asks for, the page shows no controls and keeps streaming. */
export function setReadOnly(readOnly) {
  state.readOnly = readOnly;
  document.body.classList.toggle("read-only", readOnly);
  $("unlock").classList.toggle("hidden", !readOnly);
}

/** One row per actuator: its temperature, resistance, supervisor, and a voltage of its own. */
function showActuators(rig) {
  const body = $("actuators").querySelector("tbody");
  for (const a of rig.actuators) {
    let tr = body.querySelector(`tr[data-actuator="${CSS.escape(a.name)}"]`);
    if (!tr) {
      tr = document.createElement("tr");
      tr.dataset.actuator = a.name;
      // four columns that fit the side column: the supervisor under the name, the voltage beside its Apply
      tr.innerHTML = `<td>${esc(a.name)} <span class="muted">(${esc(a.limb)}, ${a.side > 0 ? "+" : "−"})</span>` +
        `<div class="act-sup" data-supervisor-state="off"></div></td>` +
        `<td class="act-T"></td><td class="act-R"></td>` +
        `<td class="act-out"><input class="act-V control" type="number" min="0" step="0.05" value="0" aria-label="voltage of ${esc(a.name)}">` +
        `<button class="act-apply control">Apply</button></td>`;
      tr.querySelector(".act-apply").onclick = async () => {
        const v = parseFloat(tr.querySelector(".act-V").value);
        try {
          const r = await api("POST", "/api/rig/output", { voltage: { [a.name]: v } });
          msg("output-msg", `${a.name}: commanded ${r.voltage[a.name]} V`);
        } catch (e) { msg("output-msg", e.message); }
        tr.dataset.edited = "";
      };
      tr.querySelector(".act-V").oninput = () => { tr.dataset.edited = "1"; };
      body.appendChild(tr);
    }
    tr.querySelector(".act-T").textContent = fmt(a.T, 1);
    tr.querySelector(".act-R").textContent = fmt(a.R, 4);
    const sup = a.supervisor.run || a.supervisor.active;
    const cell = tr.querySelector(".act-sup");
    cell.dataset.supervisorState = !sup ? "off" : a.supervisor.limiting ? "limiting" : "armed";
    cell.dataset.guard = sup ? sup.guard || "thermocouple" : "";
    cell.textContent = !sup ? "none" : `T_max ${sup.T_max} °C on the ${sup.guard === "wire" ? "wire" : "thermocouple"}, γ ${sup.gamma}` +
      (a.supervisor.run ? " (run's)" : "") +
      (a.supervisor.limiting ? ", LIMITING" : "");
    const input = tr.querySelector(".act-V");
    input.max = rig.rig.V_max_V;
    if (document.activeElement !== input && !tr.dataset.edited) input.value = a.manual_V;
  }
}

/** The simulator's scenario names the limb (and side) on a rig with several limbs. */
function showSimLimbs(rig) {
  const limbs = (rig.layout && rig.layout.limbs) || [];
  const several = !!rig.sim && limbs.length > 1;
  $("sim-limb-row").classList.toggle("hidden", !rig.sim);       // the side is a choice on every limb
  const sel = $("sim-limb");
  if (sel.options.length !== limbs.length) {
    sel.innerHTML = limbs.map((l) => `<option value="${esc(l.name)}">${esc(l.name)}</option>`).join("");
  }
  sel.disabled = !several;
  if (rig.sim && !state.scenarioEdited && document.activeElement !== $("plate-input")) {
    const plate = rig.sim.plates[sel.value];
    $("plate-input").value = plate ? plate.plate_mm : "";
  }
}

/** The limb (and side) a scenario change names: every simulated rig takes them (its only limb by name too). */
function simWhere(withSide) {
  const r = state.rig;
  if (!r || !r.sim) return {};
  const out = { limb: $("sim-limb").value };
  if (withSide) out.side = parseInt($("sim-side").value, 10);
  return out;
}

/** The output, the emergency stop, the reflex and the simulator's scenario and push. */
export function wireRig() {
  $("voltage-slider").oninput = () => { state.voltageEdited = true; $("voltage-input").value = $("voltage-slider").value; };
  $("voltage-input").oninput = () => { state.voltageEdited = true; $("voltage-slider").value = $("voltage-input").value; };
  $("reflex-arm").onclick = async () => {
    const body = { limit_N: Number($("reflex-limit").value), confirm_s: Number($("reflex-confirm").value || 0) };
    if (!$("reflex-limb-row").classList.contains("hidden")) body.limb = $("reflex-limb").value;
    if (!$("reflex-retract-row").classList.contains("hidden") && $("reflex-retract").checked) {
      body.retract = true;
      body.retract_s = Number($("reflex-retract-s").value);
    }
    try {
      const r = await api("POST", "/api/reflex", body);
      msg("reflex-msg", r.warning ? `armed — ${r.warning}` : `armed at ${body.limit_N} N`);
      refreshRig();
    } catch (e) { msg("reflex-msg", e.message); }
  };
  $("reflex-release").onclick = async () => {
    try { await api("DELETE", "/api/reflex"); msg("reflex-msg", "released"); refreshRig(); }
    catch (e) { msg("reflex-msg", e.message); }
  };
  $("apply-voltage").onclick = async () => {
    const value = parseFloat($("voltage-input").value);
    const board = state.rig && state.rig.rig.board;
    try {
      const r = await api("POST", "/api/rig/output", board ? { duty: value } : { voltage: value });
      state.voltageEdited = false;
      const name = Object.keys(r.voltage)[0];
      msg("output-msg", board ? `commanded duty ${r.duty[name]} (${r.voltage[name].toFixed(3)} V of the same power)`
        : `commanded ${r.voltage[name] ?? r.voltage} V`);
    } catch (e) { msg("output-msg", e.message); }
  };
  $("estop").onclick = async () => {
    try { await api("POST", "/api/rig/stop"); $("voltage-input").value = 0; $("voltage-slider").value = 0;
      msg("output-msg", "emergency stop: output at the floor"); refreshRig(); } catch (e) { msg("output-msg", e.message); }
  };
  for (const id of ["plate-input", "ambient-input"]) $(id).addEventListener("input", () => { state.scenarioEdited = true; });
  $("set-plate").onclick = async () => {
    const v = $("plate-input").value, amb = $("ambient-input").value;
    const body = { plate_mm: v === "" ? null : parseFloat(v), noise: $("noise-input").checked, ...simWhere(true) };
    if (amb !== "") body.T_amb_C = parseFloat(amb);
    try { const r = await api("PUT", "/api/rig/sim", body);
      state.scenarioEdited = false;
      const plate = r.plates[body.limb], several = Object.keys(r.plates).length > 1;
      msg("sim-msg", (several ? `${body.limb}: ` : "") + (!plate || plate.plate_mm === null ? "no plate" : `plate at ${plate.plate_mm} mm` +
        (plate.side ? ` on side ${plate.side > 0 ? "+1" : "−1"}` : "")) + `, ambient ${r.T_amb_C} °C, noise ${r.noise ? "on" : "off"}`);
    } catch (e) { msg("sim-msg", e.message); }
  };
  $("push").onclick = async () => {
    const mode = $("push-mode").value, duration_s = parseFloat($("push-duration").value);
    const body = { ...(mode === "pad" ? { mode, depth_mm: parseFloat($("push-depth").value), duration_s } : { mode, force_N: parseFloat($("push-force").value), duration_s }),
      ...simWhere(mode === "pad") };
    try { const r = await api("POST", "/api/rig/sim/push", body);
      msg("sim-msg", mode === "pad" ? `pad pressed ${r.depth_mm} mm for ${r.duration_s} s` : `push ${r.force_N} N for ${r.duration_s} s`);
    } catch (e) { msg("sim-msg", e.message); }
  };
}

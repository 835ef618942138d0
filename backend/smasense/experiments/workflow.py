"""The paper's pipeline as a guided workflow: which steps this database has done, and the request
that starts the next one with sensible defaults (``GET /api/workflow``; the page's Workflow view).

The steps, in the paper's order (each needs the ones before it):

1. ``thermal_calibration``  open-loop voltage steps (a run)
2. ``thermal_fit``          the affine model ``T[k+1] = a1 T[k] + a2 u[k] + a3`` on them, per actuator
3. ``supervisor``           that model guarding the loop at ``T_max``, per actuator
4. ``babbling``             motor babbling with no contact, under the supervisor
5. ``campaign``             babbling against plates at several distances and ``T_max`` (16 runs)
6. ``contact_model``        the contact-force estimator on those runs, cross-validated
7. ``threshold``            its contact thresholds from the precision/recall sweep
8. ``live_detection``       the calibrated model active: the three-level indicator lights up

A step is *done* when the database (for this rig's id) holds its result; the results listed are
the newest. A step whose predecessors are not done is *blocked*, with the reason. The *next* step
is the first not done. ``requests`` are the REST calls that start it, with the defaults in their
bodies; ``fields`` name the values a user may change first (a dotted path into every body).
Everything here reads the database and the session; nothing is started.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from smasense.control.plans import BabblingParams, ThermalCalibrationParams

DEFAULT_T_MAX_C: float = BabblingParams.model_fields["T_max"].default    # babbling's own default limit, degC
DEFAULT_BABBLING_S = 600.0          # ten setpoints held a minute each
CAMPAIGN_PLATES_MM = [20.0, 30.0, 40.0, 50.0]
CAMPAIGN_T_MAX_C = [85.0, 100.0, 115.0, 130.0]
CAMPAIGN_RUN_S = 600.0
ENDED_OK = "completed"


@dataclass
class Step:
    name: str
    title: str
    what: str
    done: bool = False
    results: list[dict] = field(default_factory=list)
    requests: list[dict] = field(default_factory=list)
    fields: list[dict] = field(default_factory=list)
    running: dict | None = None
    blocked: str | None = None
    expected_run_s: float | None = None      # how long the step runs, in the rig's time

    def public(self) -> dict:
        return {k: getattr(self, k) for k in ("name", "title", "what", "done", "results", "requests", "fields",
                                              "running", "blocked", "expected_run_s")}


def _req(method: str, path: str, body: dict | None = None) -> dict:
    return {"method": method, "path": path, "body": body or {}}


def _run_result(run: dict) -> dict:
    plate = (run.get("params") or {}).get("plate_mm")
    label = f"run {run['id']} ({run['n_samples']} samples" + (f", plate {plate:g} mm" if plate else "") + ")"
    return {"type": "run", "id": run["id"], "label": label}


@dataclass(frozen=True)
class Facts:
    """What the steps are decided on, read once."""

    runs: list[dict]                 # this rig's runs, newest first
    thermal_models: list[dict]
    supervised: dict[str, int | None]   # actuator -> its active supervisor's thermal model id
    models: list[dict]               # newest first
    actuators: list[str]
    limbs: list[tuple[str, tuple[str, ...]]]
    layout: Any
    multi: bool
    active_run: dict | None
    campaign: dict | None            # the newest campaign of this server, while it runs


def gather(storage, session, campaigns=None) -> Facts:
    layout = session.description.layout
    if session.multi:
        supervised = {a: (s.thermal_model_id if (s := session.supervisors.get(a)) else None) for a in session.actuators}
    else:
        supervised = {session.actuators[0]: session.supervisor.thermal_model_id if session.supervisor else None}
    run = session.active_run
    active = None
    if run is not None:
        active = {"id": run.id, "kind": run.kind, "params": run.params}
    campaign = None
    if campaigns is not None:
        listed = campaigns.list()
        if listed and listed[0]["status"] in ("running", "waiting_operator"):
            campaign = listed[0]
    return Facts(runs=storage.list_runs(limit=5000, rig_id=session.rig_id), thermal_models=storage.list_thermal_models(),
                 supervised=supervised, models=storage.list_models(), actuators=list(session.actuators),
                 limbs=[(limb.name, limb.actuators) for limb in layout.limbs], layout=layout, multi=session.multi,
                 active_run=active, campaign=campaign)


def _completed(facts: Facts, kind: str, pred=lambda p: True) -> list[dict]:
    return [r for r in facts.runs if r["kind"] == kind and r["status"] == ENDED_OK and pred(r.get("params") or {})]


def _running(facts: Facts, kind: str, pred=lambda p: True) -> dict | None:
    run = facts.active_run
    if run and run["kind"] == kind and pred(run["params"] or {}):
        return {"type": "run", "id": run["id"], "label": f"run {run['id']} running"}
    return None


def _thermal_of(facts: Facts, actuator: str) -> dict | None:
    """The newest thermal model for an actuator (one that names none is the one-coil rig's)."""
    for m in facts.thermal_models:
        if (m.get("actuator") if facts.multi else None) == (actuator if facts.multi else None):
            return m
    return None


def steps(facts: Facts) -> list[Step]:
    out: list[Step] = []
    multi = facts.multi

    # 1. thermal calibration
    calib = _completed(facts, "thermal_calibration")
    s = Step("thermal_calibration", "Thermal calibration",
             "Open-loop voltage steps, each held about three thermal time constants, to identify the wire's thermal response.")
    hold = ThermalCalibrationParams().hold_s
    s.done, s.results = bool(calib), [_run_result(r) for r in calib[:3]]
    s.requests = [_req("POST", "/api/runs", {"kind": "thermal_calibration", "params": {"hold_s": hold}})]
    s.fields = [{"path": "params.hold_s", "label": "hold per step", "unit": "s", "value": hold}]
    s.expected_run_s = hold * len(ThermalCalibrationParams().steps(1.0)) * (len(facts.actuators) if multi else 1)
    s.running = _running(facts, "thermal_calibration")
    out.append(s)

    # 2. thermal fit, per actuator
    s = Step("thermal_fit", "Thermal model", "Fit T[k+1] = a1 T[k] + a2 u[k] + a3 on the calibration (least squares); "
             "its time constant and one-step error tell whether the fit is good.")
    fitted = {a: _thermal_of(facts, a) for a in facts.actuators}
    s.done = bool(calib) and all(fitted.values())
    s.results = [{"type": "thermal_model", "id": m["id"],
                  "label": f"thermal model {m['id']}" + (f" ({a})" if multi else "") +
                           f": tau {m.get('tau_s', float('nan')):.1f} s, RMSE {m['rmse_C']:.2f} degC"}
                 for a, m in fitted.items() if m]
    if not calib:
        s.blocked = "needs a completed thermal calibration"
    else:
        missing = [a for a in facts.actuators if not fitted[a]] or facts.actuators     # done: fit them all again
        s.requests = [_req("POST", "/api/thermal-models", {"run_ids": [calib[0]["id"]], **({"actuator": a} if multi else {})})
                      for a in missing]
    out.append(s)

    # 3. supervisor, per actuator
    s = Step("supervisor", "Supervisor", "The thermal model guards the loop: the voltage is capped so the predicted "
             "temperature stays below T_max (the paper's law, discount gamma).")
    s.done = all(facts.supervised.get(a) for a in facts.actuators)
    s.results = [{"type": "thermal_model", "id": mid, "label": f"{a}: thermal model {mid}" if multi else f"thermal model {mid} active"}
                 for a, mid in facts.supervised.items() if mid]
    if not all(fitted.values()):
        s.blocked = "needs a thermal model" + (" for every actuator" if multi else "")
    else:
        s.requests = [_req("POST", f"/api/thermal-models/{fitted[a]['id']}/activate",
                           {"T_max": DEFAULT_T_MAX_C, "gamma": 0.8, **({"actuator": a} if multi else {})})
                      for a in facts.actuators]
        s.fields = [{"path": "T_max", "label": "T_max", "unit": "degC", "value": DEFAULT_T_MAX_C}]
    out.append(s)

    # 4. free babbling (no plate, not a campaign's)
    def free(p: dict) -> bool:
        return p.get("plate_mm") is None and "campaign_id" not in p

    babbled = _completed(facts, "babbling", free)
    s = Step("babbling", "Motor babbling", "Random angle setpoints tracked by a PI loop under the supervisor, with "
             "nothing in the way: the no-contact data.")
    s.done, s.results = bool(babbled), [_run_result(r) for r in babbled[:3]]
    s.running = _running(facts, "babbling", free)
    if not out[2].done:
        s.blocked = "needs the supervisor active"
    else:
        s.requests = [_req("POST", "/api/runs", {"kind": "babbling", "params": {"T_max": DEFAULT_T_MAX_C,
                                                                                "duration_s": DEFAULT_BABBLING_S}})]
        s.fields = [{"path": "params.duration_s", "label": "duration", "unit": "s", "value": DEFAULT_BABBLING_S},
                    {"path": "params.T_max", "label": "T_max", "unit": "degC", "value": DEFAULT_T_MAX_C}]
    s.expected_run_s = DEFAULT_BABBLING_S
    out.append(s)

    # 5. plate campaign
    contact_runs = _completed(facts, "babbling", lambda p: "campaign_id" in p)
    s = Step("campaign", "Plate campaign", "Babbling against a plate at each distance, at each T_max: the contact data "
             "(the paper's 4 x 4 grid). On hardware the page asks you to move the plate between runs.")
    s.done = bool(contact_runs) and facts.campaign is None      # a running campaign is not done yet
    plates = sorted({r["params"]["plate_mm"] for r in contact_runs if r["params"].get("plate_mm") is not None})
    s.results = [_run_result(r) for r in contact_runs[:16]]
    if facts.campaign:
        c = facts.campaign
        s.running = {"type": "campaign", "id": c["id"], "label": f"campaign {c['id']} {c['status']}: run "
                                                                 f"{min(c['index'] + 1, c['n_runs'])}/{c['n_runs']}"}
    if not out[2].done:
        s.blocked = "needs the supervisor active"
    else:
        body = {"plate_mm": CAMPAIGN_PLATES_MM, "T_max": CAMPAIGN_T_MAX_C, "params": {"duration_s": CAMPAIGN_RUN_S}}
        if multi:
            body["limb"] = facts.limbs[0][0]
        s.requests = [_req("POST", "/api/campaigns", body)]
        s.fields = [{"path": "plate_mm", "label": "plates", "unit": "mm", "value": CAMPAIGN_PLATES_MM},
                    {"path": "T_max", "label": "T_max values", "unit": "degC", "value": CAMPAIGN_T_MAX_C},
                    {"path": "params.duration_s", "label": "each run", "unit": "s", "value": CAMPAIGN_RUN_S}]
    s.expected_run_s = CAMPAIGN_RUN_S * len(CAMPAIGN_PLATES_MM) * len(CAMPAIGN_T_MAX_C)
    if plates:
        s.what += f" Done so far: {len(contact_runs)} runs at {', '.join(f'{p:g}' for p in plates)} mm."
    out.append(s)

    # 6. contact model
    limb, limb_actuators = facts.limbs[0]
    if multi and contact_runs:
        limb = contact_runs[0]["params"].get("limb") or (contact_runs[0]["params"].get("limbs") or [limb])[0]
        limb_actuators = dict(facts.limbs).get(limb, limb_actuators)
    col = facts.layout.column
    target = col("F_ext", limb)
    inputs = [col(b, a) for a in limb_actuators for b in ("T", "R")] + [col("theta", limb)]
    contact_models = [m for m in facts.models if m["kind"] == "contact_force" and m["target"] == target]
    s = Step("contact_model", "Contact model", f"The contact force {target} from {', '.join(inputs)}: a polynomial with "
             "hot and cold regimes, cross-validated in contiguous folds on the campaign and babbling runs.")
    s.done = bool(contact_models)
    s.results = [{"type": "model", "id": m["id"],
                  "label": f"model {m['id']} ({m['family']}): CV MAE {m['validation'].get('mae_N', float('nan')):.4f} N"}
                 for m in contact_models[:3]]
    if not contact_runs:
        s.blocked = "needs the plate campaign's runs"
    elif facts.campaign is not None:
        s.blocked = "waits for the running campaign to end"
    else:
        s.requests = [_req("POST", "/api/models", {"kind": "contact_force", "target": target, "inputs": inputs,
                                                   "run_ids": [r["id"] for r in contact_runs + babbled[:1]],
                                                   "degree": 3, "folds": 3})]
        s.fields = [{"path": "degree", "label": "degree", "unit": "", "value": 3}]
    out.append(s)

    # 7. threshold
    newest = contact_models[0] if contact_models else None
    calibrated = [m for m in contact_models if (m.get("classifier") or {}).get("thresholds_N")]
    s = Step("threshold", "Contact threshold", "Precision, recall and F1 over a sweep of thresholds on F_hat, on "
             "out-of-fold predictions; the F1-best threshold separates contact from none.")
    s.done = newest is not None and newest in calibrated
    s.results = [{"type": "model", "id": m["id"], "label": f"model {m['id']}: thresholds "
                  + ", ".join(f"{t:.3f}" for t in m["classifier"]["thresholds_N"]) + " N"} for m in calibrated[:3]]
    if newest is None:
        s.blocked = "needs a contact model"
    else:
        s.requests = [_req("POST", f"/api/models/{newest['id']}/threshold", {"objective": "f1"})]
    out.append(s)

    # 8. live detection
    live = [m for m in calibrated if m["active"]]
    s = Step("live_detection", "Live contact detection", "The calibrated model runs in the loop: F_hat and the "
             "three-level contact indicator (none, contact, high) on every tick.")
    s.done = bool(live)
    s.results = [{"type": "model", "id": m["id"], "label": f"model {m['id']} active"} for m in live]
    if not calibrated:
        s.blocked = "needs a calibrated contact model"
    else:
        s.requests = [_req("POST", f"/api/models/{calibrated[0]['id']}/activate")]
    out.append(s)
    return out


def workflow(storage, session, campaigns=None) -> dict:
    found = steps(gather(storage, session, campaigns))
    nxt = next((s.name for s in found if not s.done), None)
    return {"steps": [s.public() for s in found], "next": nxt, "done": sum(s.done for s in found),
            "rig": session.description.kind}


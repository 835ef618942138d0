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
from functools import cached_property
from typing import Callable

from smasense.control import grid
from smasense.control.babbling import BabblingParams
from smasense.control.plans import ThermalCalibrationParams
from smasense.layout import Layout
from smasense.limits import MAX_RUN_IDS
from smasense.storage import Storage

DEFAULT_T_MAX_C: float = BabblingParams.model_fields["T_max"].default    # babbling's own default limit, degC
DEFAULT_BABBLING_S = 600.0          # ten setpoints held a minute each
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


def _free(params: dict) -> bool:
    """Babbling with nothing in the way: no plate, not a campaign's run."""
    return params.get("plate_mm") is None and "campaign_id" not in params


@dataclass(frozen=True)
class Facts:
    """What the steps are decided on, read once; the derived facts computed once, on first use."""

    runs: "RunQuery"                         # this rig's runs, asked of the database per step
    thermal_models: list[dict]               # newest first
    supervised: dict[str, int | None]        # actuator -> its active supervisor's thermal model id
    models: list[dict]                       # newest first
    layout: Layout
    active_run: dict | None
    campaign: dict | None                    # the newest campaign of this server, while it runs

    @property
    def several(self) -> bool:
        """Labels name the actuator where there are several to tell apart."""
        return not self.layout.single

    @property
    def actuators(self) -> list[str]:
        return [a.name for a in self.layout.actuators]

    def completed(self, kind: str, pred=lambda p: True) -> list[dict]:
        return self.runs.completed(kind, pred)

    def running(self, kind: str, pred=lambda p: True) -> dict | None:
        run = self.active_run
        if run and run["kind"] == kind and pred(run["params"] or {}):
            return {"type": "run", "id": run["id"], "label": f"run {run['id']} running"}
        return None

    @cached_property
    def calibrations(self) -> list[dict]:
        return self.completed("thermal_calibration")

    @cached_property
    def fitted(self) -> dict[str, dict | None]:
        """Each actuator's newest thermal model (on a rig of one actuator, a model from before every model named
        its actuator, naming none, counts too)."""
        one = len(self.actuators) == 1

        def of(actuator: str) -> dict | None:
            return next((m for m in self.thermal_models
                         if m.get("actuator") == actuator or (one and m.get("actuator") is None)), None)
        return {a: of(a) for a in self.actuators}

    @cached_property
    def free_babbling(self) -> list[dict]:
        return self.completed("babbling", _free)

    @cached_property
    def campaign_runs(self) -> list[dict]:
        return self.completed("babbling", lambda p: "campaign_id" in p)

    @cached_property
    def contact_columns(self) -> tuple[str, list[str]]:
        """The contact model's target and inputs: the campaign's limb, its coils' T and R, and its angle."""
        limbs = {limb.name: limb.actuators for limb in self.layout.limbs}
        limb = self.layout.limbs[0].name
        if self.campaign_runs:
            p = self.campaign_runs[0]["params"]
            limb = p.get("plate_limb") or (p.get("limbs") or [limb])[0]
        col = self.layout.column
        return col("F_ext", limb), [col(b, a) for a in limbs[limb] for b in ("T", "R")] + [col("theta", limb)]

    @cached_property
    def contact_models(self) -> list[dict]:
        target = self.contact_columns[0]
        return [m for m in self.models if m["kind"] == "contact_force" and m["target"] == target]

    @cached_property
    def calibrated(self) -> list[dict]:
        return [m for m in self.contact_models if (m.get("classifier") or {}).get("thresholds_N")]


@dataclass(frozen=True)
class RunQuery:
    """The runs a step is decided on, asked of the database by kind and status (indexed), newest first:
    at most ``want`` that match, however many runs the database holds (a step once looked only among the
    newest 5,000 runs, and said a calibration older than them was not done)."""

    storage: Storage
    rig_id: str
    want: int = MAX_RUN_IDS          # the most a step lists or hands to a fit
    page: int = 500

    def completed(self, kind: str, pred=lambda p: True) -> list[dict]:
        found: list[dict] = []
        offset = 0
        while len(found) < self.want:
            page = self.storage.list_runs(limit=self.page, offset=offset, rig_id=self.rig_id, kind=kind,
                                          status=ENDED_OK)
            found += [r for r in page if pred(r.get("params") or {})]
            if len(page) < self.page:
                break
            offset += self.page
        return found[:self.want]


def gather(storage, session, campaigns=None) -> Facts:
    active = session.outputs.supervisors
    supervised = {a: (s.thermal_model_id if (s := active.get(a)) else None) for a in session.actuators}
    run = session.runs.active
    campaign = None
    if campaigns is not None:
        listed = campaigns.list()
        if listed and listed[0]["status"] in ("running", "waiting_operator"):
            campaign = listed[0]
    return Facts(runs=RunQuery(storage, session.rig_id), thermal_models=storage.list_thermal_models(),
                 supervised=supervised, models=storage.list_models(), layout=session.description.layout,
                 active_run={"id": run.id, "kind": run.kind, "params": run.params} if run is not None else None,
                 campaign=campaign)


# --- the steps: one function each, given the facts and the steps before it ---------------------------
Before = dict[str, Step]


def thermal_calibration(f: Facts, before: Before) -> Step:
    s = Step(
        "thermal_calibration",
        "Thermal calibration",
        "Open-loop voltage steps, each held about three thermal time constants, to identify the wire's thermal response.",  # noqa: E501
    )
    defaults = ThermalCalibrationParams()
    s.done, s.results = bool(f.calibrations), [_run_result(r) for r in f.calibrations[:3]]
    s.requests = [_req("POST", "/api/runs", {"kind": "thermal_calibration", "params": {"hold_s": defaults.hold_s}})]
    s.fields = [{"path": "params.hold_s", "label": "hold per step", "unit": "s", "value": defaults.hold_s}]
    s.expected_run_s = defaults.hold_s * len(defaults.steps(1.0)) * len(f.actuators)     # each coil in turn
    s.running = f.running("thermal_calibration")
    return s


def thermal_fit(f: Facts, before: Before) -> Step:
    s = Step("thermal_fit", "Thermal model", "Fit T[k+1] = a1 T[k] + a2 u[k] + a3 on the calibration (least squares); "
             "its time constant and one-step error tell whether the fit is good.")
    s.done = bool(f.calibrations) and all(f.fitted.values())
    s.results = [
        {
            "type": "thermal_model",
            "id": m["id"],
            "label": f"thermal model {m['id']}"
            + (f" ({a})" if f.several else "")
            + f": tau {m.get('tau_s', float('nan')):.1f} s, RMSE {m['rmse_C']:.2f} degC",
        }
        for a, m in f.fitted.items()
        if m
    ]
    if not f.calibrations:
        s.blocked = "needs a completed thermal calibration"
        return s
    missing = [a for a, m in f.fitted.items() if m is None] or f.actuators       # all done: fit them all again
    s.requests = [_req("POST", "/api/thermal-models", {"run_ids": [f.calibrations[0]["id"]], "actuator": a})
                  for a in missing]
    return s


def supervisor(f: Facts, before: Before) -> Step:
    s = Step("supervisor", "Supervisor", "The thermal model guards the loop: the voltage is capped so the predicted "
             "temperature stays below T_max (the paper's law, discount gamma).")
    s.done = all(f.supervised.get(a) for a in f.actuators)
    s.results = [{"type": "thermal_model", "id": mid, "label": f"{a}: thermal model {mid}" if f.several
                  else f"thermal model {mid} active"} for a, mid in f.supervised.items() if mid]
    fitted = {a: m for a, m in f.fitted.items() if m is not None}
    if len(fitted) < len(f.fitted):
        s.blocked = "needs a thermal model" + (" for every actuator" if f.several else "")
        return s
    s.requests = [
        _req(
            "POST",
            f"/api/thermal-models/{fitted[a]['id']}/activate",
            {"T_max": DEFAULT_T_MAX_C, "gamma": 0.8, "actuator": a},
        )
        for a in f.actuators
    ]
    s.fields = [{"path": "T_max", "label": "T_max", "unit": "degC", "value": DEFAULT_T_MAX_C}]
    return s


def babbling(f: Facts, before: Before) -> Step:
    s = Step("babbling", "Motor babbling", "Random angle setpoints tracked by a PI loop under the supervisor, with "
             "nothing in the way: the no-contact data.")
    s.done, s.results = bool(f.free_babbling), [_run_result(r) for r in f.free_babbling[:3]]
    s.running = f.running("babbling", _free)
    s.expected_run_s = DEFAULT_BABBLING_S
    if not before["supervisor"].done:
        s.blocked = "needs the supervisor active"
        return s
    s.requests = [_req("POST", "/api/runs", {"kind": "babbling", "params": {"T_max": DEFAULT_T_MAX_C,
                                                                            "duration_s": DEFAULT_BABBLING_S}})]
    s.fields = [{"path": "params.duration_s", "label": "duration", "unit": "s", "value": DEFAULT_BABBLING_S},
                {"path": "params.T_max", "label": "T_max", "unit": "degC", "value": DEFAULT_T_MAX_C}]
    return s


def campaign(f: Facts, before: Before) -> Step:
    s = Step("campaign", "Plate campaign", "Babbling against a plate at each distance, at each T_max: the contact data "
             "(the paper's 4 x 4 grid). On hardware the page asks you to move the plate between runs.")
    runs = f.campaign_runs
    s.done = bool(runs) and f.campaign is None            # a campaign still running is not done yet
    s.results = [_run_result(r) for r in runs[:16]]
    s.expected_run_s = CAMPAIGN_RUN_S * len(grid.PLATES_MM) * len(grid.T_MAX_C)
    plates = sorted({r["params"]["plate_mm"] for r in runs if r["params"].get("plate_mm") is not None})
    if plates:
        s.what += f" Done so far: {len(runs)} runs at {', '.join(f'{p:g}' for p in plates)} mm."
    if (c := f.campaign) is not None:
        s.running = {"type": "campaign", "id": c["id"],
                     "label": f"campaign {c['id']} {c['status']}: run {min(c['index'] + 1, c['n_runs'])}/{c['n_runs']}"}
    if not before["supervisor"].done:
        s.blocked = "needs the supervisor active"
        return s
    body = {"plate_mm": list(grid.PLATES_MM), "T_max": list(grid.T_MAX_C), "params": {"duration_s": CAMPAIGN_RUN_S},
            "limb": f.layout.limbs[0].name}
    s.requests = [_req("POST", "/api/campaigns", body)]
    s.fields = [{"path": "plate_mm", "label": "plates", "unit": "mm", "value": list(grid.PLATES_MM)},
                {"path": "T_max", "label": "T_max values", "unit": "degC", "value": list(grid.T_MAX_C)},
                {"path": "params.duration_s", "label": "each run", "unit": "s", "value": CAMPAIGN_RUN_S}]
    return s


def contact_model(f: Facts, before: Before) -> Step:
    target, inputs = f.contact_columns
    s = Step(
        "contact_model",
        "Contact model",
        f"The contact force {target} from {', '.join(inputs)}: a polynomial with "
        "hot and cold regimes, cross-validated in contiguous folds on the campaign and babbling runs.",
    )
    s.done = bool(f.contact_models)
    s.results = [
        {
            "type": "model",
            "id": m["id"],
            "label": f"model {m['id']} ({m['family']}): CV MAE {m['validation'].get('mae_N', float('nan')):.4f} N",
        }
        for m in f.contact_models[:3]
    ]
    if not f.campaign_runs:
        s.blocked = "needs the plate campaign's runs"
    elif f.campaign is not None:
        s.blocked = "waits for the running campaign to end"
    else:
        run_ids = [r["id"] for r in f.campaign_runs[:MAX_RUN_IDS - 1] + f.free_babbling[:1]]   # contact, and none
        s.requests = [_req("POST", "/api/models", {"kind": "contact_force", "target": target, "inputs": inputs,
                                                   "run_ids": run_ids, "degree": 3, "folds": 3})]
        s.fields = [{"path": "degree", "label": "degree", "unit": "", "value": 3}]
    return s


def threshold(f: Facts, before: Before) -> Step:
    s = Step("threshold", "Contact threshold", "Precision, recall and F1 over a sweep of thresholds on F_hat, on "
             "out-of-fold predictions; the F1-best threshold separates contact from none.")
    newest = f.contact_models[0] if f.contact_models else None
    # done once any contact model has thresholds (model 1 calibrated and live is done, whatever was fitted
    # after it); the request offered calibrates the newest model
    s.done = bool(f.calibrated)
    s.results = [{"type": "model", "id": m["id"], "label": f"model {m['id']}: thresholds "
                  + ", ".join(f"{t:.3f}" for t in m["classifier"]["thresholds_N"]) + " N"} for m in f.calibrated[:3]]
    if newest is None:
        s.blocked = "needs a contact model"
    else:
        s.requests = [_req("POST", f"/api/models/{newest['id']}/threshold", {"objective": "f1"})]
    return s


def live_detection(f: Facts, before: Before) -> Step:
    s = Step("live_detection", "Live contact detection", "The calibrated model runs in the loop: F_hat and the "
             "three-level contact indicator (none, contact, high) on every tick.")
    live = [m for m in f.calibrated if m["active"]]
    s.done = bool(live)
    s.results = [{"type": "model", "id": m["id"], "label": f"model {m['id']} active"} for m in live]
    if not f.calibrated:
        s.blocked = "needs a calibrated contact model"
    else:
        s.requests = [_req("POST", f"/api/models/{f.calibrated[0]['id']}/activate")]
    return s


STEPS: tuple[Callable[[Facts, Before], Step], ...] = (
    thermal_calibration, thermal_fit, supervisor, babbling, campaign, contact_model, threshold, live_detection)


def steps(facts: Facts) -> list[Step]:
    before: Before = {}
    for build in STEPS:
        step = build(facts, before)
        before[step.name] = step
    return list(before.values())


def workflow(storage, session, campaigns=None) -> dict:
    found = steps(gather(storage, session, campaigns))
    nxt = next((s.name for s in found if not s.done), None)
    return {"steps": [s.public() for s in found], "next": nxt, "done": sum(s.done for s in found),
            "rig": session.description.kind}

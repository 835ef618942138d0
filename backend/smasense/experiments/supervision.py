"""Thermal models for the supervisor: fit one on recorded runs, resolve the one a run names, build
and check its supervisor against this loop, and make it the loop's own (stored per rig, restored at start-up).

A bad request raises ParamError naming the field, before anything changes.
"""

from __future__ import annotations

import logging

import numpy as np

from smasense.control.supervisor import GUARDS, Supervisor, SupervisorError
from smasense.control.thermal import (
    INPUTS,
    JUNCTION_SHARE_DEFAULT,
    STRUCTURES,
    ThermalModel,
    ThermalModelError,
    TwoNodeModel,
    WireEstimate,
    fit_thermal_model,
    fit_two_node,
    model_input,
)
from smasense.errors import ModelNotFound, ParamError
from smasense.estimation.training import check_runs
from smasense.layout import ONE_COIL
from smasense.live.outputs import ActiveSupervisor
from smasense.live.session import Session
from smasense.storage import Storage

log = logging.getLogger(__name__)


def check_below_trip(session: Session, T_max: float, field: str) -> None:
    """T_max must lie below the hard trip, which trusts no model."""
    trip_C = session.trip_C
    if not T_max < trip_C:
        raise ParamError(field, f"{T_max} degC must be below the {trip_C} degC hard trip")


def thermal_model_from_record(record: dict) -> ThermalModel:
    return ThermalModel(record["a1"], record["a2"], record["a3"], record["dt_s"], record.get("input") or "V")


def wire_estimate_from_record(record: dict) -> WireEstimate | None:
    """A two-node record's model and observer (None for the affine structure)."""
    doc = record.get("two_node")
    if record.get("structure", "affine") != "two_node" or not doc:
        return None
    m = doc["model"]
    model = TwoNodeModel(m["a1"], m["a2"], m["T_amb_C"], m["tau_j_s"], m["rho"], m["dt_s"], m["input"])
    obs = doc["observer"]
    return WireEstimate(model, (obs["gain"][0], obs["gain"][1]), obs["q_wire_C2"], obs["r_tc_C2"])


def build_supervisor(session: Session, record: dict, T_max: float, gamma: float, field: str,
                     T_max_field: str = "params.T_max", lead_s: float = 0.0, guard: str = "thermocouple",
                     guard_field: str = "guard") -> Supervisor:
    """A supervisor of ``record``'s model at T_max and gamma guarding ``guard``, checked against this loop
    (ParamError naming ``field``, or ``guard_field`` for a guard the model cannot give)."""
    check_below_trip(session, T_max, T_max_field)
    model = thermal_model_from_record(record)
    if guard not in GUARDS:
        raise ParamError(guard_field, f"{guard!r}: must be one of {list(GUARDS)}")
    try:
        wire = wire_estimate_from_record(record)
    except (KeyError, TypeError, ValueError) as exc:
        raise ParamError(field, f"thermal model {record['id']}: its two-node document is unreadable ({exc})") from None
    if guard == "wire" and wire is None:
        raise ParamError(guard_field, f"thermal model {record['id'] or '(inline)'} is affine: guarding the wire needs "
                         "one fitted with \"structure\": \"two_node\"")
    if guard == "wire" and lead_s > 0.0:
        raise ParamError("lead_s", "lead_s compensates the thermocouple's lag: leave it out to guard the wire")
    try:
        model.validate()
        supervisor = Supervisor(model, T_max, gamma, lead_s, guard, wire)
    except (ThermalModelError, SupervisorError) as exc:
        raise ParamError(field, str(exc)) from None
    if abs(model.dt_s - session.period) > 1e-3 * session.period:     # a real clock's jitter is not a mismatch
        raise ParamError(field, f"thermal model {record['id'] or '(inline)'} holds for "
                         f"{1 / model.dt_s:g} Hz, the loop runs at {session.rate_hz:g} Hz")
    return supervisor


def _actuator(session: Session, actuator: str | None, fitted_on: str | None = None) -> str:
    """The actuator a supervisor request is for: the one named; naming none, the one its model was fitted
    on, else the rig's only one (ParamError on ``actuator`` when none fits)."""
    names = session.actuators
    if actuator is None:
        actuator = fitted_on if fitted_on in names else names[0] if len(names) == 1 else None
        if actuator is None:
            raise ParamError("actuator", f"this rig has several actuators: name the one to supervise ({names})")
    if actuator not in names:
        raise ParamError("actuator", f"no actuator {actuator!r}; this rig has {names}")
    return actuator


def _supervisor_key(session: Session, actuator: str) -> str:
    """Where an actuator's supervisor is stored: ``<rig_id>/<actuator>``, which must fit the 64 characters
    of the key (a one-coil rig's older ``<rig_id>`` key is moved by migration 0007)."""
    key = f"{session.rig_id}/{actuator}"
    if len(key) > 64:
        raise ParamError("actuator", f"{key!r}: the rig id and the actuator's name take at most 63 characters together")
    return key


def activate_supervisor(session: Session, model_id: int, T_max: float, gamma: float, lead_s: float | None = None,
                        actuator: str | None = None, guard: str = "thermocouple") -> dict:
    """Make thermal model ``model_id`` the loop's supervisor (manual output, runs naming no model) of
    ``actuator`` (naming none: the one the model was fitted on, else the rig's only one), bounding the
    thermocouple's reading or (``guard="wire"``, a two-node model) the wire's estimate; stored per
    actuator. A model fitted on one actuator's T and u supervises that actuator only. ``lead_s`` None: the rig's
    thermocouple lag (the reading's lag is what overshoots: the datasheet twin at V_max peaked 6 degC past T_max
    under the paper's law as written, within 1 degC with the lead), 0 when the wire's estimate is guarded."""
    record = session.storage.get_thermal_model(model_id, preview=False)     # ModelNotFound -> 404
    if lead_s is None:
        lead_s = 0.0 if guard == "wire" else session.description.thermocouple_lag_s
    fitted_on = record.get("actuator")
    actuator = _actuator(session, actuator, fitted_on)
    key = _supervisor_key(session, actuator)
    if fitted_on is not None and fitted_on != actuator:
        raise ParamError("actuator", f"thermal model {model_id} was fitted on {fitted_on}'s T and u, not {actuator}'s")
    supervisor = build_supervisor(session, record, T_max, gamma, "thermal_model_id", T_max_field="T_max", lead_s=lead_s,
                                  guard=guard)
    session.storage.set_supervisor(key, model_id, T_max, gamma, lead_s, guard)
    active = ActiveSupervisor(supervisor, model_id)
    session.outputs.set_supervisor(active, actuator)
    return active.describe() | {"actuator": actuator}


def deactivate_supervisor(session: Session, actuator: str | None = None) -> dict:
    """Release one actuator's supervisor (naming none: every actuator's)."""
    names = [_actuator(session, actuator)] if actuator is not None else list(session.actuators)
    for name in names:
        session.storage.set_supervisor(_supervisor_key(session, name), None)
        session.outputs.set_supervisor(None, name)
    return {"active": None}


def restore_supervisor(session: Session) -> None:
    """At start-up: the rig's stored supervisors, if their models still suit this loop (else released, loudly)."""
    for name in session.actuators:
        key = _supervisor_key(session, name)
        stored = session.storage.get_supervisor(key)
        if stored is None:
            continue
        try:
            activate_supervisor(session, stored["thermal_model_id"], stored["T_max"], stored["gamma"], stored["lead_s"],
                                actuator=name, guard=stored.get("guard", "thermocouple"))
        except (ParamError, ModelNotFound) as exc:
            log.warning("stored supervisor (thermal model %s) not restored: %s", stored["thermal_model_id"], exc)
            session.storage.set_supervisor(key, None)


def fit_thermal_from_runs(storage: Storage, run_ids: list[int], input: str | None = None, actuator: str | None = None,
                          structure: str = "affine", junction_share: float | None = None) -> dict:
    """Fit the affine model on the runs' (T, u) and store it, with a preview for the page.

    ``input="P"`` fits on the electrical power ``u^2/R`` (R = V/i measured on the same tick). On runs
    with several actuators ``actuator`` names whose ``T``, ``u`` and ``R`` (``T.<actuator>``, ...) to fit;
    the model records it, and only guards that actuator. ``structure="two_node"`` fits the wire and the
    junction as well (:func:`~smasense.control.thermal.fit_two_node`, at the junction's share of the wire's
    rise ``junction_share``, default :data:`~smasense.control.thermal.JUNCTION_SHARE_DEFAULT`) and designs
    the wire's observer; the record keeps the affine fit beside it (the paper's law on the reading).
    ``input`` left out: ``"V"`` for the affine model (the paper's), ``"P"`` for the two-node one."""
    if input is None:
        input = "P" if structure == "two_node" else "V"
    if input not in INPUTS:
        raise ParamError("input", f"{input!r}: must be one of {sorted(INPUTS)}")
    if structure not in STRUCTURES:
        raise ParamError("structure", f"{structure!r}: must be one of {list(STRUCTURES)}")
    if junction_share is not None and structure != "two_node":
        raise ParamError("junction_share", "the junction's share belongs to the two-node structure: leave it out")
    check_runs(storage, run_ids)
    Ts, us, segs, dts, units = [], [], [], [], set()
    for rid in run_ids:
        run = storage.get_run(rid)            # RunNotFound -> 404
        arrays = storage.sample_arrays(rid)
        n = len(arrays["t"])
        if n < 3:
            raise ParamError("run_ids", f"run {rid} has only {n} samples")
        dts.append(_sample_period(run, arrays["t"]))
        named, cols = _actuator_columns(run, rid, actuator)
        Ts.append(arrays[cols["T"]])
        us.append(model_input(arrays[cols["u"]], arrays[cols["R"]], input))
        segs.append(np.full(n, rid))
        units.add((run.get("units") or {}).get("u", "V"))
    if max(dts) - min(dts) > 1e-3 * max(dts):
        raise ParamError("run_ids", f"runs have different sample periods {sorted(set(round(d, 6) for d in dts))} s")
    T, u, seg = np.concatenate(Ts), np.concatenate(us), np.concatenate(segs)
    try:
        fit = fit_thermal_model(T, u, dts[0], seg, input=input)
        fit.model.validate()
    except ThermalModelError as exc:
        raise ParamError("run_ids", str(exc)) from None
    m = fit.model
    ok = np.isfinite(T[:-1]) & np.isfinite(T[1:]) & np.isfinite(u[:-1]) & (seg[:-1] == seg[1:])
    idx = np.flatnonzero(ok)
    stride = max(1, len(idx) // 2000)
    pick = idx[::stride]
    preview = {"k": pick.tolist(), "T_next": T[1:][pick].round(4).tolist(),
               "T_pred": (m.a1 * T[:-1][pick] + m.a2 * u[:-1][pick] + m.a3).round(4).tolist()}
    extra = {
        "tau_s": m.tau_s,
        "actuator": named,             # every model names the actuator it guards (one coil's: "coil")
        "residual_max_C": float(np.max(np.abs(fit.residuals_C))),
        "residual_p95_C": float(np.percentile(np.abs(fit.residuals_C), 95)),
        "preview": preview,
        "structure": structure,
    }
    if structure == "two_node":
        extra["two_node"] = _fit_two_node(T, u, seg, dts[0], input, junction_share, preview)
    return storage.add_thermal_model(
        a1=m.a1,
        a2=m.a2,
        a3=m.a3,
        dt_s=m.dt_s,
        rmse_C=fit.rmse_C,
        n_pairs=fit.n_pairs,
        run_ids=run_ids,
        input=input,
        extra=extra,
        u_unit=INPUTS["P"] if input == "P" else units.pop() if len(units) == 1 else "mixed",
    )


def _fit_two_node(T: np.ndarray, u: np.ndarray, seg: np.ndarray, dt_s: float, input: str,
                  junction_share: float | None, preview: dict) -> dict:
    """The two-node fit's record: the model, each fitted value's standard error, the observer's gain and
    noise model, and the simulated wire and reading at the preview's samples (for the page)."""
    rho = JUNCTION_SHARE_DEFAULT if junction_share is None else junction_share
    try:
        fit = fit_two_node(T, u, dt_s, seg, input=input, rho=rho)
    except ThermalModelError as exc:
        raise ParamError("run_ids", f"two-node fit: {exc}") from None
    est = fit.estimate
    m = est.model
    Tw, Tj = np.full(len(T), np.nan), np.full(len(T), np.nan)
    for s in np.unique(seg):
        idx = np.flatnonzero(seg == s)
        ok = idx[np.isfinite(T[idx])]
        if len(ok):
            Tw[idx], Tj[idx] = m.simulate(u[idx], float(T[ok[0]]))
    pick = np.asarray(preview["k"], dtype=int)
    return {
        "model": m.describe(),
        "sigma": fit.sigma,
        "rmse_C": fit.rmse_C,
        "n_samples": fit.n_samples,
        "junction_share_source": "the request's" if junction_share is not None else "the default (docs/thermal.md)",
        "observer": {"gain": list(est.gain), "q_wire_C2": est.q_wire_C2, "r_tc_C2": est.r_tc_C2},
        "preview": {"k": preview["k"], "T_wire_sim": _json_floats(Tw[pick + 1]),
                    "T_tc_sim": _json_floats(Tj[pick + 1])},
    }


def _json_floats(x: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(v) else round(float(v), 3) for v in x]


def _sample_period(run: dict, t: np.ndarray) -> float:
    """The period a model fitted on ``run`` steps at: the loop's own (recorded on every run the server
    ran since it was), not the median gap between its samples, which a real clock's jitter moves off the
    loop's period; a recording or an older run gives only the gaps. A run whose samples are not
    spaced at its loop's period (a loop that could not keep its rate) is refused, naming it."""
    measured = float(np.median(np.diff(t)))
    rate = (run.get("rig") or {}).get("loop_rate_hz")
    if not rate:
        return measured
    period = 1.0 / float(rate)
    if abs(measured - period) > 0.05 * period:
        raise ParamError("run_ids", f"run {run['id']}'s samples are {measured:.4g} s apart, its loop ran at "
                         f"{float(rate):g} Hz: the loop did not keep its rate")
    return period


def _actuator_columns(run: dict, run_id: int, actuator: str | None) -> tuple[str, dict[str, str]]:
    """The actuator to fit in ``run`` (naming none: its only one) and the columns holding its T, u and R
    (bare on a run of one actuator)."""
    columns = run.get("columns") or []
    named = sorted({c.split(".", 1)[1] for c in columns if c.startswith("T.")})
    if not named:
        only = ONE_COIL.actuators[0].name
        if actuator is not None and actuator != only:
            raise ParamError("actuator", f"run {run_id} has one actuator ({only}): leave out actuator")
        return only, {"T": "T", "u": "u", "R": "R"}
    if actuator is None:
        raise ParamError("actuator", f"run {run_id} has several actuators {named}: name the one to fit")
    if actuator not in named:
        raise ParamError("actuator", f"run {run_id} has no actuator {actuator!r} (it has {named})")
    return actuator, {b: f"{b}.{actuator}" for b in ("T", "u", "R")}

"""The state report of a session (``GET /api/rig``): what the rig, the loop, the outputs, the safety and the
active run are doing now, read without stopping the loop (every value is one the loop replaces whole)."""

from __future__ import annotations

from typing import Protocol

from smasense.columns import CONTACT_LEVELS, Sample
from smasense.control.tick import ControlTick
from smasense.control.watchdog import Watchdog
from smasense.estimation.live_estimator import LimbEstimators
from smasense.live.interlock import Interlock
from smasense.live.outputs import OperatorCommands
from smasense.live.runs import ActiveRun, Runs
from smasense.rig.base import RigDescription
from smasense.storage.recorder import Recorder


class SessionView(Protocol):
    """What the report reads of a session (:class:`~smasense.live.session.Session` is one)."""

    id: str
    rig_id: str
    description: RigDescription
    rate_hz: float
    cpu_fraction: float
    ticks: int
    overruns: int
    overrun_limit_s: float
    limiting: bool
    limited: tuple[str, ...]
    last_sample: Sample | None
    runs: Runs
    outputs: OperatorCommands
    control: ControlTick
    interlock: Interlock
    watchdog: Watchdog
    recorder: Recorder
    estimator: LimbEstimators

    @property
    def tick_errors(self) -> int: ...
    def achieved_rate_hz(self) -> float | None: ...


def rig_info(d: RigDescription) -> dict:
    """The rig as a run's record and ``GET /api/rig`` give it."""
    return {"kind": d.kind, "name": d.name, "V_min_V": d.V_min_V, "V_max_V": d.V_max_V,
            "has_force_plate": d.has_force_plate, "has_bend": d.has_bend, "layout": d.layout.public(),
            "A_s_C": d.A_s_C, "thermocouple_lag_s": d.thermocouple_lag_s, **d.details}


def state(session: SessionView) -> dict:
    s, out = session, session.outputs
    run = s.runs.active
    one = s.description.layout.single
    sup = out.supervisors.get(out.actuators[0]) if one else None
    return {
        "session_id": s.id,
        "rig_id": s.rig_id,
        "rig": rig_info(s.description),
        "layout": s.description.layout.public(),
        "rate_hz": s.rate_hz,
        "achieved_rate_hz": s.achieved_rate_hz(),
        "cpu_fraction": s.cpu_fraction,
        "ticks": s.ticks,
        "overruns": s.overruns,
        "tick_errors": s.tick_errors,
        "manual_V": dict(out.manual_V),
        "actuators": actuator_states(s),
        "fault": s.interlock.fault,
        "estimator": s.estimator.describe(),
        "camera": {limb: {"held": f.held, "rejected": f.rejected} for limb, f in s.control.spikes.items()},
        "supervisor": {
            "active": sup.describe() if sup else None,
            "limiting": s.limiting,
            # several actuators: one per actuator, GET /api/rig gives them under "actuators"
            "run": run.supervisors[out.actuators[0]].describe() if one and run is not None and run.supervisors
            else None,
        },
        "safety": {
            "output": s.interlock.state.value,
            "rig_lost": s.interlock.rig_lost,
            "output_off": s.interlock.output_off,
            "faults": s.interlock.faults_seen,
            "blind_ticks": s.control.blind_ticks,
            "watchdog_trips": s.watchdog.trips,
            "watchdog_s": s.watchdog.limit_s,
            "overrun_limit_s": s.overrun_limit_s,
        },
        "run": run_state(run),
        "reflex": out.reflex_state(),
        "last_sample": s.last_sample,
        "columns": list(s.description.layout.columns()),
        "units": s.description.layout.units(),
        "contact_levels": list(CONTACT_LEVELS),
        "recorder": {
            "written": s.recorder.written,
            "dropped": s.recorder.dropped,
            "errors": s.recorder.errors,
            "backlog": s.recorder.backlog,
            "max_backlog": s.recorder.max_backlog,
            "storage_waits": s.recorder.waits,
        },
    }


def actuator_states(session: SessionView) -> list[dict]:
    """Each actuator's supervisor and safety (``GET /api/rig``'s ``actuators`` on a rig with several)."""
    run = session.runs.active
    run_sup = run.supervisors if run is not None and run.supervisors else {}
    limited = set(session.limited)
    out = []
    for a in session.description.layout.actuators:
        step = session.control.steps[a.name]
        active = session.outputs.supervisors.get(a.name)
        out.append({"name": a.name, "limb": a.limb, "side": a.side,
                    "manual_V": session.outputs.manual_V.get(a.name, 0.0),
                    "supervisor": {"active": active.describe() if active else None,
                                   "run": run_sup[a.name].describe() if run_sup.get(a.name) else None,
                                   "limiting": a.name in limited},
                    "T": step.last_T[0] if step.last_T else None, "R": step.last_R, "floor_V": step.floor_V,
                    "blind_ticks": step.blind_ticks})
    return out


def run_state(run: ActiveRun | None) -> dict | None:
    if run is None:
        return None
    out = {"id": run.id, "kind": run.kind, "n_samples": run.idx,
           "theta_source": run.params.get("theta_source") or "camera"}
    if run.plan is not None:   # from the moment the run is accepted: at 0 s until its first sample
        out["progress"] = run.plan.progress(run.last_t)
    return out

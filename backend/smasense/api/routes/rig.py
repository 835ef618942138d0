"""Rig routes: state, emergency stop, manual output, and the simulator's scenario and pushes."""

from fastapi import APIRouter, HTTPException, Request, status

from smasense.api.deps import SessionDep, Writer
from smasense.api.schemas import OutputCommand, RigState, SimFaults, SimPush, SimScenario
from smasense.errors import ParamError
from smasense.live.session import Session
from smasense.rig.base import SimControls

router = APIRouter(prefix="/api/rig", tags=["rig"])


def _sim(session: Session) -> SimControls:
    controls = session.rig.sim
    if controls is None:
        raise HTTPException(status.HTTP_409_CONFLICT, "this rig is real hardware: it has no plate to move, "
                            "pushes or faults to inject (those are the simulator's and the emulator's)")
    return controls


@router.get("", response_model=RigState, response_model_exclude_unset=True)
def rig_state(session: SessionDep, request: Request) -> dict:
    state = session.state()
    state["viewers"] = request.app.state.broadcaster.stats()
    state["stream"] = request.app.state.broadcaster.counters()
    settings = request.app.state.settings
    state["access"] = {"writes_need_token": settings.api_token is not None,
                       "viewing_needs_token": settings.api_token is not None and settings.token_for_viewing}
    if session.rig.sim is not None:
        state["sim"] = session.rig.sim.scenario()
    io_stats = getattr(session.rig, "io_stats", None)     # hardware rigs time their instruments
    if io_stats is not None:
        state["io"] = io_stats()
    return state


@router.post("/stop", dependencies=Writer)
def emergency_stop(session: SessionDep) -> dict:
    return session.emergency_stop()


@router.post("/output", dependencies=Writer)
def set_output(cmd: OutputCommand, session: SessionDep) -> dict:
    return {"voltage": session.command_voltage(cmd.voltage)}


@router.put("/sim", dependencies=Writer)
def set_scenario(scenario: SimScenario, session: SessionDep) -> dict:
    given = scenario.model_fields_set
    return _sim(session).set_scenario(plate_mm=scenario.plate_mm if "plate_mm" in given else ...,
                                      T_amb_C=scenario.T_amb_C, noise=scenario.noise)


@router.post("/sim/push", dependencies=Writer)
def push(cmd: SimPush, session: SessionDep) -> dict:
    rig = _sim(session)
    try:
        if cmd.mode == "pulse":
            rig.push(cmd.force_N, cmd.duration_s)
        else:
            rig.press(cmd.depth_mm, cmd.duration_s, cmd.stiffness_N_per_mm)
    except ValueError as exc:          # too many in progress (the simulator's, or the emulator's answer)
        raise ParamError("mode", str(exc)) from None
    return cmd.model_dump()


@router.put("/sim/faults", dependencies=Writer)
def set_faults(faults: SimFaults, session: SessionDep) -> dict:
    changes = {k: getattr(faults, k) for k in faults.model_fields_set}
    return _sim(session).set_faults(**changes)

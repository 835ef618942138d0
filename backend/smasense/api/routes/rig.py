"""Rig routes: state, emergency stop, manual output, and the simulator's scenario and pushes."""

from fastapi import APIRouter, HTTPException, Request, status

from smasense.api.deps import SessionDep, Writer
from smasense.api.schemas import (
    OutputCommand,
    ReflexRequest,
    ReflexState,
    RigState,
    SimFaults,
    SimPush,
    SimScenario,
)
from smasense.errors import ParamError
from smasense.experiments import requests
from smasense.live.session import Session
from smasense.rig.base import SimControls

router = APIRouter(prefix="/api/rig", tags=["rig"])
reflex_router = APIRouter(prefix="/api/reflex", tags=["reflex"])


@reflex_router.get("", response_model=ReflexState)
def reflex_state(session: SessionDep) -> dict:
    return session.outputs.reflex_state()


@reflex_router.post("", response_model=ReflexState, dependencies=Writer)
def arm_reflex(body: ReflexRequest, session: SessionDep) -> dict:
    """The contact reflex: while the limb's ``F_hat`` exceeds ``limit_N`` its heating is at the floor."""
    return requests.arm_reflex(session, **body.model_dump())


@reflex_router.delete("", response_model=ReflexState, dependencies=Writer)
def release_reflex(session: SessionDep, limb: str | None = None) -> dict:
    """Disarm the reflex of ``limb`` (default: every limb's)."""
    return requests.release_reflex(session, limb)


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
    board = getattr(session.rig, "status", None)          # a board rig: its duties, trips, lost and garbled lines
    if board is not None:
        state["board"] = board()
    return state


@router.post("/stop", dependencies=Writer)
def emergency_stop(session: SessionDep) -> dict:
    return session.emergency_stop()


@router.post("/output", dependencies=Writer)
def set_output(cmd: OutputCommand, session: SessionDep) -> dict:
    if cmd.duty is not None:
        duty = session.outputs.command_duty(cmd.duty)
        return {"duty": duty, "voltage": dict(session.outputs.manual_V)}
    assert cmd.voltage is not None
    return {"voltage": session.outputs.command_voltage(cmd.voltage)}


@router.put("/sim", dependencies=Writer)
def set_scenario(scenario: SimScenario, session: SessionDep) -> dict:
    given = scenario.model_fields_set
    try:                               # the rig checks the limb, side and place (its only limb may go unnamed)
        return _sim(session).set_scenario(plate_mm=scenario.plate_mm if "plate_mm" in given else ...,
                                          T_amb_C=scenario.T_amb_C, noise=scenario.noise, limb=scenario.limb,
                                          side=scenario.side,
                                          plate_at_mm=scenario.plate_at_mm if "plate_at_mm" in given else ...)
    except ParamError:                 # the rig named the field (a plate beyond the limb: plate_at_mm)
        raise
    except ValueError as exc:
        raise ParamError("limb", str(exc)) from None


@router.post("/sim/push", dependencies=Writer)
def push(cmd: SimPush, session: SessionDep) -> dict:
    rig = _sim(session)
    try:                               # the rig checks the limb, side and place (at_mm)
        if cmd.mode == "pulse":
            assert cmd.force_N is not None                   # SimPush's validator: a pulse has its force
            rig.push(cmd.force_N, cmd.duration_s, limb=cmd.limb, at_mm=cmd.at_mm)
        else:
            assert cmd.depth_mm is not None                  # ... and a pad its depth
            rig.press(cmd.depth_mm, cmd.duration_s, cmd.stiffness_N_per_mm, limb=cmd.limb,
                      side=cmd.side, at_mm=cmd.at_mm)
    except ParamError:                 # the rig named the field (beyond the limb: at_mm)
        raise
    except ValueError as exc:          # too many in progress (the simulator's, or the emulator's answer)
        raise ParamError("mode", str(exc)) from None
    return cmd.model_dump()


@router.put("/sim/faults", dependencies=Writer)
def set_faults(faults: SimFaults, session: SessionDep) -> dict:
    changes = {k: getattr(faults, k) for k in faults.model_fields_set}
    try:                               # the rig checks the names (its only actuator and limb may go unnamed)
        return _sim(session).set_faults(**changes)
    except ValueError as exc:
        raise ParamError("faults", str(exc)) from None

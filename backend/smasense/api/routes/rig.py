"""Rig routes: state, emergency stop, manual output, and the simulator's scenario and pushes."""

from dataclasses import asdict

from fastapi import APIRouter, HTTPException, Request, status

from ...rig.sim import SimulatedRig, sim_controls
from ...session import Session
from ..deps import SessionDep, Writer
from ..schemas import OutputCommand, SimFaults, SimPush, SimScenario

router = APIRouter(prefix="/api/rig", tags=["rig"])


def _sim(session: Session) -> SimulatedRig:
    rig = sim_controls(session.rig)
    if rig is None:
        raise HTTPException(status.HTTP_409_CONFLICT, "the rig is not the simulator")
    return rig


@router.get("")
def rig_state(session: SessionDep, request: Request) -> dict:
    state = session.state()
    state["viewers"] = request.app.state.broadcaster.stats()
    state["stream"] = request.app.state.broadcaster.counters()
    rig = sim_controls(session.rig)
    if rig is not None:
        state["sim"] = {"plate_mm": rig.plate_mm, "T_amb_C": rig.T_amb_C, "noise": rig.noise.enabled,
                        "speed": getattr(rig.clock, "speed", None), "faults": asdict(rig.faults)}
    return state


@router.post("/stop", dependencies=Writer)
def emergency_stop(session: SessionDep) -> dict:
    return session.emergency_stop()


@router.post("/output", dependencies=Writer)
def set_output(cmd: OutputCommand, session: SessionDep) -> dict:
    return {"voltage": session.command_voltage(cmd.voltage)}


@router.put("/sim", dependencies=Writer)
def set_scenario(scenario: SimScenario, session: SessionDep) -> dict:
    rig = _sim(session)
    given = scenario.model_fields_set
    rig.set_scenario(plate_mm=scenario.plate_mm if "plate_mm" in given else ...,
                     T_amb_C=scenario.T_amb_C, noise=scenario.noise)
    return {"plate_mm": rig.plate_mm, "T_amb_C": rig.T_amb_C, "noise": rig.noise.enabled}


@router.post("/sim/push", dependencies=Writer)
def push(cmd: SimPush, session: SessionDep) -> dict:
    rig = _sim(session)
    if cmd.mode == "pulse":
        rig.push(cmd.force_N, cmd.duration_s)
    else:
        rig.press(cmd.depth_mm, cmd.duration_s, cmd.stiffness_N_per_mm)
    return cmd.model_dump()


@router.put("/sim/faults", dependencies=Writer)
def set_faults(faults: SimFaults, session: SessionDep) -> dict:
    changes = {k: getattr(faults, k) for k in faults.model_fields_set}
    return asdict(_sim(session).set_faults(**changes))

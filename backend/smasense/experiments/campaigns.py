"""Campaigns: a queued grid of babbling runs (the paper's plate distance x T_max contact dataset).

On the simulated rig the campaign moves the plate itself; on hardware it waits, before each run
whose plate distance differs from the last, for the operator to move the plate and confirm.
"""

from __future__ import annotations

import itertools
import logging
import threading
from dataclasses import dataclass, field

from smasense import limits
from smasense.errors import CampaignNotFound, ParamError, RunConflict
from smasense.experiments.requests import prepare_babbling, start_experiment
from smasense.lifecycle import CampaignStatus, RunStatus
from smasense.live.session import Session

log = logging.getLogger(__name__)


@dataclass
class Campaign:
    id: int
    grid: list[dict]
    params: dict
    status: CampaignStatus = CampaignStatus.RUNNING
    index: int = 0
    run_ids: list[int] = field(default_factory=list)
    reason: str | None = None
    confirmed: threading.Event = field(default_factory=threading.Event)
    stop: threading.Event = field(default_factory=threading.Event)
    limb: str = ""                     # the limb that faces the plates and babbles
    side: int = 1                      # the side of it the plates are on (where its coils bend it)
    plate_at_mm: float | None = None   # where the plates touch the limb, from its base (None: the tip)

    def move(self, to: CampaignStatus, reason: str | None = None) -> None:
        """Change state by the transition table (IllegalTransition otherwise)."""
        self.status = self.status.check(to)
        self.reason = reason

    def public(self) -> dict:
        return {"id": self.id, "status": self.status.value, "index": self.index, "n_runs": len(self.grid),
                "grid": self.grid, "params": self.params, "run_ids": self.run_ids, "reason": self.reason,
                "current": self.grid[self.index] if self.index < len(self.grid) else None,
                "limb": self.limb, "side": self.side,
                **({"plate_at_mm": self.plate_at_mm} if self.plate_at_mm is not None else {})}


class Campaigns:
    def __init__(self, session: Session) -> None:
        self.session = session
        self._all: dict[int, Campaign] = {}
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    def create(self, plates_mm: list[float], T_maxes: list[float], params: dict, *, limb: str | None = None,
               side: int = 1, plate_at_mm: float | None = None) -> dict:
        """Queue the grid plates x T_maxes of babbling runs sharing ``params``, each checked before any starts.
        The campaign is of one ``limb`` (the only one may be left out): the plates face its ``side`` and it
        alone babbles; the campaign places each plate itself."""
        limb = self._limb(limb, side)
        if "plate_mm" in params:
            raise ParamError("params.plate_mm", "the campaign places the plate itself (its plate_mm, limb and side)")
        params = params | {"limbs": [limb]}
        with self._lock:
            if any(not c.status.final for c in self._all.values()):
                raise RunConflict("a campaign is already running")
            if self.session.runs.active is not None:
                raise RunConflict(f"run {self.session.runs.active.id} is running")
            grid = [{"plate_mm": p, "T_max": t} for p in plates_mm for t in T_maxes]
            if len(grid) > limits.MAX_CAMPAIGN_RUNS:
                raise ParamError("T_max", f"{len(grid)} runs (plates x T_max): at most {limits.MAX_CAMPAIGN_RUNS}")
            # check every cell's parameters before anything moves
            for cell in grid:
                prepare_babbling(self.session, params | {"T_max": cell["T_max"]})
            self._place(plates_mm[0], limb, side, plate_at_mm)
            campaign = Campaign(next(self._ids), grid, params, limb=limb, side=side, plate_at_mm=plate_at_mm)
            self._all[campaign.id] = campaign
            self._thread = threading.Thread(target=self._run, args=(campaign,), name=f"smasense-campaign-{campaign.id}",
                                            daemon=True)
            self._thread.start()
            return campaign.public()

    def _place(self, plate_mm: float, limb: str, side: int, plate_at_mm: float | None) -> None:
        """The first plate, where it touches the limb (None: its tip), on a simulated or emulated rig: checked,
        and set, before any run starts (a plate beyond the limb is a 422, not a failed campaign)."""
        sim = self.session.rig.sim
        if sim is None:
            return
        try:
            sim.set_scenario(plate_mm=plate_mm, limb=limb, side=side, plate_at_mm=plate_at_mm)
        except ParamError:
            raise
        except ValueError as exc:
            raise ParamError("plate_at_mm", str(exc)) from None

    def _limb(self, limb: str | None, side: int) -> str:
        """The campaign's limb (the only one may go unnamed), with a coil that bends it toward ``side``."""
        layout = self.session.description.layout
        names = [x.name for x in layout.limbs]
        if limb is None:
            if len(names) > 1:
                raise ParamError("limb", f"this rig has several limbs: name the campaign's ({names})")
            limb = names[0]
        if limb not in names:
            raise ParamError("limb", f"no limb {limb!r}; this rig has {names}")
        if side not in layout.sides(limb):
            raise ParamError("side", f"{limb} has no coil on side {side:+d}: it never bends toward a plate there")
        return limb

    def get(self, campaign_id: int) -> Campaign:
        try:
            return self._all[campaign_id]
        except KeyError:
            raise CampaignNotFound(f"campaign {campaign_id} not found") from None

    def list(self) -> list[dict]:
        return [c.public() for c in sorted(self._all.values(), key=lambda c: -c.id)]

    def confirm(self, campaign_id: int) -> dict:
        c = self.get(campaign_id)
        c.confirmed.set()
        return c.public()

    def stop(self, campaign_id: int) -> dict:
        c = self.get(campaign_id)
        c.stop.set()
        c.confirmed.set()
        run = self.session.runs.active
        if run is not None and run.id in c.run_ids:
            self.session.runs.stop(run.id, reason=f"campaign {c.id} stopped")
        if self._thread:
            self._thread.join(timeout=10)
        return c.public()

    def close(self) -> None:
        """Server shutdown: the current run ends ``stopped``, nothing further starts."""
        for c in self._all.values():
            c.stop.set()
            c.confirmed.set()
            run = self.session.runs.active
            if run is not None and run.id in c.run_ids:
                self.session.runs.stop(run.id, status=RunStatus.STOPPED, reason="server shut down during the campaign")
        if self._thread:
            self._thread.join(timeout=10)

    def _run(self, c: Campaign) -> None:
        session = self.session
        sim = session.rig.sim
        last_plate = None
        try:
            for index, cell in enumerate(c.grid):
                c.index = index
                if c.stop.is_set():
                    break
                params = c.params | {"T_max": cell["T_max"]}
                if sim is not None:
                    sim.set_scenario(plate_mm=cell["plate_mm"], limb=c.limb, side=c.side, plate_at_mm=c.plate_at_mm)
                elif cell["plate_mm"] != last_plate:
                    c.move(CampaignStatus.WAITING_OPERATOR)
                    c.confirmed.clear()
                    session.broadcaster.event("campaign_waiting", campaign_id=c.id, plate_mm=cell["plate_mm"],
                                              message=f"move the plate to {cell['plate_mm']} mm and confirm")
                    c.confirmed.wait()
                    if c.stop.is_set():
                        break
                    c.move(CampaignStatus.RUNNING)
                last_plate = cell["plate_mm"]
                run = start_experiment(session, "babbling", params)
                where = {"plate_limb": c.limb, "plate_side": c.side}
                if c.plate_at_mm is not None:
                    where["plate_at_mm"] = c.plate_at_mm
                session.storage.update_run(
                    run["id"], params=run["params"] | {"campaign_id": c.id, "plate_mm": cell["plate_mm"], **where}
                )
                c.run_ids.append(run["id"])
                session.broadcaster.event("campaign_progress", campaign_id=c.id, index=c.index, n_runs=len(c.grid),
                                          run_id=run["id"], **cell)
                session.runs.wait_closed(run["id"])
                ended = session.storage.get_run(run["id"])
                if ended["status"] != RunStatus.COMPLETED:
                    c.move(CampaignStatus.STOPPED if c.stop.is_set() else CampaignStatus.FAILED,
                           f"run {run['id']} {ended['status']}: {ended['end_reason']}")
                    return
            if c.stop.is_set():
                c.move(CampaignStatus.STOPPED, "stopped by user")
            else:
                c.index = len(c.grid)
                c.move(CampaignStatus.COMPLETED)
        except (ParamError, RunConflict) as exc:
            log.warning("campaign %d stopped: %s", c.id, exc)
            c.move(CampaignStatus.FAILED, str(exc))
        except Exception as exc:       # a failed campaign says why; the loop itself is unaffected
            log.exception("campaign %d failed", c.id)
            if not c.status.final:
                c.move(CampaignStatus.FAILED, str(exc))
        finally:
            session.broadcaster.event("campaign_ended", campaign_id=c.id, status=c.status.value, reason=c.reason)

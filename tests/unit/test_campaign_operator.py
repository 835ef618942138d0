"""On hardware a campaign waits for the operator to move the plate and confirm."""

from smasense.experiments.campaigns import Campaigns
from smasense.live.broadcast import Broadcaster
from smasense.live.session import Session
from smasense.rig.base import SimClock
from smasense.rig.sim import SimulatedRig
from smasense.storage import Storage
from tests.waiting import wait_for


class BenchRig:
    """Stands in for a hardware rig: the same protocol, not the simulator class (no plate control)."""

    sim = None                      # a real bench offers no simulator controls

    def __init__(self) -> None:
        self._sim = SimulatedRig(seed=1, clock=SimClock(400.0))
        self.clock = self._sim.clock

    def describe(self):
        return self._sim.describe()

    def apply(self, v):
        self._sim.apply(v)

    def read(self):
        return self._sim.read()

    def close(self):
        self._sim.close()


def test_campaign_waits_for_the_operator_before_each_plate_move(tmp_path):
    storage = Storage(f"sqlite:///{tmp_path / 'c.db'}")
    session = Session(BenchRig(), storage, Broadcaster())
    session.start()
    campaigns = Campaigns(session)
    try:
        tm = {"a1": 0.998, "a2": 0.1, "a3": -0.02, "dt_s": 0.05}
        c = campaigns.create([20, 30], [90, 100], {"thermal_model": tm, "hold_s": 5, "n_setpoints": 1})
        camp = campaigns.get(c["id"])
        wait_for(lambda: camp.status == "waiting_operator", "the operator prompt")
        ticks = session.ticks
        wait_for(lambda: session.ticks >= ticks + 10, "ten ticks of waiting")
        assert camp.run_ids == [], "nothing runs until the operator confirms"
        campaigns.confirm(camp.id)
        wait_for(lambda: len(camp.run_ids) == 2 and camp.status == "waiting_operator", "the second prompt")
        assert camp.grid[camp.index] == {"plate_mm": 30, "T_max": 90}
        campaigns.confirm(camp.id)
        wait_for(lambda: camp.status == "completed", "the campaign to complete")
        assert len(camp.run_ids) == 4
        assert [storage.get_run(r)["status"] for r in camp.run_ids] == ["completed"] * 4
    finally:
        campaigns.close()
        session.close()
        storage.close()

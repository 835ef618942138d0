"""Campaigns: the paper's plate x T_max grid, queued through REST on the simulated rig."""

from tests.waiting import wait_for


def test_campaign_runs_the_grid_setting_the_plate_and_stops_cleanly(start_server):
    srv = start_server(args=["--sim-speed", "200", "--seed", "31"])
    with srv.client() as c:
        tm = {"a1": 0.998, "a2": 0.1, "a3": -0.02, "dt_s": 0.05}
        bad = c.post("/api/campaigns", json={"plate_mm": [20], "T_max": [170], "params": {"thermal_model": tm}})
        assert bad.status_code == 422
        camp = c.post("/api/campaigns", json={"plate_mm": [20, 40], "T_max": [85, 115],
                                              "params": {"thermal_model": tm, "setpoints": [35, 15], "hold_s": 80}})
        assert camp.status_code == 201, camp.text
        camp = camp.json()
        assert camp["n_runs"] == 4 and camp["grid"][1] == {"plate_mm": 20, "T_max": 115}
        assert c.post("/api/campaigns", json={"params": {"thermal_model": tm}}).status_code == 409
        done = wait_for(lambda: (g := c.get(f"/api/campaigns/{camp['id']}").json())["status"] != "running" and g,
                        "the campaign to end", timeout_s=60, poll_s=0.2)
        assert done["status"] == "completed", done["reason"]
        runs = [c.get(f"/api/runs/{rid}").json() for rid in done["run_ids"]]
        assert [(r["params"]["plate_mm"], r["params"]["T_max"]) for r in runs] == [
            (20, 85),
            (20, 115),
            (40, 85),
            (40, 115),
        ]
        assert all(r["status"] == "completed" and r["params"]["campaign_id"] == camp["id"] for r in runs)
        # the plate was really there: a 20 mm plate stops the limb near its contact angle
        hot = c.get(f"/api/runs/{runs[1]['id']}/samples?format=json").json()["rows"]
        assert max(r["F_ext"] for r in hot if r["F_ext"] is not None) > 0.02

        # a second campaign, stopped half way: the current run ends 'stopped', nothing else starts
        long = c.post("/api/campaigns", json={"plate_mm": [30, 50], "T_max": [100],
                                              "params": {"thermal_model": tm, "n_setpoints": 3, "hold_s": 600}}).json()
        wait_for(lambda: c.get(f"/api/campaigns/{long['id']}").json()["run_ids"] and c.get("/api/rig").json()["run"],
                 "its first run recording")        # (an event could come before we listen)
        stopped = c.post(f"/api/campaigns/{long['id']}/stop").json()
        assert stopped["status"] == "stopped" and len(stopped["run_ids"]) == 1
        assert c.get(f"/api/runs/{stopped['run_ids'][0]}").json()["status"] == "stopped"
        assert c.get("/api/rig").json()["run"] is None


def test_a_campaign_places_its_plates_at_mid_limb(start_server):
    """docs/physics.md 11: the plates touch the limb at plate_at_mm from its base; each run records where, and a
    plate 8 mm from the mid-limb point is met and pressed."""
    srv = start_server(args=["--sim-speed", "200", "--seed", "32"])
    with srv.client() as c:
        tm = {"a1": 0.998, "a2": 0.1, "a3": -0.02, "dt_s": 0.05}
        bad = c.post("/api/campaigns", json={"plate_mm": [8], "T_max": [115], "plate_at_mm": 400.0,
                                             "params": {"thermal_model": tm}})
        assert bad.status_code == 422 and "plate_at_mm" in bad.text
        camp = c.post("/api/campaigns", json={"plate_mm": [8], "T_max": [115], "plate_at_mm": 52.5,
                                              "params": {"thermal_model": tm, "setpoints": [40], "hold_s": 90}}).json()
        assert camp["plate_at_mm"] == 52.5 and c.get("/api/rig").json()["sim"]["plates"]["limb"]["at_mm"] == 52.5
        done = wait_for(lambda: (g := c.get(f"/api/campaigns/{camp['id']}").json())["status"] != "running" and g,
                        "the campaign to end", timeout_s=60, poll_s=0.2)
        assert done["status"] == "completed", done["reason"]
        run = c.get(f"/api/runs/{done['run_ids'][0]}").json()
        assert run["params"]["plate_at_mm"] == 52.5
        rows = c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]
        assert max(r["F_ext"] for r in rows if r["F_ext"] is not None) > 0.02
        # the next campaign without it puts the plates back at the tip
        c.post("/api/campaigns", json={"plate_mm": [30], "T_max": [100], "params": {"thermal_model": tm, "hold_s": 5,
                                                                                     "setpoints": [10]}})
        assert "at_mm" not in c.get("/api/rig").json()["sim"]["plates"]["limb"]

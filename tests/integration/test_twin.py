"""The twin of the group's rig (docs/twin.md): the logger's duty as its input, the thermocouple's junction
as a node of its own, identification on the lab's recordings, and replay."""

from __future__ import annotations

import csv
import hashlib
import json
import tomllib

import numpy as np
import pytest

from smasense.errors import DatasetError, ParamError
from smasense.rig.base import SimClock
from smasense.rig.sim import SimParams, load_params
from smasense.rig.sim.rig import built_in
from tests.forkserver import run_cli
from tests.waiting import job_result

from ..conftest import ez_mapping

JUNCTION = {"junction_C_J_K": 0.5, "junction_G_wire_W_K": 0.01, "junction_G_amb_W_K": 0.03, "h_W_m2K": 250.0}


def _file(ezloophw_files, stamp: str):
    (path,) = [p for p in ezloophw_files if stamp in p.name]
    return path


def test_a_junction_node_reads_slower_than_the_wire_it_sits_beside():
    """The recordings' signature: force follows a fast wire, the reading a slow junction, which keeps
    rising after the power falls. With the node the wire has cooled most of the way back while the
    reading is still near its peak; without it (the datasheet twin) the reading is a 2.6 s lag of the wire."""
    def pulse(params: SimParams):
        rig = built_in("sim", params, seed=0, clock=SimClock(None))
        rig.set_scenario(noise=False)
        rig.apply(3.0)
        rig.clock.sleep_until(8.0)
        rig.read()
        rig.apply(0.0)
        wire, tc = [], []
        for k in range(1, 101):
            rig.clock.sleep_until(8.0 + 0.1 * k)
            rig.read()
            wire.append(rig.coil().T_w)
            tc.append(rig.coil().T_tc)
        return np.array(wire), np.array(tc), rig.coil().T_junction

    wire, tc, T_j = pulse(SimParams(**JUNCTION))
    assert np.isfinite(T_j)
    assert np.argmax(tc) > 10, "the reading peaks over a second after power-off"
    k5 = 49                                                     # 5 s after power-off
    assert (wire[k5] - 25.0) < 0.2 * (wire[0] - 25.0), "the wire is most of the way back to the room"
    assert (tc[k5] - 25.0) > 0.6 * (tc.max() - 25.0), "the reading is still near its peak"
    wire0, tc0, T_j0 = pulse(SimParams())
    assert np.isnan(T_j0) and np.argmax(tc0) < np.argmax(tc)


def test_a_junction_needs_a_conductance_and_start_at_takes_only_a_martensite_start():
    with pytest.raises(ValueError, match="needs a conductance"):
        SimParams(junction_C_J_K=1.0)
    rig = built_in("sim:two-limbs", seed=0, clock=SimClock(None))
    rig.start_at({"limb0_fwd": 31.0})
    assert rig.coil("limb0_fwd").T_tc == 31.0 and rig.coil("limb0_rev").T_tc == 25.0
    with pytest.raises(ParamError, match="austenite start"):
        rig.start_at({"limb0_fwd": 95.0})
    with pytest.raises(ParamError):
        rig.start_at({"nope": 30.0})
    assert rig.coil("limb0_fwd").T_tc == 31.0, "a refused start changes nothing"


def test_a_recording_reads_as_the_twin_sees_it(ezloophw_files, tmp_path):
    from smasense.twin.recording import load

    rec = load(_file(ezloophw_files, "103831"))               # limb0_fwd heated
    assert rec.driven() == ["limb0_fwd"]
    assert rec.sha256 == hashlib.sha256(_file(ezloophw_files, "103831").read_bytes()).hexdigest()
    assert np.nanmax(rec.theta["limb0"]) > 15, "a fwd coil bends its limb toward positive angles in the twin"
    assert abs(np.nanmedian(rec.theta["limb1"])) < 2, "the other limb stays at its rest angle"
    assert 20 < rec.T_amb_C < 23
    bad = tmp_path / "x.csv"
    bad.write_text("t,T\n0,25\n")
    with pytest.raises(DatasetError, match="not an ezloophw"):
        load(bad)


def test_duty_drives_the_twin_and_the_drive_gain_scales_its_power(ezloophw_files):
    from smasense.twin.recording import load
    from smasense.twin.replay import Twin, replay

    rec = load(_file(ezloophw_files, "103045"))               # limb0_rev heated twice
    cold = replay(rec, Twin(drive_V=0.0))
    # no drive, no heat: the coil stays at its start but for the little its warmer neighbours pass it
    # through the silicone (the other coils start 0.2-2 degC over it; cross_conductance_W_K)
    assert np.ptp(cold["T.limb0_rev"]) < 0.02
    weak, strong = replay(rec, Twin(drive_V=5.0)), replay(rec, Twin(drive_V=9.0))
    rise = {k: s["T.limb0_rev"].max() - rec.T_amb_C for k, s in (("weak", weak), ("strong", strong))}
    assert rise["strong"] > 2.0 * rise["weak"], rise          # power goes as V_s^2: (9/5)^2 = 3.2
    assert strong["T.limb0_fwd"].max() - rec.T_amb_C < 0.05 * rise["strong"], "only the driven coil heats"
    assert strong["theta.limb0"].min() < -3.0, "the rev coil bends its limb toward negative angles"


def test_twin_fit_writes_values_uncertainties_and_provenance_and_beats_the_datasheet(ezloophw_files, tmp_path):
    """A small fit (one start, a few evaluations) on one file: the twin's own residual falls below the
    datasheet twin's on it, and the TOML holds what docs/twin.md says it does, read back by --sim-params."""
    from smasense.twin import files, identify
    from smasense.twin.recording import load
    from smasense.twin.replay import Twin

    path = _file(ezloophw_files, "103045")
    out = tmp_path / "twin.toml"
    r = run_cli(["twin", "fit", str(path), "--out", str(out), "--starts", "1", "--workers", "1", "--max-evaluations",
                 "6"], timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    twin, record = files.read(out)
    assert record["files"] == [{"name": path.name, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}]
    assert set(record["values"]) == set(identify.NAMES)
    for name, v in record["values"].items():
        assert v["lo"] <= v["value"] <= v["hi"] and v["source"], name
        assert name in record["at_bound"] or v["std"] > 0, name
    assert record["residuals"][path.name]["T_rms_C"] >= 0 and record["code"]
    # how the one start ended: at its 6 evaluations, not converged, and the spread of one start is its point
    (start,) = record["by_start"]
    assert (start["evaluations"], start["converged"], start["stopped_by"]) == (6, False, "max evaluations")
    assert record["converged_starts"] == 0 and record["best_starts"] == 1
    assert all(v["best_starts_lo"] == v["best_starts_hi"] == v["value"] for v in record["values"].values())
    # --sim-params reads the twin's [params], its supply raised to the steady voltage of the recording's largest duty
    assert record.get("values") and twin.drive_V > 0
    duty_max = tomllib.loads(out.read_text())["drive"]["duty_max"]
    assert duty_max == pytest.approx(0.35)                  # the logger's largest duty in 103045
    envelope = twin.drive_V * duty_max ** 0.5
    assert load_params(out) == twin.params.model_copy(update={"V_max_V": max(twin.params.V_max_V, envelope)})
    rec = load(path)
    fitted = float(np.sum(identify.residuals(rec, twin) ** 2))
    datasheet = float(np.sum(identify.residuals(rec, Twin()) ** 2))
    assert fitted < 0.8 * datasheet, (fitted, datasheet)


def test_twin_replay_writes_the_importers_columns_in_the_loggers_convention(ezloophw_files, tmp_path):
    from smasense.twin.recording import load

    path = _file(ezloophw_files, "105056")
    out = tmp_path / "replay.csv"
    r = run_cli(["twin", "replay", str(path), "--out", str(out)], timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = list(csv.DictReader(open(out)))
    rec = load(path)
    assert len(rows) == len(rec.t)
    assert list(rows[0]) == ["t", "T.limb0_fwd", "T.limb0_rev", "T.limb1_fwd", "T.limb1_rev", "theta.limb0",
                             "theta.limb1"]
    assert float(rows[0]["theta.limb1"]) == pytest.approx(rec.theta_rest["limb1"], abs=1e-3), "from the file's rest"
    assert float(rows[0]["T.limb1_fwd"]) == pytest.approx(rec.T_start["limb1_fwd"], abs=0.01)
    bad = run_cli(["twin", "replay", str(path), "--out", str(out), "--params", str(tmp_path / "missing.toml")],
                   timeout=120)
    assert bad.returncode == 2 and "--params" in bad.stderr


def test_the_twin_fits_over_rest_on_stored_runs_and_refuses_a_run_of_another_rig(start_server, ezloophw_files):
    import httpx

    from smasense.twin import files

    srv = start_server()
    path = _file(ezloophw_files, "105056")
    with srv.client(timeout=httpx.Timeout(20, read=None)) as c:      # the reply is the event: the fit's own time
        run = c.post("/api/datasets", files={"file": (path.name, path.read_bytes())})
        assert run.status_code == 201, run.text
        run = run.json()
        r = c.post("/api/twin/fit", json={"run_ids": [run["id"]], "starts": 1, "max_evaluations": 3})
        job = job_result(c, r)
        assert job["status"] == "completed" and (job["progress"]["done"], job["progress"]["total"]) == (1, 1)
        body = job["result"]
        assert body["runs"][0]["run_id"] == run["id"] and len(body["runs"][0]["sha256"]) == 64
        twin, record = files.loads(body["toml"])
        assert record["values"]["drive_V"]["value"] == pytest.approx(body["values"]["drive_V"])
        assert twin.drive_V == pytest.approx(body["values"]["drive_V"])
        one = c.post("/api/datasets", files={"file": (path.name, path.read_bytes())},      # one coil of it
                     data={"mapping": json.dumps(ez_mapping("limb1_fwd"))})
        assert one.status_code == 201, one.text
        bad = c.post("/api/twin/fit", json={"run_ids": [one.json()["id"]], "starts": 1, "max_evaluations": 1})
        assert bad.status_code == 422 and bad.json()["field"] == "run_ids", bad.text
        assert c.post("/api/twin/fit", json={"run_ids": [run["id"]], "starts": 0}).status_code == 422


def test_each_coils_junction_takes_its_own_share_of_its_wires_heat():
    """Thermocouples are placed by hand: a coil's junction scale moves its reading alone, and a scale
    for a coil the layout lacks is refused."""
    from smasense.rig.sim.kernel import CouplingParams
    from smasense.rig.sim.rig import LIMB_LENGTHS_MM

    def reading(scale):
        q = CouplingParams(limb_L_mm=LIMB_LENGTHS_MM["sim:two-limbs"], junction_G_wire_scale=scale)
        rig = built_in("sim:two-limbs", SimParams(**JUNCTION), q, seed=0, clock=SimClock(None))
        rig.set_scenario(noise=False)
        rig.apply({"limb0_fwd": 3.0, "limb1_fwd": 3.0})
        rig.clock.sleep_until(10.0)
        rig.read()
        return rig.coil("limb0_fwd").T_tc, rig.coil("limb1_fwd").T_tc

    same, scaled = reading(None), reading({"limb1_fwd": 3.0})
    assert scaled[0] == pytest.approx(same[0], abs=0.05) and scaled[1] > same[1] + 2.0, (same, scaled)
    with pytest.raises(ValueError, match="not a coil"):
        built_in("sim:two-limbs", coupling=CouplingParams(limb_L_mm=(94.0, 94.0), junction_G_wire_scale={"x": 1.0}),
                 seed=0, clock=SimClock(None))


def test_a_twins_file_gives_the_rig_it_was_identified_on_its_coupling_and_others_only_what_names_nothing(tmp_path):
    """``--sim-params twin.toml`` on ``serve`` and ``emulate``: the two-limb rig takes the twin's per-coil
    junction scales and limb lengths; the pair takes only its pretension (its coils have other names)."""
    from smasense.config import Settings
    from smasense.rig import factory
    from smasense.rig.sim import physics as ph
    from smasense.rig.sim.rig import load_coupling

    twin = tmp_path / "twin.toml"
    twin.write_text(
        '[params]\n"junction_C_J_K" = 0.5\n"junction_G_wire_W_K" = 0.01\n"junction_G_amb_W_K" = 0.03\n\n'
        '[coupling]\n"pretension_N" = 0.7\n"limb_L_mm" = [94.0, 94.0]\n'
        '"junction_G_wire_scale" = { "limb1_fwd" = 3.0 }\n\n'
        '[identification]\n"rig" = "sim:two-limbs"\n')
    rig = factory.build_rig(Settings(rig="sim:two-limbs", sim_params=str(twin)))
    G = {a: float(rig.K[k, ph.K_GWJ]) for k, a in enumerate(rig.names)}
    assert G["limb1_fwd"] == pytest.approx(3.0 * G["limb0_fwd"]) and G["limb0_fwd"] == pytest.approx(0.01)
    assert rig.coupling.pretension_N == 0.7
    pair = load_coupling(twin, "sim:pair")
    assert pair is not None and pair.pretension_N == 0.7 and pair.junction_G_wire_scale is None
    assert pair.limb_L_mm is None
    flat = tmp_path / "flat.toml"
    flat.write_text("h_W_m2K = 60.0\n")
    assert load_coupling(flat, "sim:two-limbs") is None


@pytest.mark.parametrize("args,says", [
    (["--out", "{tmp}/missing/twin.toml"], "--out: {tmp}/missing is not a directory"),
    (["--out", "{tmp}"], "is a directory"),
    (["--out", "{tmp}/t.toml", "--max-evaluations", "0"], "--max-evaluations: 0 must be in 1..100000"),
    (["--out", "{tmp}/t.toml", "--starts", "0"], "--starts: 0 must be in 1..64"),
    (["--out", "{tmp}/t.toml", "--starts", "-3"], "--starts: -3 must be in 1..64"),
])
def test_twin_fit_refuses_what_it_cannot_do_before_the_work(ezloophw_files, tmp_path, args, says):
    r = run_cli(["twin", "fit", str(ezloophw_files[0]), *[a.format(tmp=tmp_path) for a in args]], timeout=120)
    assert r.returncode == 2 and says.format(tmp=tmp_path) in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == [], "nothing written"


def test_twin_check_on_one_file_says_why_nothing_is_identified_and_writes_json_a_browser_reads(ezloophw_files,
                                                                                               tmp_path):
    out = tmp_path / "check.json"
    r = run_cli(["twin", "check", str(ezloophw_files[0]), "--out", str(out)], timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "leaving one file out needs two files or more" in r.stderr
    for text in (r.stdout, out.read_text()):
        assert "NaN" not in text and "Infinity" not in text
    (row,) = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    assert row["fitted_on"] == [] and row["identified"] is None and row["datasheet"]["T_rms_C"] > 0


def test_the_best_starts_spread_says_how_far_the_data_pin_each_value_beyond_one_starts_interval():
    from smasense.twin import identify

    base = {n: f.start for n, f in zip(identify.NAMES, identify.FREE)}
    runs = (identify.Start(100.0, 40, 2, base | {"h_W_m2K": 40.0}),
            identify.Start(104.0, 60, 0, base | {"h_W_m2K": 90.0}),        # within 5 % of the best: one of them
            identify.Start(120.0, 12, 3, base | {"h_W_m2K": 300.0}))       # 20 % above: not
    fit = identify.Fit(base | {"h_W_m2K": 40.0}, dict.fromkeys(identify.NAMES), [], {}, 100.0, 112, 3, [],
                       runs=runs)
    assert [s.cost for s in fit.best_starts] == [100.0, 104.0]
    assert fit.spread()["h_W_m2K"] == (40.0, 90.0) and fit.spread()["drive_V"] == (base["drive_V"],) * 2
    assert [s.public()["stopped_by"] for s in runs] == ["ftol", "max evaluations", "xtol"]
    assert [s.converged for s in runs] == [True, False, True]


def test_a_powell_start_is_recorded_as_the_least_squares_ones_are(ezloophw_files):
    """The derivative-free search (--method powell): within its budget, its end point's cost below its start's,
    its local interval from the Jacobian at that point, and its ending said (stopped at the budget here)."""
    from smasense.twin import identify
    from smasense.twin.recording import load

    rec = load(_file(ezloophw_files, "103045"))
    first = {f.name: f.start for f in identify.FREE}
    fit = identify.fit([rec], start_values=[first], max_nfev=40, workers=1, method="powell")
    (start,) = fit.runs
    assert start.nfev <= 40 + 2 * len(identify.FREE) and not start.converged          # Powell may overrun a line
    assert start.public()["stopped_by"] == "max evaluations" and fit.method == "powell"
    start_cost = 0.5 * float(np.sum(identify.residuals(rec, identify.twin_of(first)) ** 2))
    assert fit.cost < start_cost
    assert any(sd is not None and sd > 0 for sd in fit.std.values())
    with pytest.raises(ValueError, match="no method 'newton'"):
        identify.fit([rec], method="newton")

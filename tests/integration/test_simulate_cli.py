"""`smasense simulate` writes a dataset without a server, deterministically."""

import csv
import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from smasense.columns import COLUMNS
from smasense.storage import Storage
from tests.forkserver import run_cli

ROOT = Path(__file__).resolve().parents[2]


def simulate(*args):
    return run_cli(["simulate", *args], timeout=120)


def test_simulate_csv_and_parquet_are_the_same_data(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.parquet"
    base = ["--kind", "babbling", "--duration", "120", "--t-max", "110", "--plate-mm", "30", "--seed", "4"]
    ra = simulate(*base, "--out", str(a))
    rb = simulate(*base, "--out", str(b), "--progress")
    assert ra.returncode == 0 and rb.returncode == 0, ra.stderr + rb.stderr
    assert "wrote 2401 samples" in ra.stdout
    assert "sim s" in rb.stderr, "a progress bar"
    rows = list(csv.DictReader(open(a)))
    assert tuple(rows[0]) == COLUMNS and len(rows) == 2401
    table = pq.read_table(b).to_pydict()
    assert table["T"][100] == float(rows[100]["T"]) and table["theta"][-1] == float(rows[-1]["theta"])
    # the paper's affine model is linear in volts while Joule heat goes as V^2/R: the measured peak
    # overshoots T_max by a few degrees (5.5 degC here with the v2 physics; it was 4.75 before)
    assert max(float(r["T"]) for r in rows if r["T"]) <= 116.0


def test_simulate_refuses_bad_arguments(tmp_path):
    r = simulate("--out", str(tmp_path / "x.txt"))
    assert r.returncode == 2 and ".csv or .parquet" in r.stderr
    r = simulate("--t-max", "100", "--gamma", "2", "--out", str(tmp_path / "x.csv"))
    assert r.returncode == 2 and "gamma" in r.stderr
    bad = tmp_path / "p.json"
    bad.write_text('{"nope": 1}')
    r = simulate("--sim-params", str(bad), "--out", str(tmp_path / "x.csv"))
    assert r.returncode == 2 and "nope" in r.stderr
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.timeout(600)   # a hang guard: a few seconds alone (the first stage, twice), more under load
def test_reproduce_on_a_twin_states_each_finding_beside_the_datasheet_twins(tmp_path):
    """``reproduce --quick --sim-params twin.toml``: the stages on the identified twin, then again on the
    datasheet twin into ``datasheet/``, and each finding beside its datasheet counterpart (the first stage:
    the whole pipeline is checked on the datasheet twin below)."""
    root = tmp_path / "rep"
    twin_file = ROOT / "examples" / "twin_group_rig.toml"
    bad = run_cli(["reproduce", "--out", str(root), "--quick", "--sim-params", str(tmp_path / "missing.toml")],
                   timeout=120)
    assert bad.returncode == 2 and "--sim-params" in bad.stderr and not root.exists()
    r = run_cli(["reproduce", "--out", str(root), "--quick", "--progress", "--sim-params", str(twin_file), "--until",
                 "free_cycle"])
    assert r.returncode == 0, r.stderr[-2000:]
    from smasense.rig.sim import load_params
    from smasense.rig.sim.rig import load_coupling

    n = 1                   # a bar of one step per stage on each twin and one between, each stage's line above it
    assert f"{2 * n + 1}/{2 * n + 1}" in r.stderr and r.stderr.count(" s] ") == 2 * n + 1
    twin = json.loads((root / "summary.json").read_text())
    assert twin["sim_params_file"] == str(twin_file) and twin["sim_params"] == load_params(twin_file).model_dump()
    # the steady voltage that heats as the lab's largest duty did on the identified supply: drive_V sqrt(duty_max)
    import tomllib

    doc = tomllib.loads(twin_file.read_text())
    assert doc["drive"]["duty_max"] == 0.35
    assert twin["sim_params"]["V_max_V"] == pytest.approx(doc["drive"]["drive_V"] * 0.35 ** 0.5, abs=1e-9)
    assert twin["coupling"] == load_coupling(twin_file, "sim:pair").model_dump()
    assert twin["coupling"]["pretension_N"] == doc["coupling"]["pretension_N"] and twin["coupling"]["limb_L_mm"] is None
    summary = json.loads((root / "datasheet" / "summary.json").read_text())
    assert summary["sim_params_file"] is None and summary["sim_params"] == load_params(None).model_dump()
    assert [s["name"] for s in summary["stages"]] == ["free_cycle"]
    # every finding of either run, once, with both verdicts (the twin's as they came out)
    beside = twin["beside_datasheet"]
    assert len(beside) == 2
    assert [(f["claim"], f["scenario"]) for f in twin["findings"]] == [(b["claim"], b["scenario"]) for b in beside]
    assert [b["datasheet_verdict"] for b in beside] == [f["verdict"] for f in summary["findings"]]
    assert [b["verdict"] for b in beside] == [f["verdict"] for f in twin["findings"]]
    rows = list(csv.reader(open(root / "beside_datasheet.csv")))
    assert len(rows) == 1 + len(beside) and "(`beside_datasheet.csv`)" in (root / "README.md").read_text()


@pytest.mark.timeout(900)   # a hang guard: about 30 s alone, more under load
def test_reproduce_quick_writes_every_table_figure_and_finding(tmp_path, ezloophw_files):
    """``reproduce --quick``: every stage on the datasheet twin, its tables and findings checked in full
    (the one-bench reproduction the paper's claims are judged on)."""
    out = tmp_path / "rep"
    r = run_cli(["reproduce", "--out", str(out), "--quick", "--progress", "--real-data", str(ezloophw_files[0].parent)])
    assert r.returncode == 0, r.stderr[-2000:]
    from smasense.paper.reproduce import STAGES

    assert f"{len(STAGES)}/{len(STAGES)}" in r.stderr and r.stderr.count(" s] ") == len(STAGES)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sim_params_file"] is None and "beside_datasheet" not in summary
    readme = (out / "README.md").read_text()
    assert "SIMULATED rig" in readme and "paper" in readme
    for name in ("thermal_model", "no_contact", "campaign", "table1", "tmax_sweep", "table2", "push_demo"):
        rows = list(csv.reader(open(out / f"{name}.csv")))
        assert len(rows) >= 2, name
        assert f"(`{name}.csv`)" in readme
    table1 = {row[0]: row for row in csv.reader(open(out / "table1.csv"))}
    assert set(table1) == {"signals", "R,T,theta", "R,theta", "T,theta"}
    # each row reports the model it fitted: the stored model's own cross-validated error, not a constant
    storage = Storage(f"sqlite:///{out / 'reproduce.db'}")
    try:
        for key in ("R,T,theta", "R,theta", "T,theta"):
            model = storage.get_model(int(table1[key][4]))["document"]
            assert model["inputs"] == key.split(",") and not model["validation"]["shuffle"]
            assert float(table1[key][1]) == pytest.approx(model["validation"]["mae_N"], rel=1e-12)
    finally:
        storage.close()
    for fig in ("fig7a_tmax_sweep", "fig7b_threshold_sweep", "push_demo"):
        html = (out / f"{fig}.html").read_text()
        assert 'src="plotly.min.js"' in html and 'src="http' not in html
    assert (out / "plotly.min.js").stat().st_size > 1_000_000
    families = list(csv.reader(open(out / "families.csv")))        # the recordings --real-data names are compared
    assert sum(row[0].startswith("real ") for row in families) == 3
    demo = list(csv.DictReader(open(out / "push_demo.csv")))
    assert all(row["pushes detected"].split("/")[0] == row["pushes detected"].split("/")[1] for row in demo)
    # the findings: each of the paper's claims with the simulator's numbers and a verdict
    found = {f["claim"]: f for f in summary["findings"]}
    assert len(found) == 15 and all(
        f["rule"] and f["verdict"] in ("reproduced", "not reproduced") for f in found.values()
    )
    # each names the one figure its rule turns on (what --seeds N spreads over the benches), with its value
    assert all(f["figure"] for f in found.values()) and sum(f["value"] is not None for f in found.values()) >= 13
    # issue 21: the same babbling fed by each angle source, contact by angle source, the reflex, contact at mid-limb
    tracking = {r["source"]: r for r in csv.DictReader(open(out / "tracking.csv"))}
    assert set(tracking) == {"camera", "bend", "estimate"} and all(float(r["tracking error vs camera (deg)"]) > 0
                                                                   for r in tracking.values())
    assert (
        tracking["camera"]["source - camera, mean |e| (deg)"] == "" and float(tracking["estimate"]["drift (deg)"]) != 0
    )
    contact = {r["angle source"]: r for r in csv.DictReader(open(out / "true_proprioception.csv"))}
    assert [contact[k]["inputs"] for k in ("camera", "bend", "estimate")] == ["T,R,theta", "T,R,bend", "T,R,theta_hat"]
    reflex = list(csv.DictReader(open(out / "reflex.csv")))
    assert [r["reflex"] for r in reflex] == ["off", "on", "off", "on"]
    for off, on in zip(reflex[::2], reflex[1::2]):  # the same scenario and seed, without and with it
        assert (
            float(on["peak F_ext (N)"]) < float(off["peak F_ext (N)"])
            and int(on["firings"]) >= 1
            and off["firings"] == "0"
        )
    assert found["The contact reflex limits the force: with it, the peak force and the time above the limit are lower "
                 "than without it in the same scenario"]["verdict"] == "reproduced"
    anywhere = list(csv.DictReader(open(out / "contact_anywhere.csv")))
    assert sum("mid-limb" in r["tested on"] for r in anywhere) == 2
    # the paper's limb with both coils: each case with and without the opposite coil, on its own scenario
    pair = list(csv.DictReader(open(out / "pair.csv")))
    assert [(r["data"], r["inputs"].count(".rev")) for r in pair] == [
        ("paper's babbling", 0), ("paper's babbling", 2), ("signed babbling", 0), ("signed babbling", 2),
        ("plate campaign", 0), ("plate campaign", 2)]
    assert all(float(r["poly"]) > 0 and float(r["history"]) > 0 for r in pair)
    opposite = next(f for c, f in found.items() if c.startswith("On the paper's limb with both coils"))
    assert (
        opposite["scenario"] == "the paper's limb with both coils (sim:pair)" and opposite["simulated"]["both_over_own"]
    )
    # judged on the paper's own experiment first (its babbling, T_max 135, setpoints 10-40 deg), the slow cycle beside
    first = summary["findings"][0]
    assert first["scenario"] == "the paper's experiment" and first["claim"].startswith(
        "on the paper's no-contact babbling"
    )
    assert all(g is not None and g > 0 for g in first["simulated"]["gap_at_equal_T_N"]), first
    model = found["the no-contact model {T,R} with the cold/hot split is clearly better than {T} alone"]
    assert set(model["simulated"]["mae_N"]) == {"T,R split", "T"} and all(model["simulated"]["mae_N"].values())
    # the paper's open question, answered on the real recordings beside the checkout (CI has them)
    memory = next(f for c, f in found.items() if c.startswith("Estimators that see the past"))
    assert memory["verdict"] == "reproduced", memory
    assert len(memory["simulated"]["real_theta_from_T_gain_over_poly"]) == 3
    families = list(csv.DictReader(open(out / "families.csv")))
    assert {r["data"].split(" ")[0] for r in families} == {"simulated", "no-contact", "real"}
    for claim in ("the campaign reaches every plate at T_max 100-130 degC",
                  "resistance de-conflicts the temperature hysteresis below the knee",
                  "R saturates above the knee while the force still rises",
                  "an operating limit emerges near the resistance knee"):
        assert found[claim]["verdict"] == "reproduced", found[claim]
    assert 85.0 < summary["knee_C"] < 95.0
    # the constants that decide findings, at the other values their sources allow, on the same seed and bench
    swept = summary["sensitivity"]
    # --quick sweeps sigma_cr's other reading (it reruns three stages); the full run beta and the transformation
    # temperatures' reading too (they rerun the campaign: tests/unit/test_reproduce_stages.py checks their values)
    assert {(r["constant"], r["value"]) for r in swept} == {("sigma_cr reading", "56 MPa: with the Wahl factor")}
    for r in swept:                      # each row beside the finding it varies; the finding records the sweep
        assert r["value_default"] == found[r["claim"]]["value"]
        across = found[r["claim"]]["across"][r["constant"]]
        assert across[r["value"]]["reproduced"] == (r["verdict"] == "reproduced")
        assert any(label.endswith("(default)") for label in across)
    assert any(r["value_there"] != r["value_default"] for r in swept), "a swept constant moves the figures it decides"
    assert "across the sourced range" in readme and (out / "sensitivity.csv").exists()
    assert "## Findings" in readme and "Table I headers look swapped" in readme

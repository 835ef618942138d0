"""``smasense reproduce`` as a list of stages: a missing result is reported as missing, an error is raised.

The whole pipeline runs in tests/integration/test_simulate_cli.py; here single stages run on a
context built by hand, with the simulation replaced where only the bookkeeping is under test.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from smasense.errors import ParamError
from smasense.paper import campaign, contact, reproduce, sensitivity
from smasense.paper.pipeline import Context, Stage
from smasense.paper.report import Table, Text
from smasense.rig.sim import SimParams
from smasense.tasks import Tasks


class Storage:
    """Sample arrays of a short run for the stages' findings (no database)."""

    def sample_arrays(self, run_id: int) -> dict:
        import numpy as np

        t = np.arange(0.0, 60.0, 0.05)
        T = 40.0 + 20.0 * np.sin(t / 5.0)
        return {"t": t, "T": T, "R": 1.8 - 0.001 * T, "F_sma": 0.01 * T}


def context(registry=None, **kw) -> Context:
    return Context(
        storage=Storage(),
        registry=registry,
        quick=True,
        seed=0,
        sim_params=SimParams(),
        real_data=Path("/nonexistent"),
        minutes=5.0,
        **kw,
    )


def test_the_pipeline_is_the_papers_order_of_stages():
    assert [s.name for s in reproduce.STAGES] == [
        "free_cycle",
        "thermal_calibration",
        "no_contact",
        "pose_model",
        "campaign",
        "table1",
        "tmax_sweep",
        "table2_paper",
        "thresholds_at_limit",
        "families",
        "live_push",
        "pair",
        # issue 21, the paper's future work: the pose model runs live from the campaign on (theta_hat recorded)
        "tracking",
        "true_proprioception",
        "reflex",
        "contact_anywhere",
        # issue 33: the constants that decide findings, across their sourced ranges
        "sensitivity",
    ]


def test_no_operating_limit_means_no_thresholds_at_it_not_the_papers_90C():
    ctx = context(sweep={"limit_T_max": None, "rule": "highest T_max up to which ..."}, knee_C=90.0)
    # registry=None: the stage must not fit anything (an attribute error here would be a fit)
    result = contact.thresholds_at_limit(ctx)
    assert result.tables == [] and result.summary == {"table2": None}
    (text,) = result.parts
    assert isinstance(text, Text) and "not computed" in text.text and "found no limit" in text.text
    assert "90" not in text.text


class Registry:
    def __init__(self, error: Exception) -> None:
        self.error = error

    def fit(self, **kw):
        raise self.error


@pytest.fixture
def no_simulation(monkeypatch):
    monkeypatch.setattr(Tasks, "map", lambda self, fn, jobs: [[] for _ in jobs])
    monkeypatch.setattr(campaign, "store_run", lambda storage, samples, params, kind="babbling": 1)


def test_a_fit_the_data_cannot_support_is_a_row_that_says_why(no_simulation):
    result = campaign.no_contact(context(Registry(ParamError("regimes", "too few cold samples")), knee_C=90.0))
    (table,) = result.parts
    assert isinstance(table, Table) and table.name == "no_contact" and len(table.rows) == 12
    no_model = next(f for f in result.findings if f.claim.startswith("the no-contact model"))
    assert not no_model.reproduced and no_model.simulated["mae_N"] == {"T,R split": None, "T": None}
    assert all(r[4] is None and r[7] == "not fitted: regimes: too few cold samples" for r in table.rows)


def test_a_bug_in_a_stage_is_raised_not_written_into_its_table(no_simulation):
    with pytest.raises(ZeroDivisionError):
        campaign.no_contact(context(Registry(ZeroDivisionError("a bug")), knee_C=90.0))


def test_the_babbling_branch_gap_tells_a_single_valued_signal_from_a_looped_one():
    import numpy as np

    from smasense.paper import findings

    t = np.arange(0.0, 600.0, 0.05)
    T = 60.0 + 20.0 * np.sin(2 * np.pi * t / 60.0)                  # heating and cooling, below a 90 C knee
    heating = np.gradient(T) > 0
    F = 0.02 * (T - 40.0) + np.where(heating, -0.2, 0.2)            # at equal T, the branches are 0.4 N apart
    R = 1.9 - 0.01 * F                                                # R follows F alone: single-valued
    good = findings.babbling_deconfliction([{"t": t, "T": T, "R": R, "F_sma": F}], 90.0)
    assert good.reproduced and good.simulated["gap_at_equal_T_N"][0] == pytest.approx(0.4, abs=0.05)
    assert good.simulated["gap_at_equal_R_N"][0] < 0.05
    bad = findings.babbling_deconfliction([{"t": t, "T": T, "R": 1.9 - 0.001 * T, "F_sma": F}], 90.0)
    assert not bad.reproduced, "R that follows T carries T's loop"


def test_each_finding_stands_beside_the_datasheet_twins_and_none_is_dropped():
    def f(claim, verdict, scenario="the paper's experiment", **sim):
        return {"claim": claim, "scenario": scenario, "verdict": verdict, "simulated": sim}

    ours = [f("a", "reproduced", x=1), f("b", "not reproduced", y=2), f("a", "reproduced", "a slow cycle", z=3)]
    theirs = [f("a", "not reproduced", "a slow cycle", z=4), f("a", "reproduced", x=5), f("c", "reproduced", w=6)]
    rows = reproduce.beside(ours, theirs)
    assert [(r["claim"], r["scenario"], r["verdict"], r["datasheet_verdict"]) for r in rows] == [
        ("a", "the paper's experiment", "reproduced", "reproduced"),
        ("b", "the paper's experiment", "not reproduced", "absent"),       # only this twin stated it
        ("a", "a slow cycle", "reproduced", "not reproduced"),            # matched on claim and scenario
        ("c", "the paper's experiment", "absent", "reproduced"),          # only the datasheet twin stated it
    ]
    assert rows[0]["simulated"] == "x: 1" and rows[0]["datasheet_simulated"] == "x: 5"


def test_a_coupling_the_one_coil_stages_would_ignore_is_refused_before_anything_is_written(tmp_path):
    from smasense.rig.sim.kernel import CouplingParams

    reproduce.check_coupling(CouplingParams(pretension_N=0.9))        # the pair's own: taken by the pair stage
    with pytest.raises(ValueError, match="detwinning"):
        reproduce.reproduce(tmp_path / "out", quick=True, coupling=CouplingParams(detwinning=False))
    assert not (tmp_path / "out").exists()


def test_a_twins_file_gives_the_simulator_its_identified_supply(tmp_path):
    from smasense.rig.sim import load_params

    twin = tmp_path / "twin.toml"
    # the steady voltage of the lab's largest duty on the identified supply: drive_V sqrt(duty_max)
    twin.write_text('[params]\nh_W_m2K = 150.0\n[drive]\ndrive_V = 13.3\nduty_max = 0.25\n'
                    '[identification]\nrig = "sim:two-limbs"\n')
    assert load_params(twin).V_max_V == pytest.approx(6.65) and load_params(twin).h_W_m2K == 150.0
    twin.write_text('[params]\nh_W_m2K = 150.0\n[drive]\ndrive_V = 13.3\n[identification]\nrig = "sim:two-limbs"\n')
    assert load_params(twin).V_max_V == pytest.approx(13.3 * 0.35 ** 0.5)   # no duty_max: the logger's 0.35
    twin.write_text('[params]\nV_max_V = 20.0\n[drive]\ndrive_V = 13.3\n[identification]\nrig = "sim:two-limbs"\n')
    assert load_params(twin).V_max_V == 20.0           # a limit the file states is kept when it is higher
    plain = tmp_path / "p.toml"
    plain.write_text('h_W_m2K = 150.0\n[drive]\ndrive_V = 13.3\n')
    with pytest.raises(ValueError):                      # not a twin's file: its tables are parameters, refused
        load_params(plain)


def test_each_swept_constant_takes_the_values_its_source_allows_and_quick_takes_the_cheap_ones():
    p = SimParams()
    by = {w.name: w for w in sensitivity.SWEPT}
    assert [u for _, u in by["tc_beta"].updates(p)] == [{"tc_beta": 0.75}, {"tc_beta": 0.80}, {"tc_beta": 0.85}]
    (label, shifted), = by["transformation temperatures' reading"].updates(p)
    assert shifted == {"A_s_C": p.A_s_C - 17.0, "A_f_C": p.A_f_C - 17.0, "M_s_C": p.M_s_C - 17.0,
                       "M_f_C": p.M_f_C - 17.0}, "read off the 172 MPa curves: every temperature 17 degC lower"
    assert [u for _, u in by["sigma_cr reading"].updates(p)] == [{"sigma_cr_MPa": 56.0}]
    quick = {w.name: [label for label, _ in w.updates(p, quick=True)] for w in sensitivity.SWEPT}
    assert quick == {"tc_beta": [], "sigma_cr reading": ["56 MPa: with the Wahl factor"],
                     "transformation temperatures' reading": []}
    assert all(set(w.stages) <= {s.name for s in reproduce.STAGES} for w in sensitivity.SWEPT)


def test_a_stage_its_data_cannot_support_stops_the_run_with_its_reason_and_keeps_what_came_before(tmp_path,
                                                                                                 monkeypatch):
    """The re-identified twin's campaign held no contact over 0.02 N: the contact stage's calibration raised, and
    the whole reproduction died with a traceback, its report unwritten. Now the run stops there and says why."""
    import json

    from smasense.errors import ParamError
    from smasense.paper import reproduce as rp
    from smasense.paper.common import StageResult
    from smasense.paper.report import Text

    def fine(ctx):
        return StageResult([Text("the first stage ran")], [], {"first": 1})

    def starved(ctx):
        raise ParamError("contact_floor_N", "with a floor of 0.02 N the data have no contact samples; both are needed")

    def never(ctx):
        raise AssertionError("a stage after the stop ran")

    stages = (Stage("first", lambda c: "first", fine), Stage("contact", lambda c: "contact", starved),
              Stage("after", lambda c: "after", never))
    monkeypatch.setattr(rp, "stages_until", lambda name: stages)
    rp.reproduce(tmp_path / "out", quick=True)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["stopped"] == {"stage": "contact", "reason": "ParamError: contact_floor_N: with a floor of 0.02 N "
                                  "the data have no contact samples; both are needed"}
    assert summary["first"] == 1 and [s["name"] for s in summary["stages"]] == ["first"]
    readme = (tmp_path / "out" / "README.md").read_text()
    assert "the first stage ran" in readme and "Stopped at the stage 'contact'" in readme


def test_a_finding_without_its_data_is_not_judged_and_report_cells_are_plain():
    """Issue 47: reproduce --quick has no real recordings; the memory finding read "not reproduced", and its
    table cells were Python reprs (``mae_N: {'T,R split': 0.1926, ...}``)."""
    from smasense.paper.benches import over_benches
    from smasense.paper.findings import memory_helps
    from smasense.paper.report import Report, labelled, plain

    f = memory_helps([])
    assert f.verdict == "not judged" and f.public()["verdict"] == "not judged" and not f.judged
    assert over_benches([[f.public()], [f.public()]])[0]["verdict"] == "not judged"
    assert labelled("mae_N") == "mae (N)" and labelled("peak_deg") == "peak (deg)"
    assert plain({"T,R split": 0.19263, "T": 0.31691}) == "T,R split 0.1926, T 0.3169"
    assert plain({}) == "—" and plain(None) == "—" and plain(True) == "yes"
    import tempfile
    from pathlib import Path

    report = Report(Path(tempfile.mkdtemp()))
    report.findings([f])
    text = "\n".join(report.md)
    assert "**not judged**" in text and "{" not in text.split("## Findings")[1].split("\n(`summary")[0]

"""The two supervisor laws side by side on the same babbling plan (the figures: bench/supervisor_bench.py,
docs/reliability.md): peak measured T minus T_max, and time spent limiting."""

import pytest

from smasense.paper.laws import compare_supervisor_laws


@pytest.fixture(scope="module")
def laws():
    return {lead: compare_supervisor_laws(seed=1, T_max=100.0, gamma=0.8, lead_s=lead) for lead in (0.0, 2.6)}


def test_both_laws_run_the_same_plan_and_report_their_figures(laws):
    for r in laws.values():
        for law in ("V", "P"):
            f = r[law]
            assert f["end_reason"] == "completed" and f["model"]["input"] == law
            assert f["limiting_s"] > 0, "T_max 100 binds on this plan"
            assert 0 < f["limiting_fraction"] < 1


def test_with_the_thermocouple_lag_compensated_the_peak_stays_within_1_degC(laws):
    for law in ("V", "P"):
        assert laws[2.6][law]["peak_minus_T_max_C"] <= 1.0, (law, laws[2.6][law])
        # the lag is what overshoots: without the lead the same law peaks higher
        assert laws[0.0][law]["peak_minus_T_max_C"] > laws[2.6][law]["peak_minus_T_max_C"]

"""docs/physics.md section 9, phenomena 14-17: what the corrected simulator shows over the paper's campaign.

Each runs the 16-run plate campaign (5 simulated minutes a run) and checks the claim with the rule
``smasense reproduce`` states for it (smasense.paper.findings). Where a tolerance alone would not prove
the two-population coil is needed, the same check runs on the single-population coil and must fail.
"""

import pytest

from smasense.columns import sample_columns
from smasense.control.batch import calibrate_thermal, new_sim_rig
from smasense.estimation.analyses import operating_limit
from smasense.estimation.registry import Registry
from smasense.paper import findings
from smasense.paper.campaign import run_campaign
from smasense.paper.contact import table2_at
from smasense.rig.sim import SimParams
from smasense.storage import Storage
from smasense.tasks import Tasks


def campaign(tmp_path_factory, **params):
    sim_params = SimParams(**params)
    storage = Storage(f"sqlite:///{tmp_path_factory.mktemp('campaign') / 'c.db'}")
    fit, _ = calibrate_thermal(new_sim_rig(900, params=sim_params, instrument_seed=0))
    with Tasks(2) as tasks:
        ids, rows = run_campaign(storage, fit.model, sim_params, minutes=5.0, tasks=tasks)
    return storage, ids, [{"plate_mm": r[0], "T_max": r[1], "contact_min": r[4]} for r in rows]


@pytest.fixture(scope="module")
def two_population(tmp_path_factory):
    return campaign(tmp_path_factory)


@pytest.fixture(scope="module")
def single_population(tmp_path_factory):
    return campaign(tmp_path_factory, detwinned_fraction=1.0)


def knee_C():
    from smasense.control.batch import run_plan
    from smasense.control.plans import TrianglePlan

    samples, _ = run_plan(new_sim_rig(700), TrianglePlan(duration_s=1200.0), rate_hz=20.0)
    return findings.resistance_knee_C(findings.Cycle.from_columns(sample_columns(samples)))


def table1(storage, ids):
    reg = Registry(storage)
    return {",".join(i): reg.fit(kind="contact_force", run_ids=ids, inputs=i, degree=3, folds=3, shuffle=False,
                                 T_max=None, regimes="none")["validation"]["mae_N"]
            for i in (["R", "T", "theta"], ["R", "theta"], ["T", "theta"])}


def test_14_the_campaign_reaches_every_plate_from_100C(two_population):
    assert findings.campaign_contact(two_population[2])[0].reproduced


@pytest.mark.xfail(strict=True, reason="with the chord angle's lever 2w (2026-12-21) one martensite population also "
                   "reaches every plate from 100 degC: the second population is no longer what makes contact possible "
                   "(docs/simulator.md, 'The chord angle's lever')")
def test_14_one_population_alone_misses_a_plate(single_population):
    assert not findings.campaign_contact(single_population[2])[0].reproduced


def test_15_the_operating_limit_emerges_near_the_knee(two_population):
    # no single-population control here: that coil shows the limit too (measured: ratio 1.0 up to
    # 90 degC, 2.2 from 100 degC), so the limit follows from the knee and the plates' delta_L, not
    # from the two populations (docs/simulator.md)
    knee = knee_C()
    assert 85.0 < knee < 95.0
    storage, ids, _ = two_population
    sweep = operating_limit(storage, ids, T_max_from=60, T_max_to=130, step=5, shuffle=True)
    assert findings.operating_limit(sweep, knee).reproduced, sweep["sweep"]


def test_16_signal_ordering_follows_the_papers_text(two_population):
    # the single-population coil orders them the same way (measured {R,T,theta} 0.014, {R,theta}
    # 0.032, {T,theta} 0.021 N), so no control run: the ordering is the knee's, not the populations'
    storage, ids, _ = two_population
    assert findings.signal_ordering(table1(storage, ids)).reproduced


@pytest.mark.xfail(strict=True, reason="docs/physics.md 9.17 is not reproduced: below 90 degC the simulated plate "
                   "forces rarely exceed 0.04 N (docs/simulator.md, 'What the corrected simulator does not show')")
def test_17_recall_gap_below_the_limit(two_population):
    storage, ids, _ = two_population
    assert findings.recall_gap(table2_at(storage, ids, T_max=90.0, thresholds=(0.04, 0.08)), 90.0).reproduced


# 18 (issue 19): the paper's own experiment, free babbling ------------------------------------------
def babbling_set(seeds, **params):
    """The paper's no-contact babbling (T_max 135 degC, ten setpoints in 10-40 deg, 60-s holds), one
    run per seed, as sample columns with the beam model's F_sma."""
    import numpy as np

    from smasense.beam import f_sma_from_theta_deg
    from smasense.control.babbling import BabblingParams
    from smasense.control.batch import simulate_babbling

    sim_params = SimParams(**params)
    fit, _ = calibrate_thermal(new_sim_rig(901, params=sim_params))
    out = []
    for seed in seeds:
        samples, _ = simulate_babbling(BabblingParams(T_max=135.0, n_setpoints=10, hold_s=60.0, seed=seed), seed=seed,
                                       thermal_model=fit.model, sim_params=sim_params)
        a = sample_columns(samples)
        out.append(a | {"F_sma": f_sma_from_theta_deg(np.nan_to_num(a["theta"]))})
    return out


@pytest.fixture(scope="module")
def papers_babbling():
    return babbling_set(range(6))


# The judge is reproduce's own rule, per run: a median over seeds was a loosened judge (issue 33, part 4).
# Measured on these six runs (2026-12-21): R's gap was 0.06-0.17 of T's on four, 0.56 and 0.57 on two (a strict
# xfail). Since the camera's lone outliers fell to the recordings' rate and are dropped before the beam model
# (2026-12-25, docs/contracts.md), each had put up to 0.4 N into F_sma at a random instant: R's gap is now
# 0.12, 0.14, 0.06, 0.48, 0.44 and 0.20 of T's, the rule held on all six, seeds 3 and 4 near its bound (0.5).
def test_resistance_deconflicts_the_hysteresis_on_the_papers_babbling(papers_babbling):
    assert findings.babbling_deconfliction(papers_babbling, 90.0).reproduced


def test_the_papers_cold_set_needs_the_critical_stress_of_detwinning(papers_babbling):
    import numpy as np

    # the paper's cold set (T < 100 degC, R > 1.7 ohm) holds samples only because of the critical
    # stress of detwinning: without it the detwinned share (the force) re-forms on cooling well above
    # the twinned share's M_s, the babbling wire never cools into it, and R stays parked low
    cold = [np.mean((a["T"] < 100.0) & (a["R"] > 1.7)) for a in papers_babbling]
    no_cr = [np.mean((a["T"] < 100.0) & (a["R"] > 1.7)) for a in babbling_set(range(6), sigma_cr_MPa=0.0)]
    assert np.median(cold) > 0.08 and np.median(no_cr) < 0.06, (cold, no_cr)

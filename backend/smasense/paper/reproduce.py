"""``smasense reproduce --out DIR``: the paper's pipeline end to end on the simulated rig.

Every number comes from the simulated rig (docs/physics.md), never from the paper; the paper's values
(:mod:`smasense.paper.numbers`) stand beside ours for comparison. The datasets are stored in
``DIR/reproduce.db`` and can be opened in the dashboard with ``smasense serve --db sqlite:///DIR/reproduce.db``.

The pipeline is :data:`STAGES`, each a :class:`~smasense.paper.pipeline.Stage` from the module of its family
of findings, in the order derived from what each needs and makes (:mod:`smasense.paper.pipeline`, checked
here at import). An error in a stage is raised, not written into a table; a result a stage could not reach
(no operating limit, a regime split with too few cold samples) is reported as missing, with the reason.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from smasense.estimation.registry import Registry
from smasense.paper import campaign, contact, families, findings, pair, push, sensitivity
from smasense.paper import proprioception as proprio
from smasense.paper.common import or_none
from smasense.paper.pipeline import DATA_STOPS, Context, Stage, closed, ordered
from smasense.paper.report import BANNER, Report
from smasense.rig.sim import SimParams
from smasense.rig.sim.kernel import CouplingParams
from smasense.storage import Storage
from smasense.tasks import Tasks, cores

log = logging.getLogger(__name__)

STAGES: tuple[Stage, ...] = ordered((
    Stage("free_cycle", lambda c: "slow free heating/cooling cycle (20 min)", campaign.free_cycle,
          makes=("knee_C",)),
    Stage("thermal_calibration", lambda c: "thermal calibration", campaign.thermal_calibration,
          makes=("thermal_model",)),
    Stage("no_contact", lambda c: "no-contact babbling (T_max 135 degC, ten setpoints in 10-40 deg)",
          campaign.no_contact, needs=("thermal_model", "knee_C"), makes=("nc_ids",)),
    Stage("pose_model", lambda c: "the pose model: theta from T and R alone", proprio.pose_model,
          needs=("nc_ids",), makes=("pose",)),
    Stage("campaign", lambda c: f"contact campaign: 16 runs x {c.minutes:g} min", campaign.campaign,
          needs=("thermal_model",), makes=("train", "press_ids"), after=("pose",)),
    Stage("table1", lambda c: "Table I: cubic contact-force models", campaign.table1, needs=("train",)),
    Stage("tmax_sweep", lambda c: "Fig. 7a: T_max sweep 60-130 degC", campaign.tmax_sweep,
          needs=("train", "knee_C"), makes=("sweep",)),
    Stage("table2_paper", lambda c: "Table II at T_max 90 degC and the paper's thresholds 0.04 / 0.08 N",
          contact.table2_paper, needs=("train",)),
    Stage("thresholds_at_limit",
          lambda c: f"Fig. 7b / Table II: thresholds at T_max {or_none(c.swept['limit_T_max'])} degC",
          contact.thresholds_at_limit, needs=("train", "sweep")),
    Stage("families", lambda c: "estimator families: poly, history, gbm, mlp on the same folds", families.families,
          needs=("train", "nc_ids")),
    Stage("live_push", lambda c: "live push demo", push.live_push, needs=("train", "press_ids")),
    Stage("pair", lambda c: "the paper's limb with both coils: does the opposite coil help?", pair.pair,
          needs=("thermal_model",)),
    Stage("tracking", lambda c: "proprioception: babbling fed by the camera, the bend sensor, the estimate",
          proprio.tracking, needs=("thermal_model", "pose")),
    Stage("true_proprioception", lambda c: "contact with the camera's theta, the bend sensor's, theta_hat",
          proprio.true_proprioception, needs=("train",), makes=("contact_docs",)),
    Stage("reflex", lambda c: "the contact reflex: a plate and a finger press, with and without", proprio.reflex,
          needs=("thermal_model", "contact_docs")),
    Stage("contact_anywhere", lambda c: "contact at mid-limb with the tip-trained detector",
          proprio.contact_anywhere, needs=("thermal_model", "contact_docs"), after=("pose",)),
    Stage("sensitivity", lambda c: "the constants that decide findings, across their sourced ranges",
          sensitivity.sensitivity, needs=("findings",)),
))
for _swept in sensitivity.SWEPT:             # each swept constant's stages rerun on their own
    closed(STAGES, _swept.stages)


def reproduce(out: Path, *, quick: bool = False, seed: int = 0, bench_seed: int | None = None, progress=None,
              tasks: Tasks | None = None,
              real_data: Path | None = None, sim_params: SimParams | None = None,
              sim_params_file: str | None = None, coupling: CouplingParams | None = None,
              beside_datasheet: bool = False, until: str | None = None) -> Path:
    """Run every stage in order into ``out``; returns the report's path. ``sim_params``: the simulator's
    parameters (default the datasheet twin's; a twin's TOML through ``--sim-params``, docs/twin.md), and
    ``coupling`` the pair's (a twin's pretension). The one-coil stages take no coupling: a coupling that
    would change a coil without a partner (detwinning's law, detwinned resistivity) is refused.
    ``bench_seed``: the bench every stage runs on, its supplies' and thermocouples' calibration errors
    (None: the bench named by ``seed``). ``beside_datasheet``: the same stages, seed and benches again on
    the datasheet twin, into ``out/datasheet``, and every finding stated beside its datasheet counterpart.
    ``tasks``: where the stages' runs go (default: up to two local processes); ``until``: the last stage
    to run (the stages before it run too: each reads what the earlier ones left)."""
    check_coupling(coupling)
    stages = stages_until(until)
    if tasks is None:                     # runs on up to two local processes, kept for every stage
        with Tasks(min(2, cores())) as tasks:
            return reproduce(out, quick=quick, seed=seed, bench_seed=bench_seed, progress=progress, tasks=tasks,
                             real_data=real_data, sim_params=sim_params, sim_params_file=sim_params_file,
                             coupling=coupling, beside_datasheet=beside_datasheet, until=until)
    out.mkdir(parents=True, exist_ok=True)
    db = out / "reproduce.db"
    if db.exists():
        db.unlink()
    storage = Storage(f"sqlite:///{db}")
    say = progress or log.info
    ctx = Context(storage, Registry(storage), quick=quick, seed=seed, sim_params=sim_params or SimParams(),
                  real_data=real_data, minutes=5.0 if quick else 25.0, tasks=tasks, coupling=coupling,
                  bench_seed=bench_seed, stages=STAGES)
    rep = Report(out)
    summary: dict = {"banner": BANNER, "stages": [], "sim_params_file": sim_params_file,
                     "sim_params": (sim_params or SimParams()).model_dump(),
                     "coupling": None if coupling is None else coupling.model_dump(), "seed": seed,
                     "bench_seed": ctx.bench}
    t_start = time.perf_counter()
    try:
        for stage in stages:
            say(stage.title(ctx))
            t0 = time.perf_counter()
            try:
                result = stage.run(ctx)
            except DATA_STOPS as exc:            # this run's data cannot go on: say so, keep what it found
                summary["stopped"] = {"stage": stage.name, "reason": f"{type(exc).__name__}: {exc}"}
                rep.text(f"\n**Stopped at the stage '{stage.name}'**: {type(exc).__name__}: {exc}. The findings of "
                         "this stage and the stages after it are not stated on this run.")
                say(f"stopped at {stage.name}: {exc}")
                break
            for part in result.parts:
                rep.add(part)
            ctx.findings += result.findings
            summary |= result.summary
            summary["stages"].append({"name": stage.name, "seconds": round(time.perf_counter() - t0, 2)})
    finally:
        storage.close()
    rep.text(
        f"\nTotal time: {time.perf_counter() - t_start:.0f} s{' (quick mode: 5-min campaign runs)' if quick else ''}. "
        f"Datasets and models: `reproduce.db` (open with `smasense serve --db sqlite:///{db}`)."
    )
    found = sorted(ctx.findings, key=lambda f: f.scenario != findings.PAPER_EXPERIMENT)   # the paper's own first
    rep.findings(found)
    summary["findings"] = [f.public() for f in found]
    if beside_datasheet:
        say("the same stages on the datasheet twin, for comparison")
        reproduce(out / "datasheet", quick=quick, seed=seed, bench_seed=bench_seed, tasks=tasks,
                  real_data=real_data, progress=lambda msg: say(f"datasheet: {msg}"), until=until)
        theirs = json.loads((out / "datasheet" / "summary.json").read_text())["findings"]
        summary["beside_datasheet"] = rows = beside(summary["findings"], theirs)
        rep.table("beside_datasheet", "Every finding on this twin beside the datasheet twin's (the same stages, "
                  "seed and benches; the datasheet run's own report: `datasheet/README.md`)", BESIDE_HEADER,
                  [[r["claim"], r["scenario"], r["verdict"], r["simulated"], r["datasheet_verdict"],
                    r["datasheet_simulated"], "same" if r["verdict"] == r["datasheet_verdict"] else "**moved**"]
                   for r in rows])
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    return rep.write()


def stages_until(name: str | None) -> tuple[Stage, ...]:
    """The stages up to and including ``name`` (None: all); ValueError naming the stages for another name."""
    names = [s.name for s in STAGES]
    if name is None:
        return STAGES
    if name not in names:
        raise ValueError(f"no stage {name!r}: the stages are {', '.join(names)}")
    return STAGES[: names.index(name) + 1]


# the coupling fields that act on a coil without a partner (the pretension and cross-conductance need one)
ONE_COIL_COUPLING = ("detwinning", "sigma_f_cr_MPa", "rho_detwinned_rel")


def check_coupling(coupling: CouplingParams | None) -> None:
    """ValueError for a coupling the one-coil stages would have to ignore (they take none)."""
    if coupling is None:
        return
    moved = [k for k in ONE_COIL_COUPLING if getattr(coupling, k) != getattr(CouplingParams(), k)]
    if moved:
        raise ValueError(f"reproduce runs its one-coil stages without a coupling, and this one sets {moved}, "
                         f"which would change a coil without a partner: leave them at their defaults")


BESIDE_HEADER = ["claim", "judged on", "verdict", "figures", "datasheet twin", "its figures", ""]


def beside(ours: list[dict], theirs: list[dict]) -> list[dict]:
    """Each of our findings (``Finding.public()``) with the datasheet run's finding of the same claim and
    scenario; one the datasheet run did not state shows as ``absent`` (and one only it stated is listed
    too), so nothing is dropped from the comparison."""
    def key(f: dict) -> tuple[str, str]:
        return f["claim"], f["scenario"]

    def figures(f: dict | None) -> str:
        return "" if f is None else "; ".join(f"{k}: {v}" for k, v in f["simulated"].items() if k != "rows")

    by_key = {key(f): f for f in theirs}
    rows = []
    for f in ours:
        d = by_key.pop(key(f), None)
        rows.append({"claim": f["claim"], "scenario": f["scenario"], "verdict": f["verdict"],
                     "simulated": figures(f), "datasheet_verdict": "absent" if d is None else d["verdict"],
                     "datasheet_simulated": figures(d)})
    rows += [{"claim": d["claim"], "scenario": d["scenario"], "verdict": "absent", "simulated": "",
              "datasheet_verdict": d["verdict"], "datasheet_simulated": figures(d)} for d in by_key.values()]
    return rows

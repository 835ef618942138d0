"""The constants at the edge of their sourced range that decide findings (:data:`SWEPT`), each at the other
values its sources allow: the stages it decides rerun on the same seed and bench, and each finding states
whether it held there."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from smasense.estimation.registry import Registry
from smasense.paper import findings
from smasense.paper.common import StageResult
from smasense.paper.pipeline import DATA_STOPS, Context, closed
from smasense.paper.report import Table
from smasense.rig.sim import SimParams
from smasense.storage import Storage


@dataclass(frozen=True)
class Swept:
    """A constant at the edge of its sourced range that decides findings: the other values its sources allow
    (``shift``: added to each named field, else set), and the stages whose findings it decides."""

    name: str
    default: str                                  # the default's label
    values: tuple[tuple[str, dict[str, float]], ...]
    source: str
    stages: tuple[str, ...]
    shift: bool = False
    quick: tuple[str, ...] | None = None          # the values --quick sweeps (None: all; () none)

    def updates(self, params: SimParams, quick: bool = False) -> list[tuple[str, dict[str, float]]]:
        return [(label, {k: getattr(params, k) + v for k, v in u.items()} if self.shift else u)
                for label, u in self.values if not quick or self.quick is None or label in self.quick]


CAMPAIGN_STAGES = ("free_cycle", "thermal_calibration", "campaign", "table1", "tmax_sweep")


SWEPT = (
    Swept("tc_beta", "0.90 (default)", (("0.75", {"tc_beta": 0.75}), ("0.80", {"tc_beta": 0.80}),
                                        ("0.85", {"tc_beta": 0.85})),
          "the thermocouple reads 0.75-0.9 of the wire's rise a turn from the clamp (docs/physics.md 9.4)",
          CAMPAIGN_STAGES, quick=()),
    Swept("sigma_cr reading", "70 MPa against the stress without the Wahl factor (default)",
          (("56 MPa: with the Wahl factor", {"sigma_cr_MPa": 56.0}),),
          "Dynalloy: Flexinol springs' cooling deformation force 'based on ~10,000 psi (70 MPa)', which does not "
          "say which stress; 56-70 MPa with the Wahl factor", ("free_cycle", "thermal_calibration", "no_contact")),
    Swept("transformation temperatures' reading", "stress-free (default)",
          (("off TCF1140's 172 MPa curves: 17 degC lower", {"A_s_C": -17.0, "A_f_C": -17.0, "M_s_C": -17.0,
                                                             "M_f_C": -17.0}),),
          "TCF1140 names the alloy by its 90 degC A_s and draws its curves 'at 172 MPa'; the standards (ASTM F2004, "
          "F2082) specify them without load", ("free_cycle", "thermal_calibration", "no_contact", *CAMPAIGN_STAGES[2:]),
          shift=True, quick=()),
)


def _variant(job: tuple) -> tuple[list[dict], str | None]:
    """One swept value's findings (a task): the stages it decides (their functions, in the pipeline's order), on
    a database of its own, on the seed and bench of the run it varies; and what stopped them, when the value's
    own data could not give a model."""
    import tempfile

    sim_params, runs, quick, seed, bench = job
    found: list[findings.Finding] = []
    with tempfile.TemporaryDirectory() as d:
        storage = Storage(f"sqlite:///{Path(d) / 'variant.db'}")
        try:
            ctx = Context(storage, Registry(storage), quick=quick, seed=seed, sim_params=sim_params, real_data=None,
                          minutes=5.0 if quick else 25.0, bench_seed=bench)
            for run in runs:
                found += run(ctx).findings
        except DATA_STOPS as exc:                          # the findings after it are not stated at this value
            return [f.public() for f in found], f"{type(exc).__name__}: {exc}"
        finally:
            storage.close()
    return [f.public() for f in found], None


def sensitivity(ctx: Context) -> StageResult:
    """Each constant of :data:`SWEPT` at the other values its sources allow, the stages it decides
    rerun on the same seed and bench; each finding those stages make states whether it held at each value
    (``Finding.across``). With a junction node (a twin) the thermocouple reads the node, and β is not swept."""
    swept = [w for w in SWEPT if not (w.name == "tc_beta" and ctx.sim_params.junction_C_J_K > 0)]
    jobs, labels = [], []
    for w in swept:
        closed(ctx.stages, w.stages)
        runs = tuple(s.run for s in ctx.stages if s.name in w.stages)
        for label, updates in w.updates(ctx.sim_params, ctx.quick):
            jobs.append((ctx.sim_params.model_copy(update=updates), runs, ctx.quick, ctx.seed, ctx.bench))
            labels.append((w, label, updates))
    rows: list[list[Any]] = []
    base = {(f.claim, f.scenario): f for f in ctx.findings}
    for (w, label, updates), (found, stopped) in zip(labels, ctx.tasks.map(_variant, jobs)):
        params = ", ".join(f"{k} {x:g}" for k, x in updates.items())
        if stopped is not None:
            note = f"(the findings of the stages from here on are not stated: {stopped})"
            rows.append([w.name, label, params, note, None, None, None, ""])
        for v in found:
            f = base.get((v["claim"], v["scenario"]))
            if f is None:
                continue
            f.across.setdefault(w.name, {w.default: {"reproduced": f.reproduced, "value": f.value}})
            f.across[w.name][label] = {"reproduced": v["reproduced"], "value": v["value"]}
            rows.append([w.name, label, params, v["claim"], v["verdict"], v["value"], f.value,
                         "same" if v["reproduced"] == f.reproduced else "**moved**"])
    table = Table("sensitivity", "The constants that decide findings, at the other values their sources allow (the "
                  "stages each decides, rerun on the same seed and bench): "
                  + "; ".join(f"{w.name}: {w.source}" for w in swept),
                  ["constant", "value", "parameters", "finding", "verdict there", "key figure there",
                   "key figure at the default", ""], rows)
    keys = ["constant", "value", "parameters", "claim", "verdict", "value_there", "value_default", "moved"]
    return StageResult([table], summary={"sensitivity": [dict(zip(keys, r)) for r in rows]})

"""``smasense reproduce --seeds N``: every finding over N benches, not one.

Bench ``k`` is the whole reproduction with seed ``S + STRIDE k`` (its rigs' tolerances, its runs' noise
and setpoints) on bench ``B + STRIDE k`` (its supplies' and thermocouples' calibration errors), ``S`` the
``--seed`` and ``B`` the ``--bench-seed`` (default ``S``): bench 0 is exactly ``reproduce --seed S
--bench-seed B``. The benches are independent tasks (:mod:`smasense.tasks`: a local process pool, or a
Dask cluster with ``--scheduler``); inside a bench the stages run in order, in that task's process.

Each finding is then stated with the rate at which its rule held, the median and 5-95 % range of its key
figure (:attr:`~smasense.paper.findings.Finding.figure`) and a verdict from the rate, by this rule, written
before any run (docs/simulator.md, "Many benches"):

- **reproduced**: its rule held on at least :data:`REPRODUCED_AT` of the benches;
- **not reproduced**: on at most :data:`NOT_REPRODUCED_AT`;
- **mixed**: in between.

A finding a bench did not state (a stage could not reach it) counts as not held on that bench, and so
does every finding of a bench its own data stopped (a thermal calibration with no stable fit, a model too
few samples support): the report names the bench and why.
"""

from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from smasense.paper.pipeline import DATA_STOPS
from smasense.paper.report import BANNER, Report
from smasense.paper.reproduce import reproduce
from smasense.rig.sim import SimParams
from smasense.rig.sim.kernel import CouplingParams
from smasense.tasks import Tasks

STRIDE = 10_000                 # the seeds of one bench's runs stay below this past its own (Context's offsets)
REPRODUCED_AT, NOT_REPRODUCED_AT = 0.9, 0.1


def verdict(rate: float) -> str:
    if rate >= REPRODUCED_AT:
        return "reproduced"
    return "not reproduced" if rate <= NOT_REPRODUCED_AT else "mixed"


@dataclass(frozen=True)
class BenchJob:
    """One bench's reproduction, as a task. ``out``: where it writes (a local run keeps every bench's report
    and database); None: a temporary directory on the worker, and only its summary and report come back."""

    k: int
    seed: int
    bench_seed: int
    quick: bool
    out: str | None = None
    real_data: str | None = None
    sim_params: SimParams | None = None
    sim_params_file: str | None = None
    coupling: CouplingParams | None = None
    beside_datasheet: bool = False
    until: str | None = None


def run_bench(job: BenchJob) -> dict:
    """One bench's whole reproduction (a task): its summary, its report's text, the datasheet twin's findings
    when it runs beside it (its own reproduction, into ``datasheet/``, whatever became of the twin's), the
    seconds it took, and what stopped either, when the bench's own data could not give a model."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(job.out) if job.out else Path(tmp)
        summary, report, error = _reproduce_one(out, job)
        datasheet = ds_error = None
        if job.beside_datasheet:
            ds, _, ds_error = _reproduce_one(out / "datasheet", replace(job, sim_params=None, sim_params_file=None,
                                                                        coupling=None))
            datasheet = ds["findings"]
        return {"k": job.k, "seed": job.seed, "bench_seed": job.bench_seed, "summary": summary,
                "datasheet_findings": datasheet, "report": report, "seconds": round(time.perf_counter() - t0, 1),
                "error": error, "datasheet_error": ds_error}


def _reproduce_one(out: Path, job: BenchJob) -> tuple[dict, str, str | None]:
    """One reproduction of ``job`` into ``out``: its summary, its report, and what stopped it (None: nothing).
    What a bench's own data cannot give (an unstable thermal fit, a model too few samples support) is that
    bench's result, stated; a bug is raised."""
    try:
        with Tasks(1) as tasks:
            path = reproduce(out, quick=job.quick, seed=job.seed, bench_seed=job.bench_seed, tasks=tasks,
                             real_data=Path(job.real_data) if job.real_data else None, sim_params=job.sim_params,
                             sim_params_file=job.sim_params_file, coupling=job.coupling, until=job.until)
    except DATA_STOPS as exc:
        return {"findings": []}, "", f"{type(exc).__name__}: {exc}"
    return json.loads((out / "summary.json").read_text()), path.read_text(), None


def bench_jobs(n: int, job: BenchJob) -> list[BenchJob]:
    """The ``n`` benches of ``job`` (its ``k = 0``): seeds and bench seeds a :data:`STRIDE` apart."""
    if n < 1:
        raise ValueError(f"--seeds must be at least 1, not {n}")
    return [replace(job, k=k, seed=job.seed + STRIDE * k, bench_seed=job.bench_seed + STRIDE * k,
                    out=None if job.out is None else str(Path(job.out) / f"bench_{k}")) for k in range(n)]


def over_benches(per_bench: list[list[dict]]) -> list[dict]:
    """Each finding (``Finding.public()`` per bench, benches in order) over the benches: how often its rule
    held, its key figure's median and 5-95 % range, the verdict from the rate, and each bench's figure."""
    n = len(per_bench)
    keys: list[tuple[str, str]] = []
    for found in per_bench:
        keys += [k for f in found if (k := (f["claim"], f["scenario"])) not in keys]
    rows = []
    for claim, scenario in keys:
        stated = [next((f for f in found if (f["claim"], f["scenario"]) == (claim, scenario)), None)
                  for found in per_bench]
        first = next(f for f in stated if f is not None)
        held = sum(bool(f and f["reproduced"]) for f in stated)
        judged = sum(bool(f and f.get("judged", True)) for f in stated)
        values = [f["value"] for f in stated if f is not None and f.get("value") is not None]
        across: dict[str, dict[str, int]] = {}            # per constant swept, per value: benches it held on
        for f in stated:
            for name, by_value in (f or {}).get("across", {}).items():
                for label, v in by_value.items():
                    across.setdefault(name, {}).setdefault(label, 0)
                    across[name][label] += bool(v["reproduced"])
        rows.append({
            "claim": claim, "scenario": scenario, "rule": first["rule"], "figure": first.get("figure", ""),
            "bound": first.get("bound"), "benches": n, "stated": sum(f is not None for f in stated), "held": held,
            "judged": judged,
            "rate": held / n, "verdict": verdict(held / n) if judged else "not judged", "valued": len(values),
            "median": float(np.median(values)) if values else None,
            "p5": float(np.percentile(values, 5)) if values else None,
            "p95": float(np.percentile(values, 95)) if values else None,
            "across": across,
            "per_bench": [None if f is None else {"reproduced": f["reproduced"], "value": f.get("value")}
                          for f in stated],
        })
    return rows


HEADER = ["claim", "judged on", "rule", "held", "verdict", "key figure", "median", "5-95 % (benches with it)",
          "bench 0", "held across the sourced range (benches)"]


def _cells(r: dict) -> list:
    spread = "" if r["p5"] is None else f"{r['p5']:.3g} to {r['p95']:.3g} ({r['valued']} of {r['benches']})"
    first = r["per_bench"][0]
    held = f"{r['held']}/{r['benches']} ({r['rate']:.0%})"
    return [r["claim"], r["scenario"], r["rule"], held, f"**{r['verdict']}**",
            r["figure"] + ("" if r["bound"] is None else f" (bound {r['bound']:g})"), r["median"], spread,
            "absent" if first is None else ("held" if first["reproduced"] else "missed"),
            "; ".join(f"{name}: " + ", ".join(f"{label} {k}/{r['benches']}" for label, k in by.items())
                      for name, by in r["across"].items())]


def figure(rows: list[dict]):
    """Each finding's key figure per bench (held: filled, missed: open), its rule's bound dotted."""
    from plotly.subplots import make_subplots

    shown = [r for r in rows if r["median"] is not None]
    fig = make_subplots(rows=max(len(shown), 1), cols=1, vertical_spacing=0.3 / max(len(shown), 1),
                        subplot_titles=[f"{r['claim'][:70]}: {r['figure']}" for r in shown])
    for i, r in enumerate(shown, start=1):
        pts = [(k, b["value"], b["reproduced"]) for k, b in enumerate(r["per_bench"]) if b and b["value"] is not None]
        for held in (True, False):
            sel = [(k, v) for k, v, h in pts if h == held]
            fig.add_scatter(x=[v for _, v in sel], y=[0.0] * len(sel), text=[f"bench {k}" for k, _ in sel],
                            mode="markers", name="rule held" if held else "rule missed", legendgroup=str(held),
                            showlegend=i == 1, marker={"symbol": "circle" if held else "circle-open", "size": 10,
                                                       "color": "#1f77b4" if held else "#d62728"}, row=i, col=1)
        if r["bound"] is not None:
            fig.add_vline(x=r["bound"], line_dash="dot", row=i, col=1)
        fig.update_yaxes(visible=False, row=i, col=1)
    fig.update_layout(height=140 * max(len(shown), 1) + 120, title="Each finding's key figure on every bench",
                      legend={"orientation": "h", "y": 1.0 + 40 / (140 * max(len(shown), 1) + 120)})
    return fig


def reproduce_benches(out: Path, n: int, job: BenchJob, tasks: Tasks, progress=None,
                      on_done: Callable[[int], None] | None = None) -> Path:
    """Every bench of ``job`` on ``tasks``, then the findings over them into ``out``; returns the report's path.
    ``on_done(k)`` as bench ``k`` finishes."""
    out.mkdir(parents=True, exist_ok=True)
    jobs = bench_jobs(n, job)
    say = progress or (lambda msg: None)
    say(f"{n} benches on {tasks.where()}")
    t0 = time.perf_counter()
    results = tasks.map(run_bench, jobs, on_done=on_done)
    wall = time.perf_counter() - t0
    for r in results:                          # a bench that ran elsewhere sent its report back: keep it here
        d = out / f"bench_{r['k']}"
        for what, err in (("", r["error"]), ("datasheet twin's ", r.get("datasheet_error"))):
            if err is not None:
                say(f"bench {r['k']}: the {what}reproduction stopped: {err}")
        if r["error"] is None and not (d / "summary.json").exists():
            d.mkdir(exist_ok=True)
            (d / "README.md").write_text(r["report"])
            (d / "summary.json").write_text(json.dumps(r["summary"], indent=1, default=str))
    rows = over_benches([r["summary"]["findings"] for r in results])
    summary: dict = {"banner": BANNER, "benches": n, "ran_on": tasks.where(), "wall_s": round(wall, 1),
                     "verdict_rule": {"reproduced_at": REPRODUCED_AT, "not_reproduced_at": NOT_REPRODUCED_AT},
                     "per_bench": [{"k": r["k"], "seed": r["seed"], "bench_seed": r["bench_seed"],
                                    "seconds": r["seconds"], "error": r["error"],
                                    "datasheet_error": r.get("datasheet_error"), "findings": r["summary"]["findings"]}
                                   for r in results],
                     "findings": rows, "quick": job.quick, "until": job.until,
                     "sim_params_file": job.sim_params_file}
    rep = Report(out, title=f"smasense reproduce over {n} benches: the paper's pipeline on the simulated rig")
    rep.text(f"Each bench is the whole reproduction on its own rig tolerances, instrument and setpoints (bench k: "
             f"seed {job.seed} + {STRIDE} k, bench seed {job.bench_seed} + {STRIDE} k; its report: "
             f"`bench_k/README.md`). A finding's verdict comes from the rate at which its rule held, by a rule "
             f"written before the run: reproduced at {REPRODUCED_AT:.0%} of the benches or more, not reproduced at "
             f"{NOT_REPRODUCED_AT:.0%} or fewer, mixed between; a bench that did not state a finding counts as "
             f"not held.")
    rep.table("findings_over_benches", f"Findings over {n} benches", HEADER, [_cells(r) for r in rows])
    rep.figure("findings_over_benches", figure(rows), "each finding's key figure on every bench, its rule's bound "
               "dotted")
    if job.beside_datasheet:
        theirs = over_benches([r["datasheet_findings"] or [] for r in results])
        summary["datasheet_findings"] = theirs
        by = {(t["claim"], t["scenario"]): t for t in theirs}
        rep.table("beside_datasheet_over_benches", "Every finding on this twin beside the datasheet twin's, over the "
                  "same benches", ["claim", "judged on", "held", "verdict", "datasheet twin held", "its verdict", ""],
                  [[r["claim"], r["scenario"], f"{r['held']}/{n}", r["verdict"],
                    f"{ds['held']}/{n}" if (ds := by.get((r["claim"], r["scenario"]))) else "absent",
                    ds["verdict"] if ds else "absent", "same" if ds and ds["verdict"] == r["verdict"] else "**moved**"]
                   for r in rows])
    rep.table("benches", f"The benches ({wall:.0f} s in all on {tasks.where()})",
              ["bench", "seed", "bench seed", "findings held", "seconds", "stopped by"],
              [[r["k"], r["seed"], r["bench_seed"],
                f"{sum(f['reproduced'] for f in r['summary']['findings'])}/{len(r['summary']['findings'])}",
                r["seconds"], "; ".join(x for x in (r["error"], r.get("datasheet_error") and
                                                     f"datasheet twin: {r['datasheet_error']}") if x)]
               for r in results])
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    return rep.write()

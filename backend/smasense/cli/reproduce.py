"""``smasense reproduce``: the paper's pipeline on the simulated rig, its tables and figures written (one bench or
many, locally or on a Dask cluster)."""

from __future__ import annotations

import argparse
import sys
import time

from smasense.cli import common
from smasense.cli.common import CliError

# the full reproduction's benches by default (docs/simulator.md, "Many benches": the time on 2 cores with it)
FULL_BENCHES = 4


def add(sub) -> None:
    p = sub.add_parser("reproduce", help="run the paper's pipeline on the simulated rig; write tables and figures")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--quick", action="store_true", help="5-minute campaign runs and a 50 ms physics step")
    common.seeds(p, seed=0, bench=None, bench_help="the bench every stage runs on: its supplies' and "
                 "thermocouples' calibration errors (default: --seed; docs/simulator.md, 'One bench')")
    p.add_argument("--real-data", default=None,
                   help="a directory of the group's ezloophw recordings, compared in the families table "
                        "(without it the table is of simulated data only)")
    common.sim_params(p, "a JSON/TOML file of simulator parameters, or a twin's TOML (docs/twin.md): then every "
                         "stage runs again on the datasheet twin (into OUT/datasheet) and each finding is stated "
                         "beside its datasheet counterpart")
    p.add_argument("--no-datasheet", action="store_true",
                   help="with a twin's TOML: skip the datasheet twin's run (half the time, no comparison)")
    p.add_argument("--seeds", type=int, default=None, help="repeat the whole reproduction on N benches, each its "
                   "own rig tolerances, instrument and setpoints, and state each finding's rate over them "
                   f"(default: 1 with --quick, {FULL_BENCHES} without; docs/simulator.md, 'Many benches')")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: the machine's cores for "
                   "several benches, two for one)")
    common.scheduler(p, "the benches (or one bench's runs)")
    p.add_argument("--until", default=None, metavar="STAGE", help="stop after this stage (the stages before it "
                   "run too)")
    common.progress(p, quiet="no progress bar and no stage lines")
    common.log_level(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from smasense.paper.benches import BenchJob, reproduce_benches
    from smasense.paper.reproduce import check_coupling, reproduce, stages_until
    from smasense.rig.sim import load_params
    from smasense.rig.sim.rig import load_coupling
    from smasense.tasks import SchedulerError, Tasks, cores

    try:
        params = load_params(args.sim_params)
        coupling = load_coupling(args.sim_params, "sim:pair")     # a twin's TOML: the pair's coupling
        check_coupling(coupling)
    except (ValueError, OSError) as exc:
        raise CliError(f"--sim-params: {exc}")
    try:
        stages = stages_until(args.until)
    except ValueError as exc:
        raise CliError(f"--until: {exc}")
    n = args.seeds if args.seeds is not None else (1 if args.quick else FULL_BENCHES)
    if n < 1 or (args.workers is not None and args.workers < 1):
        raise CliError("--seeds and --workers must be at least 1")
    twin = coupling is not None            # an identified twin: every finding beside the datasheet twin's
    t0 = time.monotonic()
    beside = twin and not args.no_datasheet
    real_data = Path(args.real_data) if args.real_data else None
    tasks = Tasks(args.workers or (min(n, cores()) if n > 1 else min(2, cores())), args.scheduler,
                  args.scheduler_timeout)
    try:
        with tasks:
            if n > 1:
                with common.bar(args, total=n, unit="bench") as bar:
                    def done(k: int) -> None:
                        bar.update(1)
                        if not args.quiet:
                            bar.write(f"[{time.monotonic() - t0:6.1f} s] bench {k} done", file=sys.stderr)

                    bench = args.seed if args.bench_seed is None else args.bench_seed
                    path = reproduce_benches(
                        Path(args.out), n,
                        BenchJob(k=0, seed=args.seed, bench_seed=bench, quick=args.quick,
                                 out=None if args.scheduler else args.out,
                                 real_data=args.real_data, sim_params=params, sim_params_file=args.sim_params,
                                 coupling=coupling, beside_datasheet=beside, until=args.until),
                        tasks, progress=None if args.quiet else lambda m: bar.write(m, file=sys.stderr), on_done=done)
            else:
                # each stage's start is a step; beside the datasheet twin, its stages and the step that starts them
                with common.bar(args, total=len(stages) * 2 + 1 if beside else len(stages), unit="stage") as bar:
                    started: list[str] = []

                    def progress(msg: str) -> None:       # called as each stage starts: the one before is done
                        if started:
                            bar.update(1)
                        started.append(msg)
                        if not args.quiet:
                            bar.write(f"[{time.monotonic() - t0:6.1f} s] {msg}", file=sys.stderr)

                    path = reproduce(Path(args.out), quick=args.quick, seed=args.seed, bench_seed=args.bench_seed,
                                     progress=progress, tasks=tasks, real_data=real_data, sim_params=params,
                                     sim_params_file=args.sim_params, coupling=coupling, beside_datasheet=beside,
                                     until=args.until)
                    bar.update(bar.total - bar.n)
    except SchedulerError as exc:
        raise CliError(f"--scheduler: {exc}")
    print(f"wrote {path} (tables .md/.csv, figures .html) - numbers from the simulated rig")
    return 0

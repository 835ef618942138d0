"""smasense: lab software for soft robots driven by shape memory alloy muscles. Serve the dashboard and
API on a rig (the simulated one by default), write a simulated dataset, emulate instruments for a
hardware rig file, import a recording, export a run, or reproduce the paper's pipeline. "smasense COMMAND --help"
gives each command's options; README.md walks through them."""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
import time
from pathlib import Path

# One BLAS thread per process, set before NumPy loads (docs/architecture.md, "Threads"): OpenBLAS's workers
# spin while they wait, so on the bench's two cores a model fit beside the control loop took the loop's core,
# and an MLP fit ran 3x slower with two (6.5 s against 2.3 s on an idle machine). An explicit value is kept.
for _blas in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_blas, "1")

log = logging.getLogger("smasense")


class CliError(Exception):
    """A command refused: :func:`main` prints its message after the command's name on stderr (``smasense
    import: ...``) and exits with 2, having changed nothing a later run depends on."""


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from smasense.api import create_app
    from smasense.config import Settings

    overrides = {
        k: v
        for k, v in {
            "host": args.host,
            "port": args.port,
            "rig": args.rig,
            "db_url": args.db,
            "sim_speed": args.sim_speed,
            "rate_hz": args.rate_hz,
            "sim_seed": args.seed,
            "sim_bench_seed": args.bench_seed,
            "sim_params": args.sim_params,
            "rig_id": args.rig_id,
            "foxglove_port": args.foxglove_port,
            "foxglove_host": args.foxglove_host,
            "foxglove_allow_remote": args.foxglove_allow_remote or None,
            "allowed_hosts": args.allow_host,
        }.items()
        if v is not None
    }
    try:
        settings = Settings(**overrides)
    except ValueError as exc:                 # pydantic's ValidationError: the field and the reason
        raise CliError(f"bad settings: {exc}")
    from smasense.jit import cache_is_warm
    from smasense.rig.base import RigError
    from smasense.rig.factory import build_rig
    if settings.rig.startswith("sim") and not cache_is_warm():
        print("smasense: compiling the simulator's kernels: once after an install or an upgrade, about a minute "
              "(make run does it at install)...", flush=True)
    t_build = time.monotonic()
    try:
        rig = build_rig(settings)
    except (RigError, ValueError, OSError) as exc:  # a rig that cannot be built or reached: say why, exit 2
        raise CliError(f"{exc}")
    print(f"smasense: rig ready in {time.monotonic() - t_build:.1f} s ({rig.describe().name}); opening the database "
          "and starting the loop...", flush=True)
    app = create_app(settings, rig=rig)
    announce = [f"smasense: dashboard on http://{settings.host}:{settings.port}/  (rig: {settings.rig}, "
                f"db: {settings.db_url})"]
    if settings.foxglove_port is not None:
        announce.append(f"smasense: Foxglove live view on ws://{settings.foxglove_host}:{settings.foxglove_port} "
                        "(Foxglove: Open connection > Foxglove WebSocket; no authentication)")

    class Announcing(uvicorn.Server):
        """Says where the dashboard is once the server listens, not before."""

        async def startup(self, sockets=None) -> None:
            await super().startup(sockets=sockets)
            if self.started:
                print("\n".join(announce), flush=True)

    server = Announcing(uvicorn.Config(app, host=settings.host, port=settings.port, log_level=args.log_level,
                                       ws="websockets-sansio", timeout_graceful_shutdown=1))
    code = 0
    try:
        # SIGTERM/SIGINT: uvicorn shuts the app down (run stopped, samples flushed, output off), then re-raises
        server.run()
        code = 0 if server.started else 3          # uvicorn's own code for a server that never started
    except KeyboardInterrupt:
        code = 130
    # everything is written and closed by now; skip the interpreter's slow teardown of numba and pyarrow
    # so that a stop signal exits within a second (docs/reliability.md)
    sys.stdout.flush()
    sys.stderr.flush()
    logging.shutdown()
    os._exit(code)


def _prepare(args: argparse.Namespace) -> int:
    from smasense.jit import cache_dir, cache_is_warm
    from smasense.rig.base import SimClock
    from smasense.rig.sim.rig import SimulatedRig

    if cache_is_warm():
        print(f"smasense prepare: the simulator's kernels are compiled ({cache_dir()})")
        return 0
    print("smasense prepare: compiling the simulator's kernels (about a minute, once)...", flush=True)
    t0 = time.monotonic()
    SimulatedRig(seed=0, clock=SimClock(None)).close()       # builds, and so compiles, every kernel a read calls
    print(f"smasense prepare: compiled in {time.monotonic() - t0:.0f} s into {cache_dir()}")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from smasense.control.babbling import BabblingParams
    from smasense.control.batch import (  # noqa: F401
        calibrate_thermal,
        new_sim_rig,
        simulate_babbling,
    )
    from smasense.control.plans import ThermalCalibrationParams
    from smasense.datasets.exports import write_samples
    from smasense.rig.sim import load_params

    out = Path(args.out)
    if out.suffix not in (".csv", ".parquet"):
        raise CliError("--out must end in .csv or .parquet")
    try:
        overrides = {"physics_dt_s": args.physics_dt} if args.physics_dt is not None else {}
        sim_params = load_params(args.sim_params, **overrides)
    except (ValueError, OSError) as exc:      # unreadable file, bad TOML/JSON, a parameter out of range
        raise CliError(f"bad --sim-params: {exc}")
    with _bar(args, total=args.duration, unit="sim s") as bar:
        def progress(t: float) -> None:
            bar.update(max(0.0, min(t, args.duration) - bar.n))

        estimator = thermal_model = None
        if args.db:
            from smasense.estimation.live_estimator import LiveEstimator
            from smasense.experiments.supervision import thermal_model_from_record
            from smasense.storage import Storage

            storage = Storage(args.db)
            estimator = LiveEstimator.from_active(storage.active_models())
            record = storage.latest_thermal_model()
            thermal_model = thermal_model_from_record(record) if record else None
            storage.close()
        if args.kind == "babbling":
            try:
                params = BabblingParams(T_max=args.t_max, plate_mm=args.plate_mm, duration_s=args.duration,
                                        seed=args.seed, hold_s=args.hold_s, gamma=args.gamma)
            except ValueError as exc:
                raise CliError(f"{exc}")
            samples, info = simulate_babbling(params, seed=args.seed, rate_hz=args.rate_hz, progress=progress,
                                              sim_params=sim_params, thermal_model=thermal_model, estimator=estimator,
                                              instrument_seed=args.bench_seed)
        elif args.kind == "contact_test":
            from smasense.control.batch import simulate_press_test

            samples = simulate_press_test(seed=args.seed, rate_hz=args.rate_hz, sim_params=sim_params,
                                          hold_s=args.duration / 5, instrument_seed=args.bench_seed)
            info = {"end_reason": "completed"}
        else:
            hold = args.duration / 9
            rig = new_sim_rig(args.seed, plate_mm=args.plate_mm, params=sim_params, instrument_seed=args.bench_seed)
            _, samples = calibrate_thermal(rig, rate_hz=args.rate_hz, params=ThermalCalibrationParams(hold_s=hold),
                                           progress=progress)
            info = {"end_reason": "completed"}
        bar.update(args.duration - bar.n)
    write_samples(samples, out)
    print(f"wrote {len(samples)} samples ({samples[-1]['t']:.1f} s simulated) to {out}: {info['end_reason']}")
    return 0


# the full reproduction's benches by default (docs/simulator.md, "Many benches": the time on 2 cores with it)
FULL_BENCHES = 4


def _reproduce(args: argparse.Namespace) -> int:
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
                with _bar(args, total=n, unit="bench") as bar:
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
                with _bar(args, total=len(stages) * 2 + 1 if beside else len(stages), unit="stage") as bar:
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


def _positive(text: str) -> float:
    """An argument that must be a number of seconds above zero."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} must be above 0")
    return value


def _count(lo: int, hi: int):
    """An argument that must be a whole number in [lo, hi]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{text} must be in {lo}..{hi}")
        return value
    return parse


def _unwritable(path: str | None) -> str | None:
    """Why ``path`` cannot be written (checked before the work, not after it): None when it can."""
    if path is None:
        return None
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        return f"{path} is a directory"
    if not parent.is_dir():
        return f"{parent} is not a directory (create it first)"
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        return f"{path} cannot be written"
    return None


def _bar(args: argparse.Namespace, **kw):
    """A tqdm progress bar on stderr: shown on a terminal (or with ``--progress``), never with ``--quiet``."""
    from tqdm import tqdm

    shown = not getattr(args, "quiet", False) and (sys.stderr.isatty() or getattr(args, "progress", False))
    return tqdm(disable=not shown, file=sys.stderr, mininterval=0.5, **kw)


def _import(args: argparse.Namespace) -> int:
    from pathlib import Path

    from smasense.config import Settings
    from smasense.datasets import worker as import_worker
    from smasense.datasets.imports import import_dataset
    from smasense.errors import DatasetError
    from smasense.storage import Storage

    path = Path(args.file)
    if not path.is_file():
        raise CliError(f"{path} is not a file")
    mapping = None
    if args.actuator or args.temperature or args.tags:
        try:
            tags = [int(t) for t in (args.tags or "").replace(" ", "").split(",") if t]
        except ValueError:
            raise CliError("--tags must be comma-separated integers")
        mapping = {
            "actuator": args.actuator,
            "temperature": args.temperature,
            "tags": tags,
            "theta_sign": args.theta_sign,
        }
    settings = Settings(**({"db_url": args.db} if args.db else {}))
    storage = Storage(settings.db_url)
    with _bar(args, unit="samples", desc=f"importing {path.name}") as bar:
        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        try:
            run = import_dataset(storage, path, path.name, fmt=args.format, mapping=mapping,
                                 progress=progress)
        except DatasetError as exc:
            bar.close()
            raise CliError(f"{path.name}: {exc}")
        finally:
            storage.close()
            import_worker.shutdown()           # the worker ends with the command, not when the interpreter is torn down
    layout = (run["rig"] or {}).get("layout")
    coils = f", {len(layout['actuators'])} actuators and {len(layout['limbs'])} limbs" if layout else ""
    print(f"imported {path.name} as run {run['id']} ({run['n_samples']} samples, format {run['params']['format']}"
          f"{coils}) into {settings.db_url}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from pathlib import Path

    from smasense.config import Settings
    from smasense.datasets.exports import EXPORT_FORMATS, write_run
    from smasense.datasets.run_export import counted, run_export
    from smasense.errors import ParamError, RunNotFound
    from smasense.storage import Storage

    out = Path(args.out)
    fmt = args.format or next((f for f, (_, suffix) in EXPORT_FORMATS.items() if out.suffix == suffix), None)
    if fmt is None:
        raise CliError(f"give --format ({', '.join(EXPORT_FORMATS)}) or an --out ending in one of "
                       f"{', '.join(s for _, s in EXPORT_FORMATS.values())}")
    settings = Settings(**({"db_url": args.db} if args.db else {}))
    storage = Storage(settings.db_url)
    partial = out.with_name(out.name + ".partial")     # the file appears whole or not at all
    try:
        export = run_export(storage, args.run_id)
        out.parent.mkdir(parents=True, exist_ok=True)
        with _bar(args, total=export.n_samples or None, unit="samples", desc=f"run {args.run_id} to {fmt}") as bar, \
                open(partial, "wb") as f:
            n = write_run(export, fmt, f, counted(export.samples, bar))
        partial.replace(out)
    except (RunNotFound, ParamError) as exc:
        partial.unlink(missing_ok=True)
        raise CliError(f"{exc}")
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    finally:
        storage.close()
    print(f"wrote run {args.run_id} ({n} samples, {fmt}) to {out}")
    return 0


def _emulate(args: argparse.Namespace) -> int:
    import signal
    import threading

    from smasense.emulate.board import FirmwareError
    from smasense.emulate.emulator import Emulator
    from smasense.rig.sim import load_params
    from smasense.rig.sim.rig import load_coupling

    try:
        params = load_params(args.sim_params)
        coupling = load_coupling(args.sim_params, args.rig)
    except (ValueError, OSError) as exc:
        raise CliError(f"--sim-params: {exc}")
    try:
        em = Emulator(args.rig, seed=args.seed, speed=args.speed, params=params, profile=args.profile,
                      bench_seed=args.bench_seed, coupling=coupling, board=args.board).start()
    except (ValueError, FirmwareError) as exc:         # FirmwareError: the firmware did not build (no g++)
        raise CliError(f"{exc}")
    close = em.close
    try:
        for spec in args.fault or []:       # psu.mute, thermocouple.silent; with several, thermocouple.fwd.silent
            group, _, rest = spec.partition(".")
            name, _, fault = rest.rpartition(".")
            em.set_faults({group: {name: {fault: True}} if name else {fault: True}})
    except (ValueError, TypeError) as exc:
        em.close()
        raise CliError(f"--fault: {exc}")
    path = em.write_rig_file(args.rig_file)
    sensors = "\n".join(f"  {kind} {name}  {d.where()}" for kind, devices in em.instruments.items()
                         for name, d in devices.items())
    n = len(em.bench.channels)
    coils = (f"  board   {em.board.path} (the firmware's host build; {n} channel{'s' if n > 1 else ''} in use)"
             if em.board is not None else
             f"  supply  {em.psu.resource if em.psu else ''} ({em.profile}, {n} channel{'s' if n > 1 else ''})")
    print(f"smasense emulate: {args.rig} instruments up; rig description in {path}\n"
          f"{coils}\n{sensors}\n"
          f"  control {em.control.url}  (GET /state, PUT /scenario, POST /push, PUT /faults)\n"
          f"then: smasense serve --rig {path}", flush=True)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    stop.wait()
    close()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smasense", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    serve = sub.add_parser("serve", help="serve the dashboard and API")
    serve.add_argument("--host", help="bind address (default 127.0.0.1, or SMASENSE_HOST)")
    serve.add_argument("--allow-host", action="append", metavar="NAME",
                       help="a host name requests may carry besides the loopback names and the bind address "
                            "(the LAN name or a proxy's; repeat for more; SMASENSE_ALLOWED_HOSTS)")
    serve.add_argument("--port", type=int, help="port (default 8000, or SMASENSE_PORT)")
    serve.add_argument(
        "--rig",
        help="'sim' (default, one coil), 'sim:pair' (coils on both edges), 'sim:two-limbs' (the group's rig) or a rig description file (SMASENSE_RIG)",  # noqa: E501
    )
    serve.add_argument("--db", help="database URL (default sqlite:///./data/smasense.db, SMASENSE_DB_URL)")
    serve.add_argument("--sim-speed", type=float, help="simulated seconds per wall second (SMASENSE_SIM_SPEED)")
    serve.add_argument("--rate-hz", type=float, help="control loop rate (default 20, SMASENSE_RATE_HZ)")
    serve.add_argument("--seed", type=int, help="simulator seed (SMASENSE_SIM_SEED)")
    serve.add_argument("--bench-seed", type=int, help="the simulated bench: its supplies' and thermocouples' "
                       "calibration errors (default 0, SMASENSE_SIM_BENCH_SEED; docs/simulator.md, 'One bench')")
    serve.add_argument("--rig-id", help="name of this rig in a shared database (SMASENSE_RIG_ID)")
    serve.add_argument("--sim-params", help="JSON/TOML file overriding simulator parameters (SMASENSE_SIM_PARAMS)")
    serve.add_argument("--foxglove-port", type=int, help="also publish the live stream to the Foxglove app on this "
                       "port (SMASENSE_FOXGLOVE_PORT); no authentication: loopback only unless allowed")
    serve.add_argument("--foxglove-host", help="the Foxglove server's bind address (default 127.0.0.1)")
    serve.add_argument("--foxglove-allow-remote", action="store_true",
                       help="allow a non-loopback --foxglove-host (anyone who reaches it sees the rig)")
    serve.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    serve.set_defaults(func=_serve)

    sim = sub.add_parser("simulate", help="write a simulated dataset without a server, as fast as possible")
    sim.add_argument("--kind", choices=["babbling", "thermal_calibration", "contact_test"], default="babbling",
                     help="contact_test: voltage holds with random finger pushes (force pulses)")
    sim.add_argument("--duration", type=float, default=600.0, help="simulated seconds")
    sim.add_argument("--t-max", type=float, default=100.0, help="supervisor T_max, degC")
    sim.add_argument("--gamma", type=float, default=0.8)
    sim.add_argument("--hold-s", type=float, default=60.0, help="hold per setpoint, s")
    sim.add_argument("--plate-mm", type=float, default=None, help="plate distance, mm (default: no plate)")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--bench-seed", type=int, default=0, help="the bench: its supplies' and thermocouples' "
                     "calibration errors, shared by every run given the same one (docs/simulator.md, 'One bench')")
    sim.add_argument("--rate-hz", type=float, default=20.0)
    sim.add_argument("--sim-params", help="JSON/TOML file overriding simulator parameters")
    sim.add_argument("--physics-dt", type=float, default=None,
                     help="physics step, s (default 0.01; 0.05 is twice as fast and keeps the phenomena)")
    sim.add_argument("--db", help="database URL: run its active estimator models in the loop and use its latest "
                     "thermal model, as the server would (default: none, and a thermal model calibrated first)")
    sim.add_argument("--out", required=True, help="FILE.csv or FILE.parquet")
    sim.add_argument("--progress", action="store_true", help="show the progress bar even when not on a terminal")
    sim.add_argument("--quiet", action="store_true")
    sim.add_argument("--log-level", default="warning", choices=["debug", "info", "warning", "error"])
    sim.set_defaults(func=_simulate)

    emu = sub.add_parser("emulate", help="physics-backed instruments on loopback for `serve --rig FILE`")
    emu.add_argument("--rig-file", default="emulated-rig.toml", help="where to write the rig description")
    emu.add_argument("--rig", default="sim", choices=["sim", "sim:pair", "sim:two-limbs"],
                     help="the physics behind the instruments: one coil (default), the pair, or the group's two limbs "
                          "(a supply channel and a thermocouple per coil, a camera and a force plate per limb)")
    emu.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second")
    emu.add_argument("--seed", type=int, default=None)
    emu.add_argument("--bench-seed", type=int, default=0, help="the bench: its supplies' and thermocouples' "
                     "calibration errors (docs/simulator.md, 'One bench')")
    emu.add_argument("--sim-params", help="JSON/TOML file overriding simulator parameters")
    emu.add_argument("--profile", choices=["generic", "rigol_dp800", "keysight_e36xx"],
                     help="the SCPI dialect the rig description asks the driver to speak (the supply answers all; "
                          "default generic for one coil, rigol_dp800 for several)")
    emu.add_argument("--board", action="store_true",
                     help="the coils on the board's firmware (its host build on a pseudo-terminal; docs/firmware.md) "
                          "instead of a supply and thermocouples")
    emu.add_argument("--fault", action="append",
                     help="start with a fault on: psu.mute, thermocouple.silent (several: thermocouple.fwd.silent)")
    emu.add_argument("--log-level", default="warning", choices=["debug", "info", "warning", "error"])
    emu.set_defaults(func=_emulate)

    prep = sub.add_parser("prepare", help="compile the simulator's kernels now, once, so the first serve starts "
                                          "in seconds (make run and make test do it at install)")
    prep.add_argument("--log-level", default="warning", choices=["debug", "info", "warning", "error"])
    prep.set_defaults(func=_prepare)

    imp = sub.add_parser("import", help="import a recording (CSV, Parquet, ezloophw log) as a run")
    imp.add_argument("file")
    imp.add_argument("--format", choices=["csv", "parquet", "ezloophw"], help="default: detected")
    imp.add_argument("--db", help="database URL (default SMASENSE_DB_URL or ./data/smasense.db)")
    imp.add_argument("--actuator", help="ezloophw: one coil, e.g. limb0_rev, as a one-coil run (default: the whole "
                     "rig, every coil and limb, columns named <column>.<name>)")
    imp.add_argument("--temperature", help="ezloophw: thermocouple column, e.g. MCPtemp_0")
    imp.add_argument("--tags", help="ezloophw: ordered tag ids along the limb, e.g. 101,102,103,104,105")
    imp.add_argument("--theta-sign", type=int, default=1, choices=[1, -1])
    imp.add_argument("--progress", action="store_true", help="show the progress bar even when not on a terminal")
    imp.add_argument("--quiet", action="store_true")
    imp.add_argument("--log-level", default="warning", choices=["debug", "info", "warning", "error"])
    imp.set_defaults(func=_import)

    ex = sub.add_parser(
        "export", help="write one run's samples as CSV, Parquet, MCAP (Foxglove, PlotJuggler) or MATLAB .mat"
    )
    ex.add_argument("run_id", type=int, metavar="RUN_ID")
    ex.add_argument("--format", choices=["csv", "parquet", "mcap", "mat"], help="default: from --out's suffix")
    ex.add_argument("--out", required=True, help="FILE.csv, .parquet, .mcap or .mat")
    ex.add_argument("--db", help="database URL (default SMASENSE_DB_URL or ./data/smasense.db)")
    ex.add_argument("--progress", action="store_true", help="show the progress bar even when not on a terminal")
    ex.add_argument("--quiet", action="store_true")
    ex.add_argument("--log-level", default="warning", choices=["debug", "info", "warning", "error"])
    ex.set_defaults(func=_export)

    rep = sub.add_parser("reproduce", help="run the paper's pipeline on the simulated rig; write tables and figures")
    rep.add_argument("--out", required=True, help="output directory")
    rep.add_argument("--quick", action="store_true", help="5-minute campaign runs and a 50 ms physics step")
    rep.add_argument("--seed", type=int, default=0)
    rep.add_argument("--bench-seed", type=int, default=None, help="the bench every stage runs on: its supplies' and "
                     "thermocouples' calibration errors (default: --seed; docs/simulator.md, 'One bench')")
    rep.add_argument("--real-data", default=None,
                     help="a directory of the group's ezloophw recordings, compared in the families table "
                          "(without it the table is of simulated data only)")
    rep.add_argument("--sim-params", default=None,
                     help="a JSON/TOML file of simulator parameters, or a twin's TOML (docs/twin.md): then every "
                          "stage runs again on the datasheet twin (into OUT/datasheet) and each finding is "
                          "stated beside its datasheet counterpart")
    rep.add_argument("--no-datasheet", action="store_true",
                     help="with a twin's TOML: skip the datasheet twin's run (half the time, no comparison)")
    rep.add_argument("--seeds", type=int, default=None, help="repeat the whole reproduction on N benches, each its "
                     "own rig tolerances, instrument and setpoints, and state each finding's rate over them "
                     f"(default: 1 with --quick, {FULL_BENCHES} without; docs/simulator.md, 'Many benches')")
    rep.add_argument("--workers", type=int, default=None, help="local processes (default: the machine's cores for "
                     "several benches, two for one)")
    rep.add_argument("--scheduler", default=None, help="a Dask scheduler's address (tcp://HOST:8786): the benches "
                     "(or one bench's runs) run on that cluster (pip install 'smasense[cluster]')")
    rep.add_argument("--scheduler-timeout", type=_positive, default=10.0, metavar="S", help="how long the "
                     "scheduler may take to answer before reproduce gives up, writing nothing (default 10 s)")
    rep.add_argument("--until", default=None, metavar="STAGE", help="stop after this stage (the stages before it "
                     "run too)")
    rep.add_argument("--progress", action="store_true", help="show the progress bar even when not on a terminal")
    rep.add_argument("--quiet", action="store_true", help="no progress bar and no stage lines")
    rep.add_argument("--log-level", default="warning", choices=["debug", "info", "warning", "error"])
    rep.set_defaults(func=_reproduce)

    twin = sub.add_parser("twin", help="identify the twin on the lab's recordings, replay one, or check it on one "
                                       "left out")
    tsub = twin.add_subparsers(dest="twin_command", required=True)
    for name, helptext in (("fit", "fit the twin's free parameters to recordings; write the twin's TOML"),
                           ("replay", "run a recording's command through a twin; write the simulated columns"),
                           ("check", "leave one file out: fit on the others, judge on it, beside the datasheet twin")):
        t = tsub.add_parser(name, help=helptext)
        t.add_argument("files", nargs=1 if name == "replay" else "+", help="ezloophw recordings of the two-limb rig")
        t.add_argument("--out", required=name != "check", help="the TOML (fit), CSV (replay) or JSON report (check)")
        if name != "fit":
            t.add_argument("--params", help="a twin's TOML (without it: the datasheet twin)")
        if name == "replay":
            t.add_argument("--figure", help="also write the twin over the recording as an HTML figure (plotly.min.js "
                                            "beside it)")
        if name != "replay":
            t.add_argument("--starts", type=_count(1, 64), default=4, help="least-squares starts, run in parallel "
                           "(1-64)")
            t.add_argument("--workers", type=_count(1, 256), default=None, help="processes (default: the machine's "
                           "cores)")
            t.add_argument("--scheduler", default=None, help="a Dask scheduler's address (tcp://HOST:8786): the "
                           "starts run on that cluster (pip install 'smasense[cluster]')")
            t.add_argument("--scheduler-timeout", type=_positive, default=10.0, metavar="S", help="how long the "
                           "scheduler may take to answer, its handshake included, before giving up, writing "
                           "nothing (default 10 s)")
            t.add_argument("--max-evaluations", type=_count(1, 100_000), default=60,
                           help="function evaluations per start (1-100000)")
            t.add_argument("--seed", type=int, default=0, help="draws the starts after the first")
        t.add_argument("--log-level", default="warning", choices=["debug", "info", "warning", "error"])
        t.set_defaults(func=_twin)
    return parser


def _twin(args: argparse.Namespace) -> int:
    """``twin fit``, ``twin replay`` and ``twin check`` (docs/twin.md)."""
    import json

    from smasense.errors import DatasetError
    from smasense.tasks import SchedulerError
    from smasense.twin import files, identify, recording, replay

    bad_out = _unwritable(args.out)
    if bad_out:
        raise CliError(f"--out: {bad_out}")
    try:
        recs = [recording.load(f) for f in args.files]
    except (DatasetError, OSError) as exc:
        raise CliError(f"{exc}")
    if args.twin_command == "fit":
        try:
            fit = identify.fit(recs, n_starts=args.starts, workers=args.workers, max_nfev=args.max_evaluations,
                               seed=args.seed, scheduler=args.scheduler, scheduler_timeout_s=args.scheduler_timeout)
        except SchedulerError as exc:
            raise CliError(f"--scheduler: {exc}")
        path = files.write(args.out, fit)
        for name in identify.NAMES:
            sd = fit.std[name]
            print(f"  {name:24s} {fit.values[name]:11.5g}  +- {'at a bound' if sd is None else f'{sd:.3g}'}")
        print(f"smasense twin fit: {len(recs)} file(s), {fit.starts} starts, {fit.nfev} evaluations; wrote {path}")
        return 0
    try:
        twin = files.read(args.params)[0] if args.params else replay.Twin()
    except (ValueError, OSError) as exc:
        raise CliError(f"--params: {exc}")
    if args.twin_command == "replay":
        (rec,) = recs
        sim = replay.replay(rec, twin)
        cols = replay.as_recorded(rec, sim)
        if args.figure:
            replay.figure(rec, sim, f"{rec.name}: {'twin ' + args.params if args.params else 'datasheet twin'} over "
                          "the recording").write_html(args.figure, include_plotlyjs="directory")
        replay.write_csv(args.out, cols)
        print(f"smasense twin replay: {len(rec.t)} rows of {rec.name} through the twin; wrote {args.out}")
        return 0
    # check: leave one file out, the identified twin beside the datasheet twin on the file it never saw; each fold
    # printed and written as it ends (a stopped check keeps what it finished), as JSON a browser or jq reads
    if len(recs) < 2:
        print("smasense twin check: leaving one file out needs two files or more; with one, only the datasheet "
              "twin is judged on it (identified: null)", file=sys.stderr)
    report = []
    t0 = time.monotonic()
    for k, held in enumerate(recs):
        train = recs[:k] + recs[k + 1:]
        if train:
            print(f"smasense twin check: fold {k + 1}/{len(recs)}: fitting on {len(train)} file(s), judging on "
                  f"{held.name} [{time.monotonic() - t0:.0f} s]", file=sys.stderr, flush=True)
        try:
            held_fit = identify.fit(train, n_starts=args.starts, workers=args.workers, max_nfev=args.max_evaluations,
                                    seed=args.seed, scheduler=args.scheduler,
                                    scheduler_timeout_s=args.scheduler_timeout) if train else None
        except SchedulerError as exc:
            raise CliError(f"--scheduler: {exc}")
        row = _finite({"held_out": held.name, "fitted_on": [r.name for r in train],
                       "datasheet": identify.metrics(held, replay.Twin()),
                       "identified": identify.metrics(held, held_fit.twin()) if held_fit else None})
        report.append(row)
        print(json.dumps(row, allow_nan=False), flush=True)
        if args.out:                        # the folds so far, a whole JSON document each time
            tmp = Path(args.out).with_name(Path(args.out).name + ".tmp")
            tmp.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
            tmp.replace(args.out)
    print(f"smasense twin check: {len(recs)} fold(s) in {time.monotonic() - t0:.0f} s", file=sys.stderr)
    return 0


def _finite(value):
    """``value`` with every NaN or infinity as None: JSON has no NaN (jq and a browser refuse the file)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=getattr(logging, args.log_level.upper(), logging.INFO),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except CliError as exc:
        name = " ".join(filter(None, (args.command, getattr(args, "twin_command", None))))
        print(f"smasense {name}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""``smasense emulate``: physics-backed instruments on loopback (or the board's firmware on a pseudo-terminal) and
the rig description that ``smasense serve --rig FILE`` drives them by."""

from __future__ import annotations

import argparse

from smasense.cli import common
from smasense.cli.common import CliError


def add(sub) -> None:
    p = sub.add_parser("emulate", help="physics-backed instruments on loopback for `serve --rig FILE`")
    p.add_argument("--rig-file", default="emulated-rig.toml", help="where to write the rig description")
    p.add_argument("--rig", default="sim", choices=["sim", "sim:pair", "sim:two-limbs"],
                   help="the physics behind the instruments: one coil (default), the pair, or the group's two limbs "
                        "(a supply channel and a thermocouple per coil, a camera and a force plate per limb)")
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second")
    common.seeds(p, seed=None, bench=0)
    common.sim_params(p)
    p.add_argument("--profile", choices=["generic", "rigol_dp800", "keysight_e36xx"],
                   help="the SCPI dialect the rig description asks the driver to speak (the supply answers all; "
                        "default generic for one coil, rigol_dp800 for several)")
    p.add_argument("--board", action="store_true",
                   help="the coils on the board's firmware (its host build on a pseudo-terminal; docs/firmware.md) "
                        "instead of a supply and thermocouples")
    p.add_argument("--fault", action="append",
                   help="start with a fault on: psu.mute, thermocouple.silent (several: thermocouple.fwd.silent)")
    common.log_level(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import signal
    import threading

    from smasense.emulate.board import FirmwareError
    from smasense.emulate.emulator import Emulator, fault_from_spec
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
        for spec in args.fault or []:
            em.set_faults(fault_from_spec(spec))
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

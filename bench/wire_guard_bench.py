"""The supervisor guarding the thermocouple (the paper's law) against the same law guarding the wire's
estimate (a two-node model, docs/thermal.md), on the identified twin, over the supervisor bench's plans
(bench/supervisor_bench.py: 12 setpoints of 40 s, 10-45 deg on one coil, the layout's default range on
others): the wire's true peak over T_max, the estimate's error, the tracking cost; per actuator on rigs
with several.

    .venv/bin/python bench/wire_guard_bench.py [--seeds 1 2 3] [--t-max 90 100 110] [--rho 0.33 own]
        [--rig sim | sim:two-limbs] [--sim-params examples/twin_group_rig.toml | --datasheet]

``--rho own`` tells each coil's fit the share its junction has in the simulator (the twin's identified
conductances): the best a researcher who knew it could do.
"""

import argparse
from pathlib import Path

from smasense.paper.laws import compare_guards
from smasense.rig.sim import physics as ph
from smasense.rig.sim.document import load_params
from smasense.rig.sim.rig import built_in, load_coupling

TWIN = Path(__file__).resolve().parents[1] / "examples" / "twin_group_rig.toml"


def own_shares(rig: str, sp, coupling) -> dict[str, float]:
    r = built_in(rig, sp, coupling, seed=0)
    out = {}
    for k, name in enumerate(r.names):
        G_wj, G_ja = float(r.K[k, ph.K_GWJ]), float(r.K[k, ph.K_GJA])
        out[name] = round(G_wj / (G_wj + G_ja), 3) if r.K[k, ph.K_CJ] > 0 else float(r.K[k, ph.K_TC_BETA])
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--t-max", type=float, nargs="+", default=[90.0, 100.0, 110.0])
    ap.add_argument("--rho", nargs="+", default=["0.33"], help="the junction shares the fits are told, or 'own'")
    ap.add_argument("--rig", default="sim", help="a built-in rig: sim, sim:pair, sim:two-limbs")
    ap.add_argument("--sim-params", default=str(TWIN), help="the twin (default: the lab's identified one)")
    ap.add_argument("--datasheet", action="store_true", help="the datasheet twin instead (no --sim-params)")
    args = ap.parse_args()
    sp = None if args.datasheet else load_params(args.sim_params)
    coupling = None if args.datasheet else load_coupling(args.sim_params, args.rig)
    own = own_shares(args.rig, sp, coupling)
    print(f"rig {args.rig}; each coil's own share: {own}")
    print("| T_max | rho | guard | actuator | wire peak - T_max (degC), per seed | thermocouple peak - T_max | "
          "estimate RMS / max over / max under (degC) | limiting (s of 480) | tracking error (deg) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for T_max in args.t_max:
        for rho_arg in args.rho:
            rho = own if rho_arg == "own" else float(rho_arg)
            runs = [compare_guards(seed=s, T_max=T_max, sim_params=sp, rho=rho, rig=args.rig, coupling=coupling)
                    for s in args.seeds]
            for guard in ("thermocouple", "wire"):
                track = sum(r[guard]["mean_tracking_error_deg"] for r in runs) / len(runs)
                for a in own:
                    g = [r[guard]["actuators"][a] for r in runs]
                    n = len(g)
                    peaks = ", ".join(f"{x['wire_peak_minus_T_max_C']:+.1f}" for x in g)
                    print(f"| {T_max:g} | {rho_arg} | {guard} | {a} | {peaks} "
                          f"| {max(x['tc_peak_minus_T_max_C'] for x in g):+.1f} "
                          f"| {sum(x['estimate_rms_C'] for x in g) / n:.1f} "
                          f"/ {max(x['estimate_max_over_C'] for x in g):.1f} "
                          f"/ {max(x['estimate_max_under_C'] for x in g):.1f} "
                          f"| {sum(x['limiting_s'] for x in g) / n:.0f} | {track:.2f} |", flush=True)


if __name__ == "__main__":
    main()

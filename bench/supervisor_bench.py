"""The paper's supervisor law (model in volts) and the power law side by side, with and without the
thermocouple lag compensation, on the same babbling plans: peak T minus T_max, time limiting, tracking.

    .venv/bin/python bench/supervisor_bench.py [--seeds 1 2 3] [--t-max 90 100 110]
"""

import argparse

from smasense.paper.laws import compare_supervisor_laws


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--t-max", type=float, nargs="+", default=[90.0, 100.0, 110.0])
    ap.add_argument("--leads", type=float, nargs="+", default=[0.0, 2.6])
    args = ap.parse_args()
    print(
        "| T_max | lead_s | law | peak - T_max (degC), per seed | worst | limiting (s of 480) | tracking error (deg) |"
    )
    print("|---|---|---|---|---|---|---|")
    for T_max in args.t_max:
        for lead in args.leads:
            runs = [compare_supervisor_laws(seed=s, T_max=T_max, lead_s=lead) for s in args.seeds]
            for law in ("V", "P"):
                peaks = [r[law]["peak_minus_T_max_C"] for r in runs]
                lim = sum(r[law]["limiting_s"] for r in runs) / len(runs)
                track = sum(r[law]["mean_tracking_error_deg"] for r in runs) / len(runs)
                print(f"| {T_max:g} | {lead:g} | {law} | {', '.join(f'{p:+.2f}' for p in peaks)} | {max(peaks):+.2f} "
                      f"| {lim:.0f} | {track:.2f} |", flush=True)


if __name__ == "__main__":
    main()

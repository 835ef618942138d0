"""Storage of runs with several actuators: blocks against the one-coil samples table.

    python bench/storage_layout_bench.py [--hours 1] [--batch 50]

A one-coil run (the samples table, 14 columns) and a run on the two-limb rig (four coils, two limbs:
41 columns, stored as blocks) of the same length at 100 Hz, written the way the recorder writes
(``Storage.insert_samples`` in batches of ``--batch`` ticks), then read back whole
(``sample_arrays``) and as the decimated JSON the page asks for. Figures per run and per column, on
SQLite in a temporary folder. The recorder keeps up when writing a second of ticks takes well under
a second.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from smasense.columns import COLUMNS
from smasense.decimate import minmax, to_rows
from smasense.layout import two_limbs
from smasense.lifecycle import RunStatus
from smasense.storage import Storage


def sample(columns, k: int, rng) -> dict:
    return {c: (k * 0.01 if c == "t" else float(rng.standard_normal())) for c in columns}


def one(storage: Storage, columns: tuple[str, ...], n: int, batch: int) -> dict:
    rng = np.random.default_rng(0)
    run = storage.create_run("manual", {}, {"kind": "bench"}, columns=columns)
    rows = [sample(columns, k, rng) for k in range(n)]
    t0 = time.perf_counter()
    for start in range(0, n, batch):
        storage.insert_samples([(run["id"], k, rows[k]) for k in range(start, min(n, start + batch))])
    write_s = time.perf_counter() - t0
    storage.finish_run(run["id"], RunStatus.COMPLETED, None)
    storage._arrays.clear()
    t0 = time.perf_counter()
    arrays = storage.sample_arrays(run["id"])
    read_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    to_rows(minmax(arrays, 2000), columns)
    decimate_s = time.perf_counter() - t0
    return {"columns": len(columns), "rows": n, "write_rows_per_s": round(n / write_s),
            "write_s_per_simulated_s_at_100Hz": round(write_s / (n / 100.0), 4),
            "read_whole_s": round(read_s, 3), "read_us_per_row_and_column": round(1e6 * read_s / n / len(columns), 3),
            "decimate_2000_s": round(decimate_s, 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--batch", type=int, default=50, help="ticks per recorder write (0.5 s at 100 Hz)")
    args = ap.parse_args()
    n = int(args.hours * 3600 * 100)
    with tempfile.TemporaryDirectory() as d:
        storage = Storage(f"sqlite:///{Path(d) / 'bench.db'}")
        out = {"one_coil_table": one(storage, COLUMNS, n, args.batch),
               "two_limbs_blocks": one(storage, two_limbs().columns(), n, args.batch),
               "db_MB": round((Path(d) / "bench.db").stat().st_size / 2**20, 1)}
        storage.close()
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

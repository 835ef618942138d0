"""The reflex's confirmation time on the paper's reflex scenarios (issue 47, part 1): ``reproduce --quick``'s
reflex stage (a plate at 20 mm driven at 45 deg, a finger pad pressed 20 mm in), each without and with the
reflex, the reflex's law given ``confirm_s`` (the estimate over the limit that long before the cut).

    .venv/bin/python bench/reflex_confirm.py [--confirm-s 0 0.25] [--seeds 0 1 2]

Each (confirm_s, seed) runs the pipeline's stages up to the reflex in this process (``Tasks(1)``), the law's
``confirm_s`` set for the reflex stage alone; one line of JSON per scenario.
"""

from __future__ import annotations

import argparse
import functools
import json
import tempfile
from pathlib import Path

import smasense.paper.proprioception as stage
from smasense.control.reflex import Reflex
from smasense.paper.reproduce import reproduce
from smasense.tasks import Tasks


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--confirm-s", type=float, nargs="+", default=[0.0, 0.25])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = ap.parse_args()
    for confirm in args.confirm_s:
        stage.Reflex = functools.partial(Reflex, confirm_s=confirm)    # type: ignore[misc]
        for seed in args.seeds:
            out = Path(tempfile.mkdtemp(prefix="reflex-confirm-"))
            reproduce(out, quick=True, seed=seed, until="reflex", tasks=Tasks(1))
            for name, r in json.loads((out / "summary.json").read_text())["reflex"].items():
                w, wo = r["with"], r["without"]
                print(json.dumps({"confirm_s": confirm, "seed": seed, "scenario": name,
                                  "peak_without_N": wo["peak_N"], "peak_with_N": w["peak_N"],
                                  "above_limit_without_s": wo["above_limit_s"],
                                  "above_limit_with_s": w["above_limit_s"],
                                  "firings": w["firings"], "detection_s": w.get("detection_s")}), flush=True)


if __name__ == "__main__":
    main()

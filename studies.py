"""The main study: every experiment cornerlab has, on the shipped defaults, one report.

`cornerlab study --out DIR` (and `make study`) runs each part into DIR/<part>/ and
writes DIR/summary.json with the headline figures of every part.
"""

import json
import time
from pathlib import Path

from cornerlab.runs.atomic import write_text_atomic


def _square_abb(out: Path, progress: bool) -> dict:
    from cornerlab.diagrams.square import SquareStudyConfig, run_square

    report = run_square(SquareStudyConfig(), out, progress=progress, overwrite=True).report
    return {k: report[k] for k in ("encoder_max_path_error_m", "encoder_rms_path_error_m",
                                   "camera_max_path_error_m", "camera_rms_path_error_m")}


# (part name, function(out_dir, progress) -> headline dict); run in this order.
PARTS = [
    ("square_abb", _square_abb),
]


def run_main_study(out: Path, progress: bool = True) -> dict:
    out = Path(out)
    summary = {"parts": {}, "wall_seconds": {}}
    for name, part in PARTS:
        if progress:
            print(f"== {name}", flush=True)
        t0 = time.perf_counter()
        summary["parts"][name] = part(out / name, progress)
        summary["wall_seconds"][name] = round(time.perf_counter() - t0, 2)
        write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    return summary

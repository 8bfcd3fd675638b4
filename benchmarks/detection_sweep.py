"""The detection sweep's figures and its scale-out, written to docs/results/detection_sweep.json.

1. the first SCALING cases of the sweep on 2 workers (OUT/sweep), then the same cases on
   1 worker (OUT/one_worker): wall times and their ratio (the engine's scale-out);
2. OUT/sweep resumed to --cases (the cases drawn from (seed, index): the first SCALING
   are the ones already run), its summary (rates per form and per effect) into the
   results file via figures/results_file.write_results.

Usage: python benchmarks/detection_sweep.py [--cases 300] [--scaling 40] [--seed 0]
       [--out out/bench_detection] [--resume] [--part both|scaling|sweep] [--name NAME]
--part scaling / sweep runs one part and keeps the other part's figures already in the
results file (the scale-out in its own folder OUT/scaling then).
The machine's load average is recorded next to the wall times: on a shared machine the
scale-out ratio says as much about the other processes as about the engine. So is a
yardstick of the machine's speed: the bare plant stepping 10 simulated seconds (code the
sweep does not change, run_benchmarks.py), best of 3 before and after the sweep, so that
two sweeps' wall times can be compared across the machine's slow and fast hours.
"""

import argparse
import json
import os
import time
from pathlib import Path

from run_benchmarks import (  # the script's own folder is on sys.path
    cpu_counters,
    machine_yardstick,
    machine_yardstick_two_at_once,
    steal_share,
)


def _timed_sweep(config, out, workers, resume):
    from cornerlab.sweeps.detection import run_detection_sweep

    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    summary = run_detection_sweep(config, out, workers=workers, resume=resume)
    return summary, time.perf_counter() - t0, load


def main(argv=None):
    from cornerlab.figures.results_file import write_results
    from cornerlab.sweeps.detection import DetectionSweepConfig

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=300)
    parser.add_argument("--scaling", type=int, default=40,
                        help="cases run on 1 and on 2 workers (0: skip the scale-out)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/bench_detection"))
    parser.add_argument("--resume", action="store_true", help="continue a killed benchmark")
    parser.add_argument("--part", choices=("both", "scaling", "sweep"), default="both")
    parser.add_argument("--name", default="detection_sweep",
                        help="results file docs/results/NAME.json (e.g. detection_sweep_seed2 "
                             "for a sweep of other seeds: cases no rule was set on)")
    args = parser.parse_args(argv)
    from cornerlab.figures.results_file import code_version

    code_version()  # the commit the sweep starts from is the one its file records
    if not 0 <= args.scaling <= args.cases:
        parser.error(f"--scaling {args.scaling} must lie in [0, --cases {args.cases}]")

    from cornerlab.figures.results_file import RESULTS_DIR, command_line, read_results

    results = {}
    if args.part != "both" and (RESULTS_DIR / f"{args.name}.json").exists():
        results = read_results(args.name)["results"]
    scaling = args.scaling if args.part != "sweep" else 0
    if scaling:
        small = DetectionSweepConfig(cases=scaling, seed=args.seed)
        two_dir = args.out / ("sweep" if args.part == "both" else "scaling")
        two, wall_two, load_two = _timed_sweep(small, two_dir, 2, args.resume)
        one, wall_one, load_one = _timed_sweep(small, args.out / "one_worker", 1, args.resume)
        results["scaling"] = {
            "cases": scaling,
            "wall_seconds_1_worker": wall_one, "wall_seconds_2_workers": wall_two,
            # Only meaningful when both sweeps ran every case now (not a resumed one).
            "speedup_2_over_1": wall_one / wall_two
            if one["cases_run_now"] == two["cases_run_now"] == scaling else None,
            "cases_run_1_worker": one["cases_run_now"], "cases_run_2_workers":
                two["cases_run_now"],
            "load_average_at_start": {"1_worker": load_one, "2_workers": load_two},
            "cores": os.cpu_count(), "command": command_line()}
    if args.part == "scaling":
        path = write_results(args.name, results)
        print(json.dumps({"results": str(path), "scaling": results["scaling"]}, indent=2))
        return
    config = DetectionSweepConfig(cases=args.cases, seed=args.seed)
    yardstick_before = machine_yardstick()
    loaded_before = machine_yardstick_two_at_once()
    counters = cpu_counters()
    summary, wall, load = _timed_sweep(config, args.out / "sweep", 2,
                                       resume=args.resume or bool(scaling))
    stolen = steal_share(counters, cpu_counters())
    yardstick_after = machine_yardstick()
    loaded_after = machine_yardstick_two_at_once()
    total = summary["wall_seconds"]
    if scaling:  # the first cases ran in the scale-out's 2-worker sweep
        total += results["scaling"]["wall_seconds_2_workers"]
    keep = ("cases", "failed", "engine", "workers", "detection_rate", "detection_cases",
            "wrong_name_rate", "false_positive_rate", "null_cases", "unexplained_flag_rate",
            "outside_cases", "calibration", "calibration_cases", "median_case_seconds",
            "aliased_rate", "null_unexplained_rate",
            "per_form", "per_effect", "failures", "settings")
    results["sweep"] = {k: summary[k] for k in keep}
    results["sweep"]["wall_seconds"] = total
    results["sweep"]["load_average_at_start"] = load
    results["sweep"]["bare_plant_10s_cpu_seconds"] = {"before": yardstick_before,
                                                      "after": yardstick_after}
    # ... on both cores at once, as the sweep runs (a core is slower when both compute).
    results["sweep"]["bare_plant_10s_cpu_seconds_two_at_once"] = {
        "before": round(loaded_before, 3), "after": round(loaded_after, 3)}
    # Of the machine's CPU time during the sweep, what the hypervisor gave to other guests.
    results["sweep"]["cpu_steal_share"] = stolen
    results["sweep"]["command"] = command_line()
    path = write_results(args.name, results)
    print(json.dumps({"results": str(path), **{k: results["sweep"][k] for k in keep[:14]},
                      "wall_seconds": total, "scaling": results.get("scaling")}, indent=2,
                     default=str))


if __name__ == "__main__":
    main()

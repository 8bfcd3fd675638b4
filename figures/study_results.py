"""The main study's headline figures as committed results files.

`cornerlab study` calls `publish_study_part` after each part: the part's entry of the
study's own `summary.json` becomes `docs/results/study_PART.json` (with the command and the
date), from which README's tables are generated (`figures/readme_tables.py`). Only in a
clone: an installed package has no docs/ folder, and then nothing is published.
"""

from __future__ import annotations

import json
from pathlib import Path

from cornerlab.figures.results_file import RESULTS_DIR, write_results


def _plain(value):
    """JSON-ready: paths as text, numpy values as numbers (results_file turns NaN to null)."""
    return json.loads(json.dumps(value, default=lambda v: v.tolist() if hasattr(v, "tolist")
                                 else str(v)))


def publish_study_part(name: str, part: dict, *, command: str | None = None,
                       folder: Path | None = None) -> Path | None:
    """Write docs/results/study_NAME.json from the study's summary entry of part NAME.

    Returns the path, or None when nothing was published: no docs/ folder beside the
    package (an installed wheel), or a part that was skipped (its summary says why; a
    committed file from a run that had the data is not replaced by a skip)."""
    folder = Path(folder or RESULTS_DIR)
    if not folder.parent.is_dir() or "skipped" in part:
        return None
    return write_results(f"study_{name}", _plain(part), command=command, folder=folder)


def measure_study_wall_time(clone: Path, *, source: Path | None = None,
                            timeout: float = 3600.0, sample_seconds: float = 10.0) -> dict:
    """`make study` from a fresh clone (setup included), timed; the machine's load sampled.

    Clones SOURCE (this repository) into CLONE (which must not exist), runs `make study`
    there with a time limit and writes docs/results/study_wall_time.json here: wall time,
    the 1-minute load average (mean and max over the run), each part's wall and CPU
    seconds from the clone's summary.json, and the CPU seconds of make study's processes, setup
    included: divided by the cores, the least wall time that work can take on this
    machine. A run past the limit is recorded as incomplete with the parts it finished.
    The machine's speed is recorded before and after (benchmarks/run_benchmarks.py's
    yardstick, the bare plant stepping 10 s, alone and on both cores at once): two runs'
    times compare only at one speed.
    """
    import os
    import resource
    import signal
    import subprocess
    import threading
    import time

    source = Path(source or Path(__file__).resolve().parent.parent)
    clone = Path(clone)
    if clone.exists():
        raise FileExistsError(f"study wall time: {clone} exists; give a fresh folder")
    loads: list[float] = []
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            loads.append(os.getloadavg()[0])
            stop.wait(sample_seconds)

    bench = _benchmarks(source)
    yardstick = {"before": _machine_yardstick(bench)}
    loaded = {"before": _machine_yardstick(bench, two_at_once=True)}
    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    counters = bench.cpu_counters()
    t0 = time.perf_counter()
    subprocess.run(["git", "clone", "--quiet", str(source), str(clone)], check=True)
    log = clone.parent / f"{clone.name}.make_study.log"
    complete, returncode = True, None
    # CPU of make study and every process it and its children waited for (the pip
    # install, the study, its Dask workers): what the two cores had to do.
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(log, "w") as stream:
        # Its own process group: past the limit, make, the study and its Dask workers
        # all stop (after the unfinished study's summary has been read).
        job = subprocess.Popen(["make", "study"], cwd=clone, stdout=stream,
                               stderr=subprocess.STDOUT, start_new_session=True)
        try:
            returncode = job.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            complete = False
    wall = time.perf_counter() - t0
    stolen = bench.steal_share(counters, bench.cpu_counters())
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    summary_file = clone / "out" / "study" / "summary.json"
    if not summary_file.is_file():  # an unfinished study is still in its temporary folder
        found = sorted(clone.glob("out/.study.*/summary.json"), key=lambda p: p.stat().st_mtime)
        summary_file = found[-1] if found else summary_file
    summary = json.loads(summary_file.read_text()) if summary_file.is_file() else {}
    if not complete:
        os.killpg(job.pid, signal.SIGTERM)
        job.wait()
    stop.set()
    sampler.join()
    yardstick["after"] = _machine_yardstick(bench)
    loaded["after"] = _machine_yardstick(bench, two_at_once=True)
    parts = summary.get("wall_seconds", {})
    setup = (clone / ".venv" / ".installed").stat().st_mtime if (
        clone / ".venv" / ".installed").is_file() else None
    cores = os.cpu_count() or 1
    mean_load = sum(loads) / len(loads)
    results = {
        "complete": complete and returncode == 0, "make_returncode": returncode,
        "timeout_s": timeout, "wall_seconds": round(wall, 1),
        "setup_seconds": (round(setup - (clone / "Makefile").stat().st_mtime, 1)
                          if setup else None),
        "study_wall_seconds": summary.get("study_wall_seconds"),
        "parts_wall_seconds": parts, "parts_cpu_seconds": summary.get("cpu_seconds", {}),
        "failed": summary.get("failed", {}),
        "engine": summary.get("engine"),
        "load_average_1min": {"mean": round(mean_load, 2), "max": round(max(loads), 2)},
        "cores": cores,
        # Measured only for a complete run (a stopped one's processes were killed, not
        # all waited for).
        "cpu_seconds": round(cpu, 1) if complete else None,
        "cpu_seconds_rule": "user + system time of make study and the processes it waited "
                            "for, setup included (resource.RUSAGE_CHILDREN)",
        "cpu_bound_seconds": round(cpu / cores, 1) if complete else None,
        "bare_plant_10s_cpu_seconds": yardstick,
        "bare_plant_10s_cpu_seconds_two_at_once": loaded,
        # Of the machine's CPU time during the run, what the hypervisor gave to other
        # guests (/proc/stat): the cores were that much fewer than `cores`.
        "cpu_steal_share": stolen,
    }
    write_results("study_wall_time", results,
                  command=f"python -m cornerlab.figures.study_results --clone {clone} "
                          f"--timeout {timeout:g}")
    return results


def _benchmarks(source: Path):
    """benchmarks/run_benchmarks.py of SOURCE (a script folder, not a package): the
    machine's yardsticks and CPU counters, measured in this process (RUSAGE_CHILDREN does
    not count them)."""
    import importlib
    import sys

    folder = str(Path(source) / "benchmarks")
    if folder not in sys.path:
        sys.path.insert(0, folder)
    return importlib.import_module("run_benchmarks")


def _machine_yardstick(bench, two_at_once: bool = False) -> float:
    """The bare plant's CPU seconds for 10 s, best of 3, in this process or on two worker
    processes at once (their mean)."""
    measure = bench.machine_yardstick_two_at_once if two_at_once else bench.machine_yardstick
    return round(measure(), 3)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m cornerlab.figures.study_results",
        description="Time `make study` from a fresh clone: docs/results/study_wall_time.json")
    parser.add_argument("--clone", type=Path, required=True, help="a folder that must not exist")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds (default 3600)")
    args = parser.parse_args()
    print(json.dumps(measure_study_wall_time(args.clone, timeout=args.timeout), indent=2))

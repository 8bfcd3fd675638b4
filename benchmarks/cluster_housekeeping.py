"""What Dask's own housekeeping costs a local cluster, with Dask's defaults and with the
engine's settings (sweeps/engine.QUIET_HOUSEKEEPING), into docs/results/cluster_housekeeping.json.

For each setting, a LocalCluster of 2 single-threaded workers as the engine starts it:
1. idle: the CPU seconds each process (the scheduler's, which is this one, and each
   worker) spends over IDLE_SECONDS with no case to run;
2. busy: both workers step the bare IRB 1600 plant for 10 simulated seconds at once, the
   CPU seconds of the worker process per run (its profiler's thread included), mean over
   the runs, in the order defaults, engine, defaults, engine (the machine's speed drifts).

On 2 cores the housekeeping of every process competes with the cases: it is what a
second worker cannot have (the scale-out of benchmarks/detection_sweep.py).

Usage: python benchmarks/cluster_housekeeping.py [--idle 30] [--runs 3]
"""

import argparse
import contextlib
import json
import os
import time

from run_benchmarks import machine_yardstick  # the script's own folder is on sys.path


def _process_cpu(processes):
    import psutil

    seconds = []
    for p in processes:
        try:
            t = p.cpu_times()
            seconds.append(t.user + t.system)
        except psutil.Error:
            seconds.append(float("nan"))
    return seconds


def _worker_run(runs):
    """On a worker: the bare plant `runs` times, CPU seconds of this whole process each."""
    out = []
    for _ in range(runs):
        t0 = time.process_time()  # every thread of the process: the profiler's too
        machine_yardstick(repeat=1)
        out.append(time.process_time() - t0)
    return out


def measure(quiet: bool, idle_seconds: float, runs: int) -> dict:
    import sys

    import cloudpickle
    import psutil
    from distributed import Client, LocalCluster

    from cornerlab.sweeps.engine import glibc_malloc_defaults, quiet_housekeeping

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    with contextlib.ExitStack() as stack:
        stack.enter_context(glibc_malloc_defaults())
        if quiet:
            stack.enter_context(quiet_housekeeping())
        cluster = stack.enter_context(LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=40))
        client = stack.enter_context(Client(cluster))
        client.run(machine_yardstick, repeat=1)  # imports and first builds out of the way
        pids = client.run(os.getpid)
        time.sleep(3.0)
        me = psutil.Process()
        workers = [psutil.Process(pid) for pid in pids.values()]
        before = _process_cpu([me, *workers])
        time.sleep(idle_seconds)
        after = _process_cpu([me, *workers])
        idle = [b - a for a, b in zip(before, after, strict=True)]
        # As cases run: in each worker's task thread, one task per worker at once.
        futures = [client.submit(_worker_run, runs, workers=[address], pure=False)
                   for address in client.scheduler_info()["workers"]]
        busy = [s for per_worker in client.gather(futures) for s in per_worker]
    return {"idle_cpu_seconds": {"scheduler_process": idle[0], "workers": idle[1:],
                                 "total": sum(idle)},
            "idle_share_of_one_core": sum(idle) / idle_seconds,
            "busy_run_cpu_seconds": busy}


def main(argv=None):
    from cornerlab.figures.results_file import code_version, command_line, write_results
    from cornerlab.sweeps.engine import QUIET_HOUSEKEEPING

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--idle", type=float, default=30.0, help="idle seconds measured")
    parser.add_argument("--runs", type=int, default=3, help="bare-plant runs per worker")
    args = parser.parse_args(argv)
    code_version()
    legs = {"defaults": [], "engine": []}
    for quiet in (False, True, False, True):
        legs["engine" if quiet else "defaults"].append(measure(quiet, args.idle, args.runs))
    results = {}
    for name, measured in legs.items():
        busy = [s for m in measured for s in m["busy_run_cpu_seconds"]]
        results[name] = {
            "idle_share_of_one_core": [m["idle_share_of_one_core"] for m in measured],
            "idle_cpu_seconds": [m["idle_cpu_seconds"] for m in measured],
            "busy_run_cpu_seconds_mean": sum(busy) / len(busy),
            "busy_run_cpu_seconds": busy}
    results.update(idle_seconds=args.idle, runs_per_worker=args.runs,
                   engine_settings=QUIET_HOUSEKEEPING, command=command_line())
    path = write_results("cluster_housekeeping", results)
    print(json.dumps({"results": str(path), **results}, indent=2, default=str))


if __name__ == "__main__":
    main()

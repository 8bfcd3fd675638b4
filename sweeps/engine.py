"""The one engine for every sweep: Dask distributed.

Multi-start optimization, the friction validation's runs, the study's independent parts and
the detection sweep all hand their cases to `run_cases`. By default it starts a
`LocalCluster` of single-threaded worker processes (pydrake objects are built inside each
task, never shipped); `scheduler="tcp://host:8786"` submits to a cluster that already runs.

A case that raises is recorded as failed with its error and never stops the sweep; with a
`timeout` a case that runs too long is recorded as timed out. `on_result` is called in the
submitting process as each case finishes (in completion order), so a caller can write
results as they arrive and a killed sweep keeps what it finished.

Cases may wait for others (`after`, `needs`): Dask starts a case only when the cases it
waits for have finished, so nothing holds a worker while it waits. A case that only waits
for cases it submits itself to the same cluster (a study part that sweeps, `waiting`)
runs on a worker of its own: the local cluster of such a sweep has one compute worker per
core (Dask resource COMPUTE) and one waiting worker (WAITING) per such case, and every
case that computes asks for COMPUTE, so the cores are never shared by more cases than
they have.
"""

from __future__ import annotations

import contextlib
import dataclasses as dc
import os
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Sequence
from typing import Any


@dc.dataclass
class CaseOutcome:
    """What one case left: its value, or the error that ended it."""

    index: int  # position of the case in the submitted list
    key: str  # the caller's name for the case (unique within the sweep)
    ok: bool
    value: Any = None
    error: str = ""  # "ExceptionType: message" (first line), "timeout after N s"
    traceback: str = ""
    wall_seconds: float = 0.0
    # CPU of the case's process while it ran (all its threads), plus that of the cases
    # it handed to the cluster itself (a study part's sweep): 0 where it did not finish.
    cpu_seconds: float = 0.0


@dc.dataclass
class EngineInfo:
    """Which engine ran a sweep (goes into every sweep's summary)."""

    engine: str  # "dask-local" | "dask-scheduler" | "inline"
    workers: int
    scheduler: str  # address ("" for the inline engine)


# CPU seconds of the cases this process received back from the cluster's other
# processes: a case that sweeps (a study part) counts its own cases' CPU by the change.
_received_cpu = [0.0]


def _run_one(fn: Callable, args: tuple,
             kwargs: dict) -> tuple[bool, Any, str, str, float, float]:
    """Worker side: run one case and catch everything, so a failure is data, not a crash.
    Returns (ok, value, error, traceback, wall seconds, CPU seconds)."""
    start, cpu0, received0 = time.perf_counter(), time.process_time(), _received_cpu[0]

    def cpu() -> float:
        return time.process_time() - cpu0 + _received_cpu[0] - received0

    try:
        value = fn(*args, **kwargs)
        return True, value, "", "", time.perf_counter() - start, cpu()
    except BaseException as error:  # noqa: BLE001 - a case's failure is recorded, never fatal
        message = f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"
        return False, None, message, traceback.format_exc(), time.perf_counter() - start, cpu()


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 2))


# Dask worker resources of the local cluster of a sweep with waiting cases: one COMPUTE
# worker per core runs the cases that compute; a WAITING worker holds a case that only
# waits for the cases it submits. A plain sweep's cluster declares none.
COMPUTE, WAITING = "compute", "waiting"


# The Dask event topic on which a case announces that it starts (its timeout's clock).
CASE_STARTED = "cornerlab-case-started"


def _announce_start() -> None:
    """Tell the scheduler this worker starts its current task now. The scheduler's
    `processing` is no clock: it counts tasks a worker holds queued (one beyond its
    thread by default, every one of them when the tasks need a resource)."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):  # not on a Dask worker
        return
    worker.log_event(CASE_STARTED, {"key": worker.get_current_task(),
                                    "worker": worker.address})


def _run_after(fn: Callable, args: tuple, kwargs: dict, needed: dict,
               *finished: tuple) -> tuple[bool, Any, str, str, float, float]:
    """Worker side of a case that waited for others (`finished`: their _run_one results,
    in `after` order): run it, unless one it needs failed. needed: {position in
    `finished`: that case's key}."""
    failed = [key for pos, key in needed.items() if not finished[pos][0]]
    if failed:
        return False, None, f"skipped: needs {', '.join(failed)}, which failed", "", 0.0, 0.0
    _announce_start()
    return _run_one(fn, args, kwargs)


def _order(n: int, after, needs, waiting) -> tuple[list, list, set]:
    """Validated (after, needs, waiting): per case the earlier cases it waits for and
    those it needs (a subset), and the indices of the waiting cases."""
    after = [sorted(set(a)) for a in after] if after is not None else [[] for _ in range(n)]
    needs = [sorted(set(d)) for d in needs] if needs is not None else [[] for _ in range(n)]
    if len(after) != n or len(needs) != n:
        raise ValueError(f"after/needs must list {n} cases")
    for i, (a, d) in enumerate(zip(after, needs, strict=True)):
        if any(not 0 <= j < i for j in a):
            raise ValueError(f"case {i} waits for a case that is not listed before it: {a}")
        if not set(d) <= set(a):
            raise ValueError(f"case {i} needs cases it does not wait for: {d} (after {a})")
    waiting = set(waiting or ())
    if any(not 0 <= i < n for i in waiting):
        raise ValueError(f"waiting cases out of range: {sorted(waiting)}")
    return after, needs, waiting


def run_cases(fn: Callable, cases: Sequence[tuple | dict] | Iterable, *,
              keys: Sequence[str] | None = None, workers: int | None = None,
              scheduler: str | None = None, timeout: float | None = None,
              on_result: Callable[[CaseOutcome], None] | None = None,
              progress: bool = True, description: str = "cases",
              inline: bool = False, after=None, needs=None,
              waiting=None) -> tuple[list[CaseOutcome], EngineInfo]:
    """Run fn(*case) (a tuple) or fn(**case) (a dict) for every case on Dask.

    Returns the outcomes in the order of `cases` and the engine that ran them.
    `inline=True` runs in this process without Dask (debugging, and the one case of
    a sweep too small to be worth a cluster); everything else goes through Dask.
    after[i]: indices of earlier cases case i starts after; needs[i] (of those): the
    ones it needs, whose failure records it as skipped; waiting: indices of the cases
    that only wait for cases they submit to this cluster (each gets a WAITING worker of
    a local cluster besides its `workers` compute workers).
    """
    cases = list(cases)
    keys = list(keys) if keys is not None else [str(i) for i in range(len(cases))]
    if len(keys) != len(cases):
        raise ValueError(f"{len(keys)} keys for {len(cases)} cases")
    if len(set(keys)) != len(keys):
        raise ValueError("case keys must be unique within a sweep")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if timeout is not None and not timeout > 0:
        raise ValueError(f"timeout must be > 0 s, got {timeout}")
    calls = [(c, {}) if isinstance(c, tuple) else ((), dict(c)) for c in cases]
    after, needs, waiting = _order(len(cases), after, needs, waiting)
    # Per case, {position in its `after`: key} of the cases it needs.
    needed = [{pos: keys[j] for pos, j in enumerate(a) if j in d}
              for a, d in zip(after, needs, strict=True)]
    outcomes: list[CaseOutcome | None] = [None] * len(cases)
    bar = _progress_bar(len(cases), description, progress)

    def record(i: int, ok: bool, value, error: str, tb: str, wall: float,
               cpu: float = 0.0) -> None:
        outcome = CaseOutcome(i, keys[i], ok, value, error, tb, wall, cpu)
        if not inline:  # computed in another process (inline: in this one's own CPU)
            _received_cpu[0] += cpu
        outcomes[i] = outcome
        if on_result is not None:
            on_result(outcome)
        if bar is not None:
            bar.update(1)

    if inline:
        info = EngineInfo("inline", 1, "")
        results = []
        for i, (args, kwargs) in enumerate(calls):
            results.append(_run_after(fn, args, kwargs, needed[i],
                                      *(results[j] for j in after[i])))
            record(i, *results[-1])
        _close(bar)
        return outcomes, info

    from distributed import Client, LocalCluster, as_completed

    cluster = None
    # The local cluster's whole life (a worker restarted after a timeout spawns again).
    environment = contextlib.ExitStack()
    if scheduler:
        client = Client(scheduler)
    else:
        n = workers or default_workers()
        # Single-threaded worker processes: pydrake and BLAS are not shared between cases,
        # and one case per core is the fastest layout on this 2-core machine.
        environment.enter_context(glibc_malloc_defaults())
        environment.enter_context(quiet_housekeeping())
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40,
                               resources={COMPUTE: 1} if waiting else None)
        client = Client(cluster)
        if waiting:
            _add_waiting_workers(cluster, client, n, len(waiting))
    try:
        # Resources only where the cluster declares them (a cluster started elsewhere
        # may not: there a waiting case holds one of its workers); its compute workers
        # are then all of them.
        resources = [w.get("resources", {}) for w in client.scheduler_info()["workers"].values()]
        declared = set().union(*resources)
        info = EngineInfo("dask-scheduler" if scheduler else "dask-local",
                          sum(COMPUTE in r for r in resources) or len(resources),
                          scheduler or cluster.scheduler_address)
        futures, by_index = {}, {}
        # Dask keys are the cluster's: a sweep's own token keeps two sweeps on one
        # cluster (a study part's cases beside the parts) from sharing a key.
        token = uuid.uuid4().hex[:8]
        for i, (args, kwargs) in enumerate(calls):
            role = WAITING if i in waiting else COMPUTE
            future = client.submit(_run_after, fn, args, kwargs, needed[i],
                                   *(by_index[j] for j in after[i]),
                                   key=f"case-{keys[i]}-{i}-{token}", pure=False,
                                   resources={role: 1} if role in declared else None)
            by_index[i] = future
            futures[future] = i
        if timeout is None:
            for future in as_completed(list(futures)):
                _record_future(future, futures[future], record)
        else:
            _wait_with_timeouts(client, futures, set(futures), timeout, record)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        environment.close()
        _close(bar)
    return outcomes, info


def _add_waiting_workers(cluster, client, compute: int, count: int) -> None:
    """`count` WAITING workers beside a local cluster's compute workers: the local
    cluster's own worker spec with the other resource (LocalCluster is a SpecCluster:
    it starts what its spec lists)."""
    template = next(iter(cluster.worker_spec.values()))
    for k in range(count):
        cluster.worker_spec[f"{WAITING}-{k}"] = {
            "cls": template["cls"],
            "options": {**template["options"], "resources": {WAITING: 1}}}
    cluster.sync(cluster._correct_state)
    client.wait_for_workers(compute + count)


@contextlib.contextmanager
def glibc_malloc_defaults():
    """Local workers started in this context keep glibc's malloc defaults.

    Dask's nanny starts its workers with MALLOC_TRIM_THRESHOLD_=65536, which also turns
    off glibc's dynamic mmap threshold: every array over 128 KiB (a cost's transition
    stacks, a replay's logs) is then a fresh mmap, page-faulted and unmapped. Measured:
    a motion-generator side 8.1 s in such a worker, 4.5 s without the variable; four
    detection cases 37 -> 29 s on 2 workers. The nanny also writes the variable into
    this process's environment, where a later cluster's workers would inherit it, so it
    is left out of both while the cluster starts."""
    import dask
    import distributed  # noqa: F401 - its defaults must be loaded before they are overridden

    saved = os.environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_":
                              None}):
            yield
    finally:
        os.environ.pop("MALLOC_TRIM_THRESHOLD_", None)
        if saved is not None:
            os.environ["MALLOC_TRIM_THRESHOLD_"] = saved


# Dask's housekeeping, paced for a dashboard, costs a local cluster of compute-bound cases
# CPU on the cores its cases run on. Measured idle on this 2-core machine
# (benchmarks/cluster_housekeeping.py): the scheduler process and two workers take ~14 %
# of a core with Dask's defaults; most of it is each worker's statistical profiler
# (a thread that samples every thread's stack every 10 ms, holding the GIL while it
# does), the rest the 20 ms event-loop tick, the 0.5 s system monitor (psutil, for a
# dashboard we do not start), the 0.1 s memory monitor and work stealing (queued cases
# wait on the scheduler, so there is nothing to steal).
QUIET_HOUSEKEEPING = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",  # still well before a kill
    "distributed.scheduler.work-stealing-interval": "1s",
}


def quiet_housekeeping():
    """Dask's config for a local cluster started (and its workers spawned: a nanny hands
    its config to its worker) in this context: QUIET_HOUSEKEEPING."""
    import dask
    import distributed  # noqa: F401 - its defaults must be loaded before they are overridden

    return dask.config.set(QUIET_HOUSEKEEPING)


def _record_future(future, i: int, record) -> None:
    try:
        record(i, *future.result())
    except BaseException as error:  # the worker itself died (killed, out of memory)
        record(i, False, None, f"{type(error).__name__}: {error}", traceback.format_exc(), 0.0)


def _wait_with_timeouts(client, futures, pending, timeout, record) -> None:
    """Collect results as they finish; cancel and record cases past their time limit.

    A case's clock starts when it announces its start (`_announce_start`, seen within a
    poll), so cases queued behind others are not timed out for waiting.
    """
    from distributed import wait

    by_key = {future.key: future for future in pending}
    started: dict = {}
    worker_of: dict = {}
    while pending:
        try:
            done, _ = wait(list(pending), timeout=0.5, return_when="FIRST_COMPLETED")
        except TimeoutError:  # nothing finished in this poll
            done = set()
        for future in done:
            pending.discard(future)
            _record_future(future, futures[future], record)
        now = time.perf_counter()
        for _, event in client.get_events(CASE_STARTED):
            future = by_key.get(event["key"])
            if future is not None and future in pending:
                started.setdefault(future, now)
                worker_of[future] = event["worker"]
        for future, t0 in list(started.items()):
            if future in pending and now - t0 > timeout:
                future.cancel()
                pending.discard(future)
                # Python cannot stop a running call: restart its worker process so the
                # hung case does not hold a core for the rest of the sweep.
                try:
                    client.restart_workers([worker_of[future]])
                except Exception:  # noqa: BLE001 - the worker may already be gone
                    pass
                record(futures[future], False, None, f"timeout after {timeout:g} s", "",
                       now - t0)


def _progress_bar(total: int, description: str, enabled: bool):
    if not enabled or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=description, unit="case")


def _close(bar) -> None:
    if bar is not None:
        bar.close()

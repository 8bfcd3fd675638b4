"""The one engine for every sweep: Dask distributed.

Multi-start optimization, the friction validation's runs, the study's independent parts and
the detection sweep all hand their cases to `run_cases`. By default it starts a
`LocalCluster` of single-threaded worker processes (pydrake objects are built inside each
task, never shipped); `scheduler="tcp://host:8786"` submits to a cluster that already runs.

A case that raises is recorded as failed with its error and never stops the sweep; with a
`timeout` a case that runs too long is recorded as timed out. `on_result` is called in the
submitting process as each case finishes (in completion order), so a caller can write
results as they arrive and a killed sweep keeps what it finished.
"""

from __future__ import annotations

import contextlib
import dataclasses as dc
import os
import time
import traceback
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


@dc.dataclass
class EngineInfo:
    """Which engine ran a sweep (goes into every sweep's summary)."""

    engine: str  # "dask-local" | "dask-scheduler" | "inline"
    workers: int
    scheduler: str  # address ("" for the inline engine)


def _run_one(fn: Callable, args: tuple, kwargs: dict) -> tuple[bool, Any, str, str, float]:
    """Worker side: run one case and catch everything, so a failure is data, not a crash."""
    start = time.perf_counter()
    try:
        value = fn(*args, **kwargs)
        return True, value, "", "", time.perf_counter() - start
    except BaseException as error:  # noqa: BLE001 - a case's failure is recorded, never fatal
        message = f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"
        return False, None, message, traceback.format_exc(), time.perf_counter() - start


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 2))


def run_cases(fn: Callable, cases: Sequence[tuple | dict] | Iterable, *,
              keys: Sequence[str] | None = None, workers: int | None = None,
              scheduler: str | None = None, timeout: float | None = None,
              on_result: Callable[[CaseOutcome], None] | None = None,
              progress: bool = True, description: str = "cases",
              inline: bool = False) -> tuple[list[CaseOutcome], EngineInfo]:
    """Run fn(*case) (a tuple) or fn(**case) (a dict) for every case on Dask.

    Returns the outcomes in the order of `cases` and the engine that ran them.
    `inline=True` runs in this process without Dask (debugging, and the one case of
    a sweep too small to be worth a cluster); everything else goes through Dask.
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
    outcomes: list[CaseOutcome | None] = [None] * len(cases)
    bar = _progress_bar(len(cases), description, progress)

    def record(i: int, ok: bool, value, error: str, tb: str, wall: float) -> None:
        outcome = CaseOutcome(i, keys[i], ok, value, error, tb, wall)
        outcomes[i] = outcome
        if on_result is not None:
            on_result(outcome)
        if bar is not None:
            bar.update(1)

    if inline:
        info = EngineInfo("inline", 1, "")
        for i, (args, kwargs) in enumerate(calls):
            record(i, *_run_one(fn, args, kwargs))
        _close(bar)
        return outcomes, info

    from distributed import Client, LocalCluster, as_completed

    cluster = None
    # The local cluster's whole life (a worker restarted after a timeout spawns again).
    environment = contextlib.ExitStack()
    if scheduler:
        client = Client(scheduler)
        info = EngineInfo("dask-scheduler", len(client.scheduler_info()["workers"]), scheduler)
    else:
        n = workers or default_workers()
        # Single-threaded worker processes: pydrake and BLAS are not shared between cases,
        # and one case per core is the fastest layout on this 2-core machine.
        environment.enter_context(glibc_malloc_defaults())
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
        client = Client(cluster)
        info = EngineInfo("dask-local", n, cluster.scheduler_address)
    try:
        futures = {}
        for i, (args, kwargs) in enumerate(calls):
            future = client.submit(_run_one, fn, args, kwargs, key=f"case-{keys[i]}-{i}",
                                   pure=False)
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


def _record_future(future, i: int, record) -> None:
    try:
        record(i, *future.result())
    except BaseException as error:  # the worker itself died (killed, out of memory)
        record(i, False, None, f"{type(error).__name__}: {error}", traceback.format_exc(), 0.0)


def _wait_with_timeouts(client, futures, pending, timeout, record) -> None:
    """Collect results as they finish; cancel and record cases past their time limit.

    A case's clock starts when the scheduler reports it processing on a worker, so cases
    queued behind others are not timed out for waiting.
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
        for worker, keys in client.processing().items():
            for key in keys:
                if key in by_key and by_key[key] in pending:
                    started.setdefault(by_key[key], now)
                    worker_of[by_key[key]] = worker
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

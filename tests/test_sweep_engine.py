"""The one engine (sweeps/engine.py): its local workers' environment, cases that wait
for others, and a case that waits for the cases it submits."""

import operator
import os
import sys
import time
from pathlib import Path

import cloudpickle
import pytest

from cornerlab.sweeps.engine import QUIET_HOUSEKEEPING, run_cases


def test_local_workers_keep_glibc_malloc_defaults_and_the_caller_its_environment(
        monkeypatch):
    """Dask's nanny gives its workers MALLOC_TRIM_THRESHOLD_=65536 (glibc's dynamic mmap
    threshold off: every large array mmapped afresh, cases ~20 % slower); the engine's
    local workers start without it and with Dask's other settings (one BLAS thread), and
    the caller's own value is back afterwards."""
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "12345")
    out, engine = run_cases(os.getenv, [("MALLOC_TRIM_THRESHOLD_",), ("OMP_NUM_THREADS",)],
                            workers=1, progress=False)
    assert engine.engine == "dask-local"
    assert [o.value for o in out] == [None, "1"]
    assert os.environ["MALLOC_TRIM_THRESHOLD_"] == "12345"


def _housekeeping():
    import dask

    return {key: dask.config.get(key) for key in QUIET_HOUSEKEEPING}


def test_local_workers_run_without_the_profiler_and_the_caller_keeps_its_config():
    """Dask's worker profiler samples every thread every 10 ms and the event loops tick
    every 20 ms: CPU a compute-bound case loses on a 2-core machine. The engine's local
    workers run with QUIET_HOUSEKEEPING (measured in benchmarks/cluster_housekeeping.py);
    the caller's Dask config is Dask's default again afterwards."""
    default = _housekeeping()  # in this process, before the cluster
    assert default["distributed.worker.profile.enabled"] is True  # Dask's own default
    out, _ = run_cases(_housekeeping, [()], workers=1, progress=False)
    assert out[0].ok, out[0].error
    assert out[0].value == QUIET_HOUSEKEEPING
    assert _housekeeping() == default


# Cases that wait for others, and a case that waits for cases it submits itself.
# The toy cases are shipped to the workers by value (this module is not importable there).
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def _write_later(path):
    time.sleep(0.5)  # a dependent started too early would find no file
    Path(path).write_text("written")
    return "wrote"


def _fail():
    raise RuntimeError("this case blew up")


def _read(path):
    return Path(path).read_text()


def _constant():
    return "ran"


def _submit_and_wait():
    """Like a study part that sweeps: its cases to the cluster it runs on."""
    from distributed import get_worker

    outcomes, info = run_cases(operator.mul, [(k, k) for k in range(4)], progress=False,
                               scheduler=get_worker().scheduler.address)
    return [o.value for o in outcomes], info.workers


def _dependent_cases(tmp_path):
    path = str(tmp_path / "a.txt")
    cases = [(_write_later, path), (_fail,), (_read, path), (_constant,), (_constant,)]
    after = [[], [], [0], [1], [1]]
    needs = [[], [], [0], [1], []]
    return cases, after, needs


def _run(fn, *args):
    return fn(*args)


@pytest.mark.parametrize("inline", [True, False])
def test_a_case_starts_after_the_cases_it_waits_for_and_is_skipped_when_one_it_needs_fails(
        tmp_path, inline):
    cases, after, needs = _dependent_cases(tmp_path)
    out, engine = run_cases(_run, cases, keys=list("abcde"), workers=2, progress=False,
                            inline=inline, after=after, needs=needs)
    assert engine.engine == ("inline" if inline else "dask-local")
    assert [o.ok for o in out] == [True, False, True, False, True]
    assert out[2].value == "written"  # it started after case a had written the file
    assert out[3].error == "skipped: needs b, which failed"
    assert out[4].value == "ran"  # it only waited for b


def test_a_case_listed_before_what_it_waits_for_is_refused():
    with pytest.raises(ValueError, match="not listed before it"):
        run_cases(_run, [(_constant,), (_constant,)], after=[[1], []], inline=True)


def test_a_waiting_case_has_its_own_worker_and_its_cases_the_compute_workers():
    """One compute worker: the waiting case's cases can only run if the waiting case does
    not hold it (else the sweep would hang: the timeout turns that into a failure)."""
    out, engine = run_cases(_run, [(_submit_and_wait,), (_constant,)], workers=1,
                            progress=False, waiting=[0], timeout=120)
    assert engine.workers == 1
    assert out[0].ok, out[0].error
    values, nested_workers = out[0].value
    assert values == [k * k for k in range(4)]
    assert nested_workers == 1  # the compute workers only
    assert out[1].value == "ran"


def _sleep(seconds):
    time.sleep(seconds)
    return seconds


def test_a_case_queued_behind_others_is_not_timed_out_for_waiting():
    """One worker, four 1.5 s cases and a 2.5 s limit: each runs within it, though the
    last waits 4.5 s for the worker (Dask's `processing` already lists the next case on
    the worker while one runs: no clock). A case that runs past the limit is stopped."""
    out, _ = run_cases(_sleep, [(1.5,)] * 4 + [(30.0,)], workers=1, progress=False,
                       timeout=2.5)
    assert [o.ok for o in out[:4]] == [True] * 4, [o.error for o in out]
    assert out[4].error == "timeout after 2.5 s"


def _burn(seconds):
    """Busy for `seconds` of this process's CPU: returns the CPU it measured."""
    start = time.process_time()
    while time.process_time() - start < seconds:
        pass
    return time.process_time() - start


def _submit_burns_and_wait(count, seconds, **engine):
    """Like a study part that sweeps: CPU-bound cases handed on, this case only waits."""
    if not engine:
        from distributed import get_worker

        engine = {"scheduler": get_worker().scheduler.address}
    outcomes, _ = run_cases(_burn, [(seconds,)] * count, progress=False, **engine)
    return sum(o.value for o in outcomes)


@pytest.mark.parametrize("inline", [True, False])
def test_a_case_counts_the_cpu_of_the_cases_it_hands_on(inline):
    """A case's cpu_seconds is its process's CPU while it ran plus that of the cases it
    handed to the cluster: a part that only waits for its sweep costs what its sweep
    cost (three cases of 0.3 s: at least 0.9 s), counted once when the sweep ran in the
    same process (inline: the process's own CPU already holds it; a double count would
    be 1.8 s). The cost of the engine's own threads over the case: under 0.5 s."""
    if inline:
        out, _ = run_cases(_submit_burns_and_wait, [{"count": 3, "seconds": 0.3, "inline": True},
                                                     {"count": 1, "seconds": 0.0, "inline": True}],
                           inline=True, progress=False)
        assert out[1].cpu_seconds < 0.5
    else:
        out, _ = run_cases(_submit_burns_and_wait, [(3, 0.3)], workers=1, waiting=[0],
                           progress=False, timeout=120)
    assert out[0].ok, out[0].error
    burnt = out[0].value
    assert burnt >= 0.9
    assert burnt <= out[0].cpu_seconds < burnt + 0.5

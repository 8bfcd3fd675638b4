"""The one engine (sweeps/engine.py): its local workers' environment."""

import os

from cornerlab.sweeps.engine import run_cases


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

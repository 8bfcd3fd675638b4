"""The multi-start runs its (side, start) solves on the Dask engine: the same solves as in
one process, bit for bit (IPOPT is deterministic), with the engine named in the report."""

import numpy as np

from cornerlab.optimization.multi_start import optimize_square
from cornerlab.optimization.side_problem import OptimizeConfig

# One side, two starts, a coarse grid and few iterations: the engine is under test here,
# the optimum itself is tests/test_motion_generator_optimization.py's.
SMALL = OptimizeConfig(directions=[[1.0, 0.0, 0.0]], grid_ratio=1.08, grid_step=5e-4,
                       constraint_points=101, max_iterations=25)


def test_dask_multi_start_equals_the_inline_one():
    inline = optimize_square(SMALL, starts=2, workers=1, progress=False)
    dask = optimize_square(SMALL, starts=2, workers=2, progress=False)
    assert inline["engine"] == "inline" and dask["engine"] == "dask-local"
    assert dask["workers"] == 2
    for a, b in zip(inline["sides"] + inline["single_start"],
                    dask["sides"] + dask["single_start"], strict=True):
        np.testing.assert_array_equal(a["alphas"], b["alphas"])
        assert a["cost"] == b["cost"]
    assert len(dask["solve_seconds"]) == 2


def test_multi_start_workers_keep_glibc_malloc_defaults():
    """Dask's nanny gives its workers MALLOC_TRIM_THRESHOLD_ (which turns glibc's dynamic
    mmap threshold off: the cost's large arrays were mmapped afresh, the solves 1.7x
    slower); the multi-start's workers start without it, with Dask's other settings."""
    import os

    from cornerlab.optimization.multi_start import _glibc_malloc_defaults
    from cornerlab.sweeps.engine import run_cases

    with _glibc_malloc_defaults():
        out, engine = run_cases(os.getenv, [("MALLOC_TRIM_THRESHOLD_",), ("OMP_NUM_THREADS",)],
                                workers=1, progress=False)
    assert engine.engine == "dask-local"
    assert [o.value for o in out] == [None, "1"]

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

"""Every script in examples/ runs and writes what it says."""

import runpy
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(script, tmp_path):
    module = runpy.run_path(str(script))
    written = module["main"](tmp_path)
    assert Path(written).exists() and Path(written).stat().st_size > 1000

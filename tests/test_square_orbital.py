"""The whole square with the orbital controller (slow: about a minute; run with -m slow)."""

import json

import pytest

from cornerlab.diagrams.square import SquareStudyConfig, run_square


@pytest.mark.slow
def test_orbital_square_reports_the_abb_keys_and_finishes(tmp_path):
    """Same report.json keys as the ABB square; all four corners reached; the gains the
    controller scheduled are in run/axis.csv as kp_i, kv_i, ki_i columns."""
    abb = run_square(SquareStudyConfig(), tmp_path / "abb", progress=False).report
    orbital = run_square(SquareStudyConfig(), tmp_path / "orbital", progress=False,
                         controller="orbital").report
    assert set(orbital) == set(abb)
    assert orbital["complete"], orbital["stop_reason"]
    written = json.loads((tmp_path / "orbital" / "report.json").read_text())
    assert written["controller"] == "orbital"
    header = (tmp_path / "orbital" / "run" / "axis.csv").read_text().split("\n", 1)[0]
    assert all(f"{g}_{i}" in header.split(",") for g in ("kp", "kv", "ki") for i in range(1, 7))

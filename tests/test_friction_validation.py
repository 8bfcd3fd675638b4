"""Friction feedforward validation (thesis secs 4.1.2-4.1.3) on short horizons.

The full study (`cornerlab friction validate`) runs joints 1-3 at 0.1, 0.5 and 1 rad/s
over the thesis' travels (periods of 3-36 s) and the circle in 10 s and 15 s. Here:
joint 1 at 0.5 rad/s over a 0.4 rad travel (one 2.5 s period) and a 3 s circle, with the
shipped encoder map (models/friction_map_encoder.yaml).
"""

import json

import pytest

from cornerlab.diagrams.friction_experiments import (
    FrictionValidationConfig,
    run_friction_validation,
)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("validate")
    config = FrictionValidationConfig(feedforwards=["none", "encoder"])
    config.sine.joints = [1]
    config.sine.speeds = [0.5]
    config.sine.half_travel = [0.2, 0.2, 0.2]
    config.circle.travel_times = [3.0]
    config.circle.settle = 0.2
    result = run_friction_validation(out, progress=False, config=config)
    assert json.loads((out / "report.json").read_text()) == json.loads(json.dumps(result))
    return result


def _band(report, controller, ff):
    (row,) = [r for r in report["sine"] if r["controller"] == controller
              and r["feedforward"] == ff]
    return row["error_band_rad"]


def test_pd_friction_feedforward_reduces_the_sine_error_band(report):
    none, ff = _band(report, "PD", "none"), _band(report, "PD", "encoder")
    # At least the thesis' -30 % on joint 1 at 0.5 rad/s. (This short, fast sweep has a
    # larger friction-free floor, an error ~ qdd of the station, than the study's: there
    # the twin removes ~80 %.)
    assert ff < 0.7 * none, (none, ff)


def test_with_the_full_pid_the_gain_is_smaller_than_with_pd(report):
    pd_gain = _band(report, "PD", "none") - _band(report, "PD", "encoder")
    pid_gain = _band(report, "PID", "none") - _band(report, "PID", "encoder")
    assert 0 < pid_gain < pd_gain  # rad: the integrator already fights friction (sec 4.1.2)
    pct = {(i["controller"], i["feedforward"]): i["encoder"]
           for i in report["improvement_pct"]["sine"]}
    assert pct[("PID", "encoder")] < pct[("PD", "encoder")]


def test_circle_feedforward_reduces_the_encoder_path_error_and_report_schema(report):
    rows = {(r["controller"], r["feedforward"]): r for r in report["circle"]}
    for controller in ("PD", "PID"):
        none, ff = rows[(controller, "none")], rows[(controller, "encoder")]
        assert ff["encoder_max_path_error_m"] < none["encoder_max_path_error_m"] < 1e-3
        for r in (none, ff):
            assert set(r) >= {"travel_time_s", "feedforward", "encoder_max_path_error_m",
                              "camera_max_path_error_m"}
            assert 0 < r["camera_max_path_error_m"] < 2e-3
    for r in report["sine"]:
        assert set(r) >= {"joint", "speed_rad_s", "controller", "feedforward", "error_band_rad"}
        assert r["controller"] in ("PD", "PID") and r["feedforward"] in ("none", "encoder")
    assert "| 1 | PD |" in report["markdown_table"]

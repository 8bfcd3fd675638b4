"""The hidden integral gain's secants through the closed loop (diagnosis/catalog.py
`secant_step`, `refit_step`; diagnosis/diagnose.py `_hidden_secant_point`): a gain the
torque log named is fitted again on a secant towards where the encoders put it."""

import json

import numpy as np
import pytest

from cornerlab.diagnosis.catalog import MIN_SECANT_SHARE, refit_step, secant_step


def test_refit_steps_go_to_the_point_or_five_per_cent_towards_it():
    h = 4.0
    assert secant_step(h, 4.5) == pytest.approx(0.5)
    assert secant_step(h, 4.1) is None and secant_step(h, np.nan) is None
    assert refit_step(h, 4.5) == pytest.approx(0.5)  # far enough: the secant to it
    assert refit_step(h, 4.1) == pytest.approx(MIN_SECANT_SHARE * h)  # near, above
    assert refit_step(h, 3.9) == pytest.approx(-MIN_SECANT_SHARE * h)  # near, below
    assert refit_step(h, np.nan) == pytest.approx(MIN_SECANT_SHARE * h)  # unknown: up


def _fit(joint, hidden_ki, sigma, h):
    from cornerlab.diagnosis.channels.whitening import Candidate
    from cornerlab.diagnosis.selection import FittedEffect

    c = Candidate(effect="hidden_integrator", joint=joint, channel="encoder",
                  param_names=["hidden_ki_delta"], X=np.zeros((5, 1)),
                  apply=lambda m, p: None, describe=lambda p: {"hidden_ki": h + p[0]})
    return FittedEffect(c, np.array([hidden_ki - h]), np.array([sigma]), 10.0, 0.5)


def test_a_refitted_gain_below_its_named_value_takes_the_secant_down():
    from cornerlab.diagnosis.diagnose import _hidden_secant_point

    hidden = [1.8, 1.4, 4.0, 0.2, 0.28, 0.22]
    unknown = ([np.nan] * 6, [np.nan] * 6)
    # Fitted on the secant up (the point unknown), the gain lands below it: another pass,
    # on the secant down.
    (values, _), moved = _hidden_secant_point([_fit(3, 3.87, 0.004, 4.0)], unknown, hidden,
                                              refit=(3,))
    assert moved and values[2] == pytest.approx(3.87)
    # Fitted there within its sigma: no pass more.
    (_, _), moved = _hidden_secant_point([_fit(3, 3.872, 0.004, 4.0)], (values, [0.004] * 6),
                                         hidden, refit=(3,))
    assert not moved
    # A joint that is not a refit keeps the plain secant: a fit within 5 % of the replay's
    # gain has no secant either way, so no pass more.
    (_, _), moved = _hidden_secant_point([_fit(3, 3.87, 0.004, 4.0)], unknown, hidden)
    assert not moved


def test_seed_20_case_236s_hidden_gain_is_named_within_2_sigma(tmp_path):
    from cornerlab.sweeps.detection import DetectionSweepConfig, draw_case, run_case

    case = draw_case(DetectionSweepConfig(seed=20), 236)
    truth = case["truth"]
    assert (truth["name"], truth["joint"], case["experiment"]) == (
        "hidden_integrator", 3, "sine")
    row = run_case(case, str(tmp_path))
    report = json.loads((tmp_path / "cases" / case["key"] / "diagnosis" / "report.json")
                        .read_text(encoding="utf-8"))
    named = [c for c in report["causes"] if c["effect"] == "hidden_integrator"]
    assert row["detected"] and len(named) == 1 and named[0]["channel"] == "encoder"
    # The sweep at 9e85eca had it 6.7 sigma high (3.873 +- 0.004 for 3.847).
    assert abs(row["calibration_z"]) < 2.0

"""Causes refined by the replay (diagnosis/refinement.py).

A lab-twin run with a large extra dead time (4 samples, drawn seed): the refinement by
replay, started 0.4 samples off (what a linearization's error looks like), must come
back to the hidden value within 2 sigma of its own uncertainty, in few replays; and
diagnose(refine=True) reports the linear and the refined values side by side.
"""

import numpy as np
import pytest

from cornerlab.diagnosis.catalog import draw_effect
from cornerlab.diagnosis.channels.whitening import Candidate
from cornerlab.diagnosis.diagnose import diagnose
from cornerlab.diagnosis.drive_estimation import (
    _apply_fractional_delay,
    _describe_fractional_delay,
)
from cornerlab.diagnosis.experiments import ExperimentConfig
from cornerlab.diagnosis.lab_twin import make_lab_data
from cornerlab.diagnosis.refinement import RefineConfig, refine_causes, truncated_run
from cornerlab.diagnosis.replay import replay_run, residuals
from cornerlab.diagnosis.selection import FittedEffect
from cornerlab.diagnosis.signals import signals_from_run
from cornerlab.models.robot_params import load_robot
from cornerlab.runs.run_format import read_run

SHORT = ExperimentConfig(duration=4.0)


@pytest.fixture(scope="module")
def delayed_run(tmp_path_factory):
    seed = int(np.random.default_rng(91).integers(10_000))
    hidden = draw_effect("delay", np.random.default_rng(seed), magnitude=4)
    return make_lab_data("sine", [hidden], tmp_path_factory.mktemp("lab"), seed=seed,
                         experiment_config=SHORT)


def test_truncated_run_keeps_the_start(delayed_run):
    run = read_run(delayed_run)
    short = truncated_run(run, 1.0)
    assert short.t[-1] <= run.t[0] + 1.0 < short.t[-1] + 2 * run.meta.period
    assert np.all(short.camera["t"] <= short.t[-1])
    np.testing.assert_array_equal(short.matrix("q")[:10], run.matrix("q")[:10])


def test_refinement_by_replay_recovers_a_large_delay(delayed_run):
    belief = load_robot("irb1600")
    run = read_run(delayed_run)
    sig = signals_from_run(run, belief, holdout_fraction=0.3, select_fraction=1 / 3)
    cand = Candidate("delay", None, "controller", ["extra_delay_samples"], X=np.zeros((1, 1)),
                     apply=_apply_fractional_delay, describe=_describe_fractional_delay,
                     lower=np.array([-2.0]), upper=np.array([8.0]))
    start = FittedEffect(cand, np.array([3.6]), np.array([0.1]), 0.0, 0.0)
    model = belief.copy()
    cand.apply(model, start.params)
    linear_res = [residuals(sig, replay_run(run, model))]
    out = refine_causes([run], [sig], belief, [start], linear_res,
                        config=RefineConfig(window_seconds=3.0))
    value, sigma = out.kept[0].params[0], out.kept[0].stderr[0]
    assert out.replays <= 30
    assert out.cost_refined < 0.1 * out.cost_linear
    assert 0 < sigma < 0.1
    assert abs(value - 4.0) <= 2 * sigma, (value, sigma)
    assert out.linear["delay"][0] == pytest.approx(3.6)


def test_diagnose_reports_linear_and_refined_values(delayed_run, tmp_path):
    report = diagnose([delayed_run], tmp_path / "out", progress=False, plots=False,
                      refine=True)
    (cause,) = report["causes"]
    assert cause["effect"] == "delay" and cause["refined"]
    assert set(cause["parameters_linear"]) == set(cause["parameters"])
    assert abs(cause["parameters"]["extra_delay_samples"] - 4.0) <= max(
        2 * cause["uncertainty"]["extra_delay_samples"], 1e-6)
    assert report["refinement"]["replays"] >= 1


@pytest.mark.slow
def test_doubled_friction_is_named_and_refined(tmp_path):
    """Friction +100 % on joint 2 (constant-velocity experiment): at its linear values the
    replay rejects it (other dynamics candidates absorb part of it); refined by replay it
    is named, its level change within 1 % of the hidden 100 % (the linear fit: 1.25 %
    low). Slow (tens of replays); the delay test above covers the same code fast."""
    seed = int(np.random.default_rng(92).integers(10_000))
    hidden = draw_effect("friction", np.random.default_rng(seed), joint=2, magnitude=1.0)
    run = make_lab_data("constant-velocity", [hidden], tmp_path / "lab", seed=seed,
                        experiment_config=SHORT)
    report = diagnose([run], tmp_path / "out", progress=False, plots=False, refine=True)
    causes = {(c["effect"], c["joint"]): c for c in report["causes"]}
    cause = causes[("friction", 2)]
    assert cause["refined"]
    # Within 2 sigma of its own uncertainty (the rule for large effects), and
    # within 1 % whatever sigma says.
    got = cause["parameters"]["relative_level_change"]
    assert abs(got - 1.0) <= max(2 * cause["uncertainty"]["relative_level_change"], 1e-6), \
        (got, cause["uncertainty"])
    assert got == pytest.approx(1.0, abs=0.01)


def test_wide_dead_zone_comes_out_within_two_sigma(tmp_path):
    """A 3 mrad dead zone on axis 1 (sine, drawn seed): named, and after the refinement
    within 2 sigma of the hidden width. The replay puts the gap on the stiffest gear the
    step allows (as the lab twin does): on the drivetrain's default 1e5 N m/rad gear the
    elastic deflection made the replay take the gap for 2.78 mrad (-7 %). The gear's
    stiffness is a nuisance (diagnosis/gap_gear.py): the sigma holds its share."""
    seed = int(np.random.default_rng(93).integers(10_000))
    hidden = draw_effect("backlash", np.random.default_rng(seed), joint=1, magnitude=3e-3)
    run = make_lab_data("sine", [hidden], tmp_path / "lab", seed=seed,
                        experiment_config=SHORT)
    report = diagnose([run], tmp_path / "out", progress=False, plots=False, refine=True)
    causes = {(c["effect"], c["joint"]): c for c in report["causes"]}
    assert ("backlash", 1) in causes, report["causes"]
    cause = causes[("backlash", 1)]
    got, sigma = cause["parameters"]["backlash"], cause["uncertainty"]["backlash"]
    assert 0 < sigma < 1e-4
    assert abs(got - 3e-3) <= 2 * sigma, (got, sigma)

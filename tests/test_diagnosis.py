"""Tests that hide an effect in lab-twin data and require the diagnosis to find it.

Each case draws the joint and magnitude from the effect's realistic range (seeded),
synthesizes a run with the lab twin (nominal robot + hidden effect + sensor noise) and
hands only the run folder to the diagnosis. It must name the hidden effect and joint and
nothing else, estimate the magnitude within 30 %, and the extended model must gain at
least 50 % on held-out data in the channel the effect shows in. Short experiments (4 s)
keep the suite fast; `pytest -m slow tests/test_diagnosis.py` sweeps many seeds.
"""

import json

import numpy as np
import pytest

from cornerlab.diagnosis.catalog import shows_in
from cornerlab.diagnosis.diagnose import diagnose
from cornerlab.diagnosis.experiments import ExperimentConfig
from cornerlab.diagnosis.lab_twin import SEALED_NAME, draw_effect, make_lab_data

SHORT = ExperimentConfig(duration=4.0)
# The catalog's first ten forms (the other engineers' forms have their own tests).
EFFECTS = ("friction", "backlash", "joint_elasticity", "delay", "joint_offset", "link_length",
           "camera_registration", "payload", "hidden_integrator", "static_torque")

# The experiment a lab would run to expose each effect.
EXPERIMENT = {
    "friction": "constant-velocity", "backlash": "sine", "joint_elasticity": "sine",
    "delay": "sine", "joint_offset": "sine", "link_length": "sine",
    "camera_registration": "sine", "payload": "sine", "hidden_integrator": "sine",
    "static_torque": "sine",
}


def estimated_magnitude(cause, hidden):
    p = cause["parameters"]
    e = hidden.effect
    if e == "friction":
        return p["relative_level_change"]
    if e == "backlash":
        return p["backlash"]
    if e == "joint_elasticity":
        return p["stiffness"]
    if e == "delay":
        return p["extra_delay_samples"]
    if e == "joint_offset":
        return p["zero_offset"]
    if e == "link_length":
        return p[f"{hidden.field}_delta"]
    if e == "payload":
        return p["mass_delta"]
    if e == "hidden_integrator":
        return p["hidden_ki"]
    if e == "static_torque":
        return p["sin_amplitude"]
    raise AssertionError(e)


def named(report):
    return {(c["effect"], c["joint"]) for c in report["causes"]}


def lab_case(tmp_path, experiment, hidden, seed):
    run = make_lab_data(experiment, hidden, tmp_path / "lab", seed=seed,
                        experiment_config=SHORT)
    return run, diagnose([run], tmp_path / "diagnosis", progress=False, plots=False)


@pytest.mark.parametrize("effect", EFFECTS)
def test_hidden_effect_is_found(effect, tmp_path):
    seed = 100 + EFFECTS.index(effect)
    hidden = draw_effect(effect, np.random.default_rng(seed))
    run, report = lab_case(tmp_path, EXPERIMENT[effect], [hidden], seed)
    assert named(report) == {(hidden.effect, hidden.joint)}, (hidden, report["causes"])
    cause = report["causes"][0]
    if effect == "camera_registration":
        got = np.array([cause["parameters"][k] for k in ("tx", "ty", "tz", "roll", "pitch",
                                                          "yaw")])
        truth = np.asarray(hidden.magnitude)
        # Translation and rotation each within 30 % (vector norm of the error).
        for part in (slice(0, 3), slice(3, 6)):
            assert np.linalg.norm(got[part] - truth[part]) <= 0.3 * np.linalg.norm(truth[part])
    elif effect == "delay":
        # The dead time is estimated as a real number (drive_estimation.py): exact to
        # solver precision from the clean torque log of this twin.
        assert estimated_magnitude(cause, hidden) == pytest.approx(hidden.magnitude, abs=1e-6)
    else:
        est = estimated_magnitude(cause, hidden)
        # A payload is [kg, centre of mass]: its mass here (tests/test_catalog_forms.py
        # checks the centre of mass).
        truth = hidden.magnitude if np.isscalar(hidden.magnitude) else hidden.magnitude[0]
        assert est == pytest.approx(truth, rel=0.3), (est, hidden)
    channel = shows_in(effect)
    assert report["gain"][channel] >= 0.5, report["gain"]
    # The extended model is a parameter file every diagram accepts.
    from cornerlab.models.robot_params import load_robot

    load_robot(report["extended_model"])
    # The diagnosis never read the sealed truth (it is beside, not inside, the run).
    assert not (run / SEALED_NAME).exists() and (run.parent / SEALED_NAME).exists()


@pytest.mark.parametrize("seed", [2, 4])
def test_a_hidden_integrator_beyond_the_drives_band_is_named(seed, tmp_path):
    """Axis 2's hidden integral gain 2.5x its default (3.5, written by the truth library)
    on the 3 s PD sine, with the lab drive's own gains drawn +-20 % around the defaults:
    named `hidden_integrator` on joint 2 within 10 % and within 2 sigma, by the encoders
    through the closed loop (the replay's sensitivity as the secant to a first estimate,
    then to the fitted gain until the fit stays on its point; a single secant came out
    2.6 sigma low on a seed-2 sweep case), whether the torque log's channel named it first
    (seed 2: the encoders fit it again from there; the torque log's own fits were 10-20 %
    off at 2.5-2.8 sigma in seed 2's sweep) or the torque noise hid it (seed 4: the
    secant starts at the torque log's estimate)."""
    from cornerlab.truths.library import Truth
    from cornerlab.truths.twin import make_truth_run

    run = make_truth_run("sine", Truth("hidden_integrator", 2, 3.5), tmp_path / "t",
                         seed=seed, experiment_config=ExperimentConfig(duration=3.0))
    report = diagnose([run], tmp_path / "d", progress=False, plots=False)
    assert named(report) == {("hidden_integrator", 2)}, report["causes"]
    cause = report["causes"][0]
    assert cause["channel"] == "encoder", cause
    from cornerlab.diagnosis.selection import SelectionConfig

    config = SelectionConfig()
    torque_log_named = [e["candidate"] for e in report["selection_log"]["controller"]
                        if e["bic_drop"] >= config.min_bic_drop
                        and e["selection_gain"] >= config.min_holdout_gain]
    assert torque_log_named == (["hidden_integrator[2]"] if seed == 2 else []), torque_log_named
    assert cause["parameters"]["hidden_ki"] == pytest.approx(3.5, rel=0.1), cause
    assert abs(cause["parameters"]["hidden_ki"] - 3.5) <= 2 * cause["uncertainty"]["hidden_ki"]
    # A plain int: the study writes the report's causes with json.dumps (a numpy integer
    # from the encoder channel's joint ranking failed the KR300 study).
    assert type(cause["joint"]) is int
    json.dumps(cause)


def test_a_change_of_the_whole_friction_map_is_named_by_its_scale(tmp_path):
    """Friction 35 % above the map on joint 2 (cold grease), written by the truth library
    through the robot file (truths/catalog_forms.py), on the 4 s circle: named `friction`
    on joint 2 by its one-parameter scale form (the four-level form pays four parameters
    for the same curve), the change within 2 sigma. (The sweep measures the rates; a
    change of 20 % on a 3 s run is below what the torque log's noise lets either form
    name.)"""
    from cornerlab.truths.library import Truth
    from cornerlab.truths.twin import make_truth_run

    run = make_truth_run("circle", Truth("friction", 2, 0.35), tmp_path / "t", seed=3,
                         experiment_config=ExperimentConfig(duration=3.0))
    report = diagnose([run], tmp_path / "d", progress=False, plots=False)
    assert named(report) == {("friction", 2)}, report["causes"]
    cause = report["causes"][0]
    assert set(cause["parameters"]) == {"relative_level_change"}, cause["parameters"]
    got = cause["parameters"]["relative_level_change"]
    sigma = cause["uncertainty"]["relative_level_change"]
    assert abs(got - 0.35) <= 2 * sigma, (got, sigma)


def test_warm_up_friction_is_named_through_the_closed_loop(tmp_path):
    """Friction warming up (the truth library's WarmUpFriction: -20 % over 10 minutes,
    here 200 s into it, about -13 % on joint 1) on a 3 s constant-velocity run: a change
    the torque log's noise hides from the dynamics channel, but the position loop turns
    it into encoder errors ten times their quantization. Named `friction` on joint 1 by
    the encoder channel (its replayed sensitivity), the mid-run change within 2 sigma
    and half the truth's own drift over the run."""
    from cornerlab.truths.library import Truth
    from cornerlab.truths.torques import warm_up_factor
    from cornerlab.truths.twin import make_truth_run

    elapsed = 200.0
    run = make_truth_run("constant-velocity", Truth("warm_up_friction", 1, elapsed),
                         tmp_path / "t", seed=171,
                         experiment_config=ExperimentConfig(duration=3.0))
    report = diagnose([run], tmp_path / "d", progress=False, plots=False)
    assert named(report) == {("friction", 1)}, report["causes"]
    cause = report["causes"][0]
    assert cause["channel"] == "encoder", cause
    sealed = json.loads((tmp_path / "t" / "truth.sealed.json").read_text())
    expected = sealed["truth"]["expected"]["relative_level_change"]  # w at mid-run - 1
    # The truth itself drifts during the run: half its change over the run is allowed
    # beside 2 sigma (the encoders fix the average to 0.05 %).
    duration = float(run_duration(run))
    drift = abs(warm_up_factor(elapsed + duration) - warm_up_factor(elapsed))
    assert -0.15 < expected < -0.1
    got = cause["parameters"]["relative_level_change"]
    sigma = cause["uncertainty"]["relative_level_change"]
    assert abs(got - expected) <= 2 * sigma + drift / 2, (got, expected, sigma, drift)


def run_duration(run):
    from cornerlab.runs.run_format import read_run

    t = read_run(run).t
    return t[-1] - t[0]


def test_null_case_claims_nothing(tmp_path):
    run, report = lab_case(tmp_path, "sine", [], seed=7)
    assert report["causes"] == []
    # ... and leaves nothing unexplained: every channel and joint at its noise floor.
    assert report["unexplained"] == [], report["unexplained"]
    # The camera residual is the camera's noise: 37 um RMS in 3-D (within 15 %).
    assert report["nominal_rms"]["camera"] == pytest.approx(37e-6, rel=0.15)


def test_two_hidden_effects_are_both_named(tmp_path):
    rng = np.random.default_rng(11)
    hidden = [draw_effect("joint_offset", rng, joint=3), draw_effect("payload", rng)]
    run, report = lab_case(tmp_path, "sine", hidden, seed=11)
    assert named(report) == {("joint_offset", 3), ("payload", None)}, report["causes"]
    assert report["gain"]["camera"] >= 0.5 and report["gain"]["torque"] >= 0.5


def test_replay_reproduces_a_nominal_run_sample_for_sample(tmp_path):
    """The replay diagram produces the same signals as the run (same robot: exact), every
    sample of it, whatever the run's length: the run cut after N samples is replayed N
    samples long. The last sample's log record is due exactly at the replay's end; with
    the run's decimal times some lengths put it a rounding error past the end (checked
    below, so the test has such a length), and those replays lost their last sample."""
    import dataclasses as dc

    from cornerlab.diagnosis.replay import replay_run
    from cornerlab.models.robot_params import default_robot
    from cornerlab.runs.run_format import read_run

    run_dir = make_lab_data("sine", [], tmp_path, seed=3, experiment_config=SHORT)
    full = read_run(run_dir)
    period = full.meta.period
    lengths = range(len(full.t) - 6, len(full.t) + 1)
    # What the replay's end was before: the run's span plus one period, in floating point.
    rounded_short = [n for n in lengths if (full.t[n - 1] - full.t[0]) + period < n * period]
    assert rounded_short, "no length in this range has the rounding case"
    for n in lengths:
        run = dc.replace(full, axis={k: v[:n] for k, v in full.axis.items()},
                         camera={k: v[full.camera["t"] <= full.t[n - 1]]
                                 for k, v in full.camera.items()})
        replay = replay_run(run, default_robot())
        assert len(replay.t) == n, (n, len(replay.t))
        np.testing.assert_allclose(replay.q, run.matrix("q"), atol=1e-12)
        np.testing.assert_allclose(replay.tau, run.matrix("tau"), atol=1e-9)


def test_camera_clock_offset_is_estimated_and_reported(tmp_path):
    from cornerlab.runs.run_format import read_run, write_run

    rng = np.random.default_rng(5)
    hidden = [draw_effect("joint_offset", rng, joint=2)]
    run_dir = make_lab_data("sine", hidden, tmp_path / "lab", seed=5, experiment_config=SHORT)
    run = read_run(run_dir)
    run.camera["t"] = run.camera["t"] + 0.0213  # the camera's own clock runs ahead
    run.meta.camera_clock = "own"  # (the lab twin's camera shares the axis clock)
    write_run(run, tmp_path / "shifted")
    report = diagnose([tmp_path / "shifted"], None, progress=False, plots=False)
    offset = report["camera_clock_offset_s"][str(tmp_path / "shifted")]
    assert offset == pytest.approx(0.0213, abs=1e-3)
    assert named(report) == {("joint_offset", 2)}


def test_diagnose_writes_reports_and_never_touches_input(tmp_path):
    import hashlib

    run_dir = make_lab_data("sine", [draw_effect("payload", np.random.default_rng(2))],
                            tmp_path / "lab", seed=2, experiment_config=SHORT)
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in run_dir.iterdir()}
    report = diagnose([run_dir], tmp_path / "out", progress=False)
    after = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in run_dir.iterdir()}
    assert before == after
    on_disk = json.loads((tmp_path / "out" / "report.json").read_text())
    # The keys other tools read (issue 10), never NaN (json.loads rejects none, so check
    # the text).
    for key in ("nominal_rms", "causes", "aliases", "rejected", "unexplained", "gain",
                "gain_kind", "drive_settings", "extended_model", "wall_seconds"):
        assert key in on_disk
    assert "NaN" not in (tmp_path / "out" / "report.json").read_text()
    assert on_disk["gain_kind"] == "within_run"
    assert on_disk["causes"][0]["effect"] == "payload"
    assert {"effect", "joint", "channel", "parameters", "parameters_linear", "uncertainty",
            "contribution"} <= set(on_disk["causes"][0])
    assert on_disk["causes"][0]["contribution"]["torque"] > 0.5
    assert "payload" in (tmp_path / "out" / "report.md").read_text()
    assert report["plots"] and all((tmp_path / "out" / p).exists() for p in report["plots"])


@pytest.mark.slow
def test_detection_rate_over_many_seeds(tmp_path):
    """On demand: random effects (effect, joint, magnitude drawn) over many seeds."""
    hits, total, failures = 0, 0, []
    for seed in range(1000, 1030):
        rng = np.random.default_rng(seed)
        hidden = draw_effect(str(rng.choice(EFFECTS)), rng)
        _, report = lab_case(tmp_path / str(seed), EXPERIMENT[hidden.effect], [hidden], seed)
        total += 1
        if named(report) == {(hidden.effect, hidden.joint)}:
            hits += 1
        else:
            failures.append((hidden.to_json(), sorted(named(report), key=str)))
    rate = hits / total
    print(f"detection rate {rate:.0%} over {total} seeds; misses: {failures}")
    assert rate >= 0.8


def test_replay_guard_every_8th_sample_changes_nothing_but_when_it_stops(tmp_path,
                                                                          monkeypatch):
    """The replay's safety monitor checks every SAFETY_CHECK_EVERY samples: a replay that
    completes (a payload the belief lacks) is the same to the bit as with a check at
    every sample; a runaway (ten times Table 2.1's kp with kv / 100) stops, at most
    SAFETY_CHECK_EVERY - 1 samples after the every-sample guard stopped it."""
    import dataclasses as dc

    import cornerlab.diagnosis.replay as replay_module
    from cornerlab.models.robot_params import default_robot
    from cornerlab.runs.run_format import read_run

    every = replay_module.SAFETY_CHECK_EVERY
    assert every == 8
    run = read_run(make_lab_data("sine", [draw_effect("payload", np.random.default_rng(2))],
                                 tmp_path / "lab", seed=3, experiment_config=SHORT))
    unstable = dc.replace(run, meta=dc.replace(run.meta, gains={
        "kp": [10 * k for k in run.meta.gains["kp"]],
        "kv": [k / 100 for k in run.meta.gains["kv"]],
        "ki": list(run.meta.gains["ki"])}))
    sparse = [replay_module.replay_run(r, default_robot()) for r in (run, unstable)]
    monkeypatch.setattr(replay_module, "SAFETY_CHECK_EVERY", 1)
    dense = [replay_module.replay_run(r, default_robot()) for r in (run, unstable)]
    assert sparse[0].complete and dense[0].complete
    for field in ("t", "q", "tau", "camera_t", "camera_xyz", "q_link"):
        np.testing.assert_array_equal(getattr(sparse[0], field), getattr(dense[0], field))
    assert not sparse[1].complete and not dense[1].complete
    assert 0 <= len(sparse[1].t) - len(dense[1].t) <= every - 1

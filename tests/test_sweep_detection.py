"""The detection sweep: every case accounted for, failures recorded, a killed sweep resumed."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from cornerlab.sweeps.detection import (
    COLUMNS,
    NULL_EVERY,
    CasesFile,
    DetectionSweepConfig,
    draw_case,
    longest_first,
    run_detection_sweep,
)
from cornerlab.truths.library import FORMS, NULL

SUMMARY_KEYS = ("cases", "engine", "workers", "wall_seconds", "detection_rate",
                "wrong_name_rate", "false_positive_rate", "unexplained_flag_rate", "calibration",
                "per_effect", "per_form")
# Short runs keep a case at a few seconds (the experiments' own tests cover the others);
# a generous time limit: on a loaded machine a case must not time out in these tests.
FAST = {"experiments": ["constant-velocity", "sine"], "duration": 1.5, "timeout": 900.0}


def _fast_config(cases, seed):
    return DetectionSweepConfig(cases=cases, seed=seed, **FAST)


def test_cases_are_drawn_from_seed_and_index():
    config = DetectionSweepConfig(cases=200, seed=4)
    cases = [draw_case(config, i) for i in range(200)]
    assert [draw_case(DetectionSweepConfig(cases=7, seed=4), i) for i in range(7)] == cases[:7]
    names = [c["truth"]["name"] for c in cases]
    assert sum(n == NULL for n in names) / len(names) >= 0.2
    forms = {c["truth"]["form"] for c in cases}
    assert forms == {"null", "catalog", "independent", "outside"}
    assert {c["experiment"] for c in cases} == {"square", "circle", "sine", "constant-velocity"}
    for c in cases:
        if c["truth"]["name"] != NULL:
            spec = FORMS[c["truth"]["name"]]
            assert spec.low <= abs(c["truth"]["magnitude"]) <= spec.high


def test_cases_are_submitted_longest_first_and_none_is_lost():
    """Squares (their whole 9.8 s motion) before sines and circles, constant velocity last;
    within an experiment the drawn order; the same cases, each once."""
    cases = [draw_case(DetectionSweepConfig(cases=60, seed=9), i) for i in range(60)]
    ordered = longest_first(cases)
    assert sorted(c["key"] for c in ordered) == sorted(c["key"] for c in cases)
    rank = {"square": 0, "sine": 1, "circle": 2, "constant-velocity": 3}
    ranks = [rank[c["experiment"]] for c in ordered]
    assert ranks == sorted(ranks) and ranks[0] == 0 and ranks[-1] == 3
    for experiment in rank:
        assert ([c["index"] for c in ordered if c["experiment"] == experiment]
                == [c["index"] for c in cases if c["experiment"] == experiment])


def test_naming_rules():
    payload, link3, lost = FORMS["off_axis_payload"], FORMS["heavier_link3"], FORMS["lost_motion"]
    assert payload.names_it("inertial", None, None) and not payload.names_it("inertial", 3, None)
    assert payload.names_it("payload", None, None)
    assert link3.names_it("inertial", 3, None) and not link3.names_it("inertial", None, None)
    assert link3.names_it("static_torque", 2, None) and not link3.names_it("static_torque", 1, None)
    assert lost.names_it("backlash", 2, 2) and not lost.names_it("backlash", 1, 2)
    assert not lost.names_it("friction", 2, 2)
    assert not FORMS["ripple_torque"].names_it("friction", 1, 1)


def _gear_play_deflection(experiment, width):
    """(link minus motor angle of joint 1 with the backlash truth's gap, the motor's
    encoder reading, its torque command, time): the rigid run's difference subtracted, so
    the logs' own alignment (one plant step) cancels."""
    from cornerlab.diagnosis.experiments import ExperimentConfig, experiment_reference
    from cornerlab.diagrams.experiment import run_reference
    from cornerlab.models.robot_params import load_robot
    from cornerlab.truths import catalog_forms

    def run(b):
        robot = load_robot("irb1600")
        if b:
            catalog_forms.backlash(robot, 1, b)
        reference, gains = experiment_reference(experiment, robot, ExperimentConfig())
        r = run_reference(robot, reference, gains=gains or None)
        link = np.interp(r.axis["t"], r.true_state["t"], r.true_state["q_true_1"])
        return r.axis["t"], r.axis["q_1"], r.axis["tau_1"], link - r.axis["q_1"]

    t, q, tau, d = run(width)
    _, _, _, d_rigid = run(0.0)
    n = min(len(d), len(d_rigid))
    return d[:n] - d_rigid[:n], q[:n], tau[:n], t[:n]


def _play_direction(q, width):
    """The play operator on the motor angle, over half the play: +1 after the motor moved
    `width` up, -1 after it moved it down (written here, not taken from the catalog)."""
    gap, out = 0.0, np.zeros(len(q))
    for k in range(1, len(q)):
        gap = min(max(gap + q[k] - q[k - 1], -0.5 * width), 0.5 * width)
        out[k] = gap / (0.5 * width)
    return out


def test_backlash_truth_closes_by_motion_on_the_square_and_by_torque_on_the_circle():
    """Why a backlash truth is named by either gear-play form (TruthForm names): with the
    joint's friction on the link, the link floats in its gap. On the square's slow axis-1
    moves the gear torque hardly leaves zero, and the play closes by the motor's direction
    of motion (the lost-motion form fits the deflection better than the torque's sign); on
    the circle the torque's sign sets the flank (the backlash form fits better). The
    deflection d = link - motor is -b/2 s for the flank s (RMS errors in units of b)."""
    from scipy.signal import savgol_filter

    from cornerlab.models.robot_params import load_robot

    joint = load_robot("irb1600").joints[0]
    motor_inertia = joint.gear_ratio ** 2 * joint.rotor_inertia
    b = 1e-3
    errors = {}
    for experiment in ("square", "circle"):
        d, q, tau, t = _gear_play_deflection(experiment, b)
        qdd = savgol_filter(q, 15, 3, deriv=2, delta=t[1] - t[0])
        torque_flank = np.sign(tau - motor_inertia * qdd)
        errors[experiment] = {
            "motion": np.sqrt(np.mean((d + 0.5 * b * _play_direction(q, b)) ** 2)) / b,
            "torque": np.sqrt(np.mean((d + 0.5 * b * torque_flank) ** 2)) / b,
            "none": np.sqrt(np.mean(d ** 2)) / b}
    square, circle = errors["square"], errors["circle"]
    # Measured: square 0.30 (motion) vs 0.38 (torque, no better than none: 0.39);
    # circle 0.59 (motion) vs 0.27 (torque).
    assert square["motion"] < 0.85 * square["torque"], errors
    assert square["motion"] < 0.85 * square["none"], errors
    assert circle["torque"] < 0.6 * circle["motion"], errors
    backlash = FORMS["backlash"]
    assert backlash.names_it("backlash", 1, 1) and backlash.names_it("lost_motion", 1, 1)
    assert not backlash.names_it("lost_motion", 2, 1)


def test_a_dead_time_within_the_drives_spread_is_not_scored():
    """An extra reference dead time on a drive drawn fast is the same drive as one drawn
    slow with none (the station runs the same axis computer), so such a case is not
    scored for detection; one beyond the drive's spread is."""
    from cornerlab.diagrams.station import StationConfig, resolved_configs
    from cornerlab.models.robot_params import load_robot
    from cornerlab.sweeps.detection import identifiable
    from cornerlab.truths.library import Truth

    default = StationConfig().axis.reference_delay_samples
    delayed, plain = load_robot("irb1600"), load_robot("irb1600")
    delayed.effects.extra_delay_samples = 2
    fast, slow = StationConfig(), StationConfig()
    fast.axis.reference_delay_samples = default - 1
    slow.axis.reference_delay_samples = default + 1
    assert resolved_configs(delayed, fast)[0] == resolved_configs(plain, slow)[0]

    truth = Truth("delay", None, 2.0)
    assert not identifiable(truth, {"reference_delay_samples": default + 1})
    assert identifiable(truth, {"reference_delay_samples": default + 2})
    assert identifiable(truth, {"reference_delay_samples": default - 2})
    assert identifiable(Truth("friction", 1, 0.4), {"relative_level_change": 0.4})


def test_twelve_case_sweep_on_two_workers(tmp_path):
    """11 drawn cases and one that raises: every case has its row, the failure is data."""
    config = _fast_config(12, seed=21)
    cases = [draw_case(config, i) for i in range(11)]
    bad = dict(draw_case(config, 11))
    bad["truth"] = {**bad["truth"], "name": "no_such_truth", "form": "catalog"}
    summary = run_detection_sweep(config, tmp_path, workers=2, progress=False,
                                  cases=[*cases, bad])
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["engine"] == "dask-local" and summary["workers"] == 2
    rows = CasesFile(tmp_path / "cases.csv").rows()
    assert sorted(r["key"] for r in rows) == sorted(c["key"] for c in [*cases, bad])
    assert summary["cases"] == 12 and summary["missing"] == []
    failed = [r for r in rows if r["status"] == "failed"]
    assert [r["key"] for r in failed] == [bad["key"]]
    assert "no_such_truth" in failed[0]["error"]
    assert summary["failed"] == 1
    nulls = [r for r in rows if r["form"] == "null"]
    assert len(nulls) == sum(1 for c in cases if c["index"] % NULL_EVERY == 0) >= 2
    assert summary["null_cases"] == len(nulls)
    # Rates are shares of the cases they apply to.
    for key in ("detection_rate", "false_positive_rate"):
        assert summary[key] is None or 0.0 <= summary[key] <= 1.0
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["cases"] == 12
    for plot in ("detection_vs_magnitude.png", "calibration_histogram.png"):
        assert (tmp_path / plot).stat().st_size > 1000
    print("12-case rates:", {k: summary[k] for k in SUMMARY_KEYS[4:9]})
    # The same folder again without --resume is refused (never overwritten).
    with pytest.raises(FileExistsError, match="--resume"):
        run_detection_sweep(config, tmp_path, workers=2, progress=False)


def _cli(*args):
    return [sys.executable, "-m", "cornerlab.cli", "sweep", "detection", *args,
            "--set", json.dumps(FAST), "--no-progress"]


def test_resume_after_kill_does_not_redo_finished_cases(tmp_path):
    out = tmp_path / "sweep"
    args = ("--cases", "4", "--seed", "8", "--workers", "2", "--out", str(out))
    proc = subprocess.Popen(_cli(*args), start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    table = out / "cases.csv"
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline:
            if table.exists() and len(CasesFile(table).rows()) >= 1:
                break
            if proc.poll() is not None:
                break
            time.sleep(0.5)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its Dask workers
        proc.wait(timeout=60)
    before = CasesFile(table).rows()
    assert 1 <= len(before) < 4, "the sweep should be killed part-way"
    done = subprocess.run(_cli(*args, "--resume"), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    after = CasesFile(table).rows()
    assert sorted(r["key"] for r in after) == [f"case{i:04d}" for i in range(4)]
    assert after[:len(before)] == before  # the finished rows kept as they were
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cases_run_now"] == 4 - len(before) and summary["resumed"] is True
    assert list(after[0]) == COLUMNS

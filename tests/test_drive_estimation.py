"""The drive's settings estimated from the run (diagnosis/drive_estimation.py).

The lab twin draws the drive around the IRB 1600 defaults per seed (diagnosis/lab_drive.py:
delays +-1 sample, hidden integral gain +-20 %) and logs the torque with noise and a
motor-side resolution. The estimate must recover what was drawn: exactly (to solver
precision) from a clean log, where the drive law recomputed from the logged signals is
the logged torque itself, and within 2 sigma of its own stated uncertainty from the
noisy one.
"""

import json

import numpy as np
import pytest

from cornerlab.diagnosis.drive_estimation import delayed, estimate_drive
from cornerlab.diagnosis.experiments import ExperimentConfig
from cornerlab.diagnosis.lab_drive import LabDrive
from cornerlab.diagnosis.lab_twin import SEALED_NAME, make_lab_data
from cornerlab.diagnosis.signals import signals_from_run
from cornerlab.models.robot_params import load_robot
from cornerlab.runs.run_format import read_run

SHORT = ExperimentConfig(duration=4.0)
# Ki = 0 on the sine experiment: the hidden gains of axes 1-3 act on every sample.
PROXIMAL = slice(0, 3)


def _estimate(tmp_path, seed, drive):
    run_dir = make_lab_data("sine", [], tmp_path / "lab", seed=seed, experiment_config=SHORT,
                            drive=drive)
    truth = json.loads((tmp_path / "lab" / SEALED_NAME).read_text())["drive"]
    belief = load_robot("irb1600")
    sig = signals_from_run(read_run(run_dir), belief)
    return estimate_drive([sig], [j.gear_ratio for j in belief.joints]), truth


def test_delayed_signal_is_linear_interpolation():
    # x(k) = 3 k + 1 delayed by 1.5 samples is 3 (k - 1.5) + 1 once k >= 1.5.
    k = np.arange(20.0)
    x = np.column_stack([3 * k + 1, -k])
    y = delayed(x, 1.5)
    np.testing.assert_allclose(y[2:, 0], 3 * (k[2:] - 1.5) + 1, atol=1e-12)
    np.testing.assert_allclose(y[2:, 1], -(k[2:] - 1.5), atol=1e-12)
    np.testing.assert_allclose(y[:2, 0], 1.0)  # the first sample held before the run


def test_clean_log_gives_the_drawn_drive_exactly(tmp_path):
    seed = int(np.random.default_rng(9).integers(1000))
    est, truth = _estimate(tmp_path, seed, LabDrive(torque_noise_fraction=0.0,
                                                    torque_step_motor=0.0))
    assert est.reference_delay_samples == pytest.approx(truth["reference_delay_samples"],
                                                        abs=1e-6)
    assert est.computation_delay_samples == pytest.approx(
        truth["computation_delay_samples"], abs=1e-6)
    np.testing.assert_allclose(est.hidden_ki[PROXIMAL], truth["hidden_ki"][PROXIMAL],
                               rtol=1e-6)


def test_perturbed_drive_settings_within_two_sigma(tmp_path):
    """Three lab drives (seeds drawn here): the delays and the hidden gains of axes 1-3,
    15 estimates, each against its own sigma. A 1-sigma that is right puts 95 % of them
    within 2 sigma: at least 12 of 15 must be (a right sigma fails this by chance with
    0.5 % probability; the two delays of one run count twice, their errors are opposite:
    the logs pin D + d far better than D), none beyond 3 sigma, and every sigma small
    enough to be useful."""
    seeds = np.random.default_rng(10).choice(1000, size=3, replace=False)
    z = []
    for seed in seeds:
        est, truth = _estimate(tmp_path / str(seed), int(seed), LabDrive())
        for key, sigma in (("reference_delay_samples", est.reference_delay_sigma),
                           ("computation_delay_samples", est.computation_delay_sigma)):
            assert 0 < sigma < 0.15, (seed, key, sigma)  # a tenth of a sample
            z.append((getattr(est, key) - truth[key]) / sigma)
        ki = np.asarray(est.hidden_ki[PROXIMAL])
        se = np.asarray(est.hidden_ki_sigma[PROXIMAL])
        true_ki = np.asarray(truth["hidden_ki"][PROXIMAL])
        assert all(est.hidden_ki_identified[PROXIMAL]), seed
        assert np.all(se < 0.15 * true_ki), (seed, se / true_ki)
        z.extend((ki - true_ki) / se)
        # The wrist's integrals are far below the log's noise: said, not guessed.
        assert not any(est.hidden_ki_identified[3:]), seed
        assert est.to_json()["delays_uncertainty"]["reference_delay_samples"] == \
            pytest.approx(est.reference_delay_sigma)
    z = np.abs(np.asarray(z))
    assert np.sum(z <= 2.0) >= 12, np.round(z, 2)
    assert np.all(z <= 3.0), np.round(z, 2)


def test_fractional_delay_is_estimated_as_fractional(tmp_path):
    """A robot whose drive has 1.5 samples more dead time than the IRB 1600's (realized by
    the axis computer's linear interpolation between samples), logged with noise: the
    estimate is 2 + 1.5 samples within 2 sigma, not rounded."""
    from cornerlab.models.robot_params import save_robot

    robot = load_robot("irb1600")
    robot.effects.extra_delay_samples = 1.5
    save_robot(robot, tmp_path / "slow_drive.yaml")
    seed = int(np.random.default_rng(11).integers(1000))
    run_dir = make_lab_data("sine", [], tmp_path / "lab", seed=seed, experiment_config=SHORT,
                            hidden_robot=tmp_path / "slow_drive.yaml",
                            drive=LabDrive(delay_spread=0, hidden_ki_spread=0.0))
    est = estimate_drive([signals_from_run(read_run(run_dir), robot)],
                         [j.gear_ratio for j in robot.joints])
    assert 0 < est.reference_delay_sigma < 0.15
    assert abs(est.reference_delay_samples - 3.5) <= 2 * est.reference_delay_sigma, est


def _estimate_with(reference, computation, hidden, identified):
    from cornerlab.diagnosis.drive_estimation import DriveEstimate

    return DriveEstimate(reference, 0.05, computation, 0.05, hidden, [0.1] * 6, identified,
                         [0.3] * 6, 500)


def test_nuisance_drive_is_the_estimate_within_the_tolerance():
    """Closed form: delays rounded to whole samples, the computation delay held within
    +-1 of its default (d = 1), the reference delay its default when beyond +-1 or
    between samples (D = 2), identified hidden gains held within +-20 % of theirs, the
    others left at their defaults."""
    from cornerlab.systems.axis_computer import AxisComputerConfig

    base = AxisComputerConfig()
    h0 = base.hidden_ki
    est = _estimate_with(1.04, 3.7, [1.7, 2.5, 0.2, 9.0, 0.3, 0.2],
                         [True, True, True, False, False, False])
    n = est.nuisance(base)
    assert n["reference_delay_samples"] == 1  # 1.04 rounded, inside [1, 3]
    far = _estimate_with(4.6, 1.0, h0, [False] * 6).nuisance(base)
    assert far["reference_delay_samples"] == 2  # beyond the band: the default; a cause
    between = _estimate_with(2.5, 1.0, h0, [False] * 6).nuisance(base)
    assert between["reference_delay_samples"] == 2  # half a sample: not the drive's clock
    assert n["computation_delay_samples"] == 2  # 3.7 -> 4, held at 1 + 1
    np.testing.assert_allclose(n["hidden_ki"][:3], [1.7, 1.2 * h0[1], 0.8 * h0[2]])
    np.testing.assert_allclose(n["hidden_ki"][3:], h0[3:])  # not identified: the defaults


class _FixedDrive(LabDrive):
    """A drive off the defaults by fixed amounts (not LabDrive's draw)."""

    def draw(self, seed, axis):
        axis.reference_delay_samples = 1  # the default is 2
        axis.hidden_ki = [1.15 * h for h in axis.hidden_ki]
        return {"reference_delay_samples": 1,
                "computation_delay_samples": axis.computation_delay_samples,
                "hidden_ki": list(axis.hidden_ki)}


def test_null_run_with_an_off_default_drive_names_nothing(tmp_path):
    """Nothing hidden but the drive one sample faster than the defaults and its hidden
    gains 15 % above them (inside the drive's tolerance): the diagnosis replays with the
    drive it estimated, names no cause and leaves no channel above its noise."""
    from cornerlab.diagnosis.diagnose import diagnose

    seed = int(np.random.default_rng(12).integers(1000))
    run_dir = make_lab_data("sine", [], tmp_path / "lab", seed=seed,
                            experiment_config=ExperimentConfig(duration=3.0),
                            drive=_FixedDrive())
    report = diagnose([run_dir], tmp_path / "diag", progress=False, plots=False)
    used = report["drive_settings"]["used"]
    assert used["reference_delay_samples"] == 1
    h0 = np.asarray(_default_axis().hidden_ki)
    # The hidden gains of axes 1-3 refined by replay: within 5 % of the truth (1.15 h0).
    np.testing.assert_allclose(used["hidden_ki"][:3], 1.15 * h0[:3], rtol=0.05)
    assert report["causes"] == [], report["causes"]
    assert report["unexplained"] == [], [(u["channel"], u["joint"], u["ratio"])
                                         for u in report["unexplained"]]


def _default_axis():
    from cornerlab.systems.axis_computer import AxisComputerConfig

    return AxisComputerConfig()


def test_own_joint_chord_jacobian_is_the_forward_difference_on_each_joints_rows():
    """own_joint_chord_jacobian (one replay with every gain stepped at once) against the
    column-by-column forward difference (refinement.chord_jacobian) on a residual laid out
    as the refinement's, samples x 3 joints raveled by rows: where each joint's rows depend
    on its own gain only, the two are equal (to 1e-9, a quadratic response stepped by
    0.02); where joint 2's gain also moves joint 3, the own-joint form drops the coupling
    and joint 3's column carries it, scaled by the ratio of the two steps. The step goes
    inward at an upper bound. It is evaluated once (the chord) however often the solver
    asks."""
    from cornerlab.diagnosis.drive_replay_fit import own_joint_chord_jacobian
    from cornerlab.diagnosis.refinement import chord_jacobian

    t = np.linspace(0.0, 1.0, 50)
    joints = [0, 1, 2]
    calls = []

    def separable(z, coupling=0.0):
        calls.append(1)
        own = np.column_stack([np.sin(3 * t) * z[0] ** 2, t * z[1] + 0.5 * z[1] ** 2,
                               np.cos(t) * z[2] + coupling * z[1] * t])
        return own.ravel()

    z0, lo, hi = np.array([1.0, 0.8, 1.2]), np.zeros(3), np.array([2.0, 2.0, 1.21])
    f0 = separable(z0)
    full = chord_jacobian(separable, z0, f0, lo, hi, 0.02)(z0)
    calls.clear()
    own_jac = own_joint_chord_jacobian(separable, z0, f0, lo, hi, 0.02, joints, 3)
    own = own_jac(z0)
    assert own_jac(z0 + 0.1) is own and len(calls) == 1
    np.testing.assert_allclose(own, full, atol=1e-9)

    coupled = lambda z: separable(z, coupling=0.7)  # noqa: E731
    f0 = coupled(z0)
    full = chord_jacobian(coupled, z0, f0, lo, hi, 0.02)(z0)
    own = own_joint_chord_jacobian(coupled, z0, f0, lo, hi, 0.02, joints, 3)(z0)
    joint_of_entry = np.arange(len(f0)) % 3
    rows = [joint_of_entry == i for i in joints]
    for i in joints:
        assert np.all(own[~rows[i], i] == 0)
    np.testing.assert_allclose(own[rows[0], 0], full[rows[0], 0], atol=1e-9)
    np.testing.assert_allclose(own[rows[1], 1], full[rows[1], 1], atol=1e-9)
    # Joint 3's rows also saw joint 2's step: its column carries the coupling times
    # h2 / h3 (h2 = 0.02; h3 = -0.024, 2 % of 1.2 taken inward at the bound 1.21), the
    # form's one approximation.
    h2, h3 = 0.02, -0.024
    np.testing.assert_allclose(own[rows[2], 2], full[rows[2], 2] + full[rows[2], 1] * h2 / h3,
                               atol=1e-9)
    assert np.abs(full[rows[2], 1]).max() > 0.5  # the coupling it drops

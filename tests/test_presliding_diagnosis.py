"""Pre-sliding friction in the diagnosis: the catalog's friction entry fits a joint's
level together with its pre-sliding displacement through the closed loop, and names an
independent truth (truths/torques.py's LuGre friction, its own law and code) that the
map's level alone could not explain."""

import json

import numpy as np
import pytest

from cornerlab.diagnosis.catalog import CATALOG, PRESLIDING_MAX, load_extensions


def test_the_friction_entry_offers_the_level_with_the_presliding_displacement():
    from cornerlab.diagnosis.catalog import EncoderContext
    from cornerlab.models.robot_params import default_robot

    load_extensions()
    belief = default_robot()
    n = belief.num_joints
    steps = []

    def replay(model):
        # A stand-in closed loop: the encoders move by the joint's friction level change
        # and its pre-sliding displacement (independent columns, so the fit can tell).
        steps.append(model)
        out = np.zeros((50, n))
        for j in range(n):
            f, f0 = model.friction[j], belief.friction[j]
            out[:, j] = ((f.coulomb_pos / f0.coulomb_pos - 1.0) * np.sin(np.arange(50))
                         + f.presliding_displacement * np.cos(np.arange(50)))
        return out

    ctx = EncoderContext(belief=belief, joints=[3], replayed=np.zeros((50, n)),
                         replay=replay)
    signatures = CATALOG["friction"].signatures["encoder"](ctx)
    # One replay for the level alone, two for the secants (every joint stepped at once).
    assert len(steps) == 3
    both = [s for s in signatures if len(s.param_names) == 2]
    assert [s.joint for s in both] == [3]
    s = both[0]
    assert s.param_names == ["relative_level_change", "presliding_displacement_delta"]
    # Secants: sin for the level, cos for the displacement (exact: the stand-in is
    # linear), on joint 3's own column only.
    assert np.allclose(s.X[:, 2, 0], np.sin(np.arange(50)), atol=1e-12)
    assert np.allclose(s.X[:, 2, 1], np.cos(np.arange(50)), atol=1e-9)
    assert not np.any(s.X[:, [0, 1, 3, 4, 5], :])
    # Bounds keep the resulting model admissible: levels >= 0, 0 <= x_p <= 3 arcmin.
    assert s.lower.tolist() == [-1.0, 0.0] and s.upper[1] == PRESLIDING_MAX
    model = belief.copy()
    s.apply(model, np.array([0.3, 2e-4]))
    f, f0 = model.friction[2], belief.friction[2]
    assert f.coulomb_pos == pytest.approx(1.3 * f0.coulomb_pos)
    assert f.presliding_displacement == pytest.approx(2e-4)
    model.validate()
    # A later pass takes its secants to the given point: the stand-in stays linear, so the
    # same columns, from replays at that point.
    ctx.friction_secants = {3: (0.7, 2.5e-4)}
    steps.clear()
    again = [s for s in CATALOG["friction"].signatures["encoder"](ctx)
             if len(s.param_names) == 2][0]
    assert np.allclose(again.X, s.X, atol=1e-9)
    assert steps[1].friction[2].presliding_displacement == pytest.approx(2.5e-4)
    assert steps[2].friction[2].coulomb_pos == pytest.approx(1.7 * f0.coulomb_pos)


def test_a_friction_fit_off_its_secant_point_moves_the_point_there():
    from cornerlab.diagnosis.channels.whitening import Candidate
    from cornerlab.diagnosis.diagnose import _friction_secant_points
    from cornerlab.diagnosis.selection import FittedEffect

    def fit(params, stderr, names=("relative_level_change", "presliding_displacement_delta")):
        c = Candidate(effect="friction", joint=2, channel="encoder", param_names=list(names),
                      X=np.zeros((5, len(names))), apply=lambda m, p: None)
        return FittedEffect(c, np.array(params), np.array(stderr), 10.0, 0.5)

    # 1 sigma off the default point (0.1, 1e-4) in the level: moved to the fit.
    secants, moved = _friction_secant_points([fit([0.7, 1.2e-4], [0.02, 1e-5])], {})
    assert moved and secants == {2: (0.7, 1.2e-4)}
    # Within a sigma of its point in both: stays.
    secants, moved = _friction_secant_points([fit([0.71, 1.25e-4], [0.02, 1e-5])], secants)
    assert not moved and secants == {2: (0.7, 1.2e-4)}
    # A fit at zero is stepped to a usable secant; the one-parameter scale is not a pass's.
    secants, moved = _friction_secant_points([fit([0.0, 0.0], [0.001, 1e-7])], {})
    assert moved and secants == {2: (0.02, 5e-6)}
    assert _friction_secant_points([fit([0.5], [0.01], names=("relative_level_change",))],
                                   {}) == ({}, False)


@pytest.mark.parametrize("seed, index, joint, experiment", [
    (14, 129, 3, "square"),  # joint 3's 0.25 N m level: only the encoders see it
    # With the cubic derivative filter the torque log's fit failed the replay and the
    # encoders fitted the level with pre-sliding (+79 % +- 1.5 % for +81 %, the encoders'
    # gain 0.97). With the quintic the torque log's map fit (+20 % +- 195 %) passes the
    # replay, the encoders never try the joint and their gain is 0.20: a friction the
    # torque log names is not fitted again through the closed loop, as a hidden gain is.
    pytest.param(18, 246, 2, "constant-velocity", marks=pytest.mark.xfail(
        strict=True, reason="a friction the torque log names is not refitted through "
                            "the encoders (diagnose._encoder_stage)")),
])
def test_a_lugre_truth_is_named_friction_on_its_joint_with_its_level_within_2_sigma(
        tmp_path, seed, index, joint, experiment):
    from cornerlab.sweeps.detection import DetectionSweepConfig, draw_case, run_case

    case = draw_case(DetectionSweepConfig(seed=seed), index)
    truth = case["truth"]
    assert (truth["name"], truth["joint"], case["experiment"]) == (
        "lugre_friction", joint, experiment)
    assert truth["magnitude"] > 0.3  # 30-100 % above the map, with pre-sliding
    row = run_case(case, str(tmp_path))
    report = json.loads((tmp_path / "cases" / case["key"] / "diagnosis" / "report.json")
                        .read_text(encoding="utf-8"))
    named = [c for c in report["causes"] if c["effect"] == "friction" and c["joint"] == joint]
    assert row["detected"] and not row["wrong_name"] and len(named) == 1
    assert named[0]["channel"] == "encoder"
    assert "presliding_displacement_delta" in named[0]["parameters"]
    assert abs(row["calibration_z"]) < 2.0  # the level against the truth's, in its sigma
    assert report["gain"]["encoder"] > 0.5


def test_the_torque_channel_takes_a_beliefs_presliding_along_the_run():
    from cornerlab.diagnosis.channels.dynamics import belief_friction
    from cornerlab.models.robot_params import default_robot
    from cornerlab.systems.robot_friction import joint_friction_torque

    belief = default_robot()
    period = 0.004032
    t = np.arange(500) * period
    v = np.column_stack([0.05 * np.sin(2 * np.pi * t)] * 6)  # reversals every 0.5 s
    plain = belief_friction(belief, v, period)
    assert np.array_equal(plain, belief_friction(belief, v))  # no pre-sliding: the map
    belief.friction[2].presliding_displacement = 2e-4
    sliding = belief_friction(belief, v, period)
    # Joint 3 lags the map after each reversal (at most 2 Fs), the others are the map.
    assert np.array_equal(np.delete(sliding, 2, axis=1), np.delete(plain, 2, axis=1))
    lag = np.abs(sliding[:, 2] - plain[:, 2])
    f3 = belief.friction[2]
    assert 0.1 * f3.static_pos < lag.max() <= f3.static_pos + f3.static_neg
    # Mid-stroke, after 8 mrad of sliding (40 x_p), the two agree (to e^-40 of the level).
    mid = np.argmin(np.abs(t - 0.25))
    assert abs(sliding[mid, 2] - plain[mid, 2]) < 1e-4 * joint_friction_torque(f3, 0.05)

"""Friction identification (thesis sec 4.1) recovers the robot's friction.

The full study (`cornerlab friction identify`) runs the 14 speeds of Table 4.1 with
holds of 1.2-4 s on joints 1-3 (~320 simulated seconds). This test runs 8 of them
(the fewest an order-7 fit of joint 3 needs) with 1 s holds and no sensor noise.
"""

import json

import numpy as np
import pytest

from cornerlab.identification.camera_joints import joint_angle_from_camera, tool_points
from cornerlab.identification.friction_identification import (
    FrictionIdentificationConfig,
    constant_speed_plan,
    run_friction_identification,
)
from cornerlab.identification.friction_map import MapEvaluator, load_friction_map
from cornerlab.models.robot_params import default_robot
from cornerlab.systems.robot_friction import joint_friction_torque

SPEEDS = (0.05, 0.1, 0.2, 0.3, 0.45, 0.6, 0.75, 0.9)


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    out = tmp_path_factory.mktemp("ident")
    config = FrictionIdentificationConfig(min_hold=1.0, max_hold=1.0, settle=0.4,
                                          acceleration=4.0, rest=0.1)
    config.station.camera.noise_sigma_per_axis = 0.0
    config.station.axis.encoder_counts_per_rev = 0  # no quantization
    report = run_friction_identification(out, speeds=SPEEDS, progress=False, config=config)
    return out, report


def test_noise_free_identification_recovers_the_friction_within_5_percent(identified):
    out, report = identified
    robot = default_robot()
    for kind in ("encoder", "camera"):
        fmap = load_friction_map(out / f"friction_map_{kind}.yaml")
        assert [jm.order for jm in fmap.joints] == [4, 6, 7]  # sec 4.1.1
        ev = MapEvaluator(fmap, 6)
        for jm in fmap.joints:
            for side, sign in (("positive", 1.0), ("negative", -1.0)):
                # Dense grid inside the identified range (0.05-0.9 rad/s, each direction).
                v = sign * np.linspace(SPEEDS[0], SPEEDS[-1], 500)
                fit = ev.joint_torque(jm.joint - 1, v)
                true = joint_friction_torque(robot.friction[jm.joint - 1], v)
                rel = np.max(np.abs(fit - true) / np.abs(true))
                assert rel < 0.05, f"{kind} map, joint {jm.joint} {side}: {100 * rel:.2f} %"
    # the report says the same (and was written)
    on_disk = json.loads((out / "report.json").read_text())
    worst = max(e["max_rel_error_pct"] for m in on_disk["fit_error"].values()
                for j in m.values() for e in j.values())
    assert worst < 5.0
    assert len(on_disk["points"]) == 3 * len(SPEEDS)
    assert (out / "runs" / "ident_j2_v0.30" / "axis.csv").exists()
    assert (out / "friction_map_joint_3.png").exists()


def test_eq_4_14_half_difference_is_the_mean_friction(identified):
    # tau_fr(c) of eq 4.14 = (f(+c) - f(-c)) / 2: the direction-independent part.
    robot = default_robot()
    for p in identified[1]["points"]:
        f = robot.friction[p["joint"] - 1]
        odd = (joint_friction_torque(f, p["speed_rad_s"])
               - joint_friction_torque(f, -p["speed_rad_s"])) / 2
        assert p["tau_fr_eq_4_14_nm"] == pytest.approx(odd, rel=0.02), p  # 2 %


def test_profile_of_eq_4_1_sweeps_the_same_positions_both_ways():
    belief = default_robot()
    config = FrictionIdentificationConfig()
    plan = constant_speed_plan(belief, 2, 0.4, config, 0.004032)
    q, qd = plan.reference.q[:, 1], plan.reference.qd[:, 1]
    assert q[0] == pytest.approx(q[-1], abs=1e-12)  # back where it started
    assert qd.max() == pytest.approx(0.4) and qd.min() == pytest.approx(-0.4)
    t = plan.reference.t
    plus = (t >= plan.plus_window[0]) & (t <= plan.plus_window[1])
    minus = (t >= plan.minus_window[0]) & (t <= plan.minus_window[1])
    assert np.allclose(qd[plus], 0.4) and np.allclose(qd[minus], -0.4)  # no ramp inside
    assert np.all(plan.reference.q[:, [0, 2, 3, 4, 5]] == plan.reference.q[0, [0, 2, 3, 4, 5]])
    with pytest.raises(ValueError, match="joint 1 at 0.9 rad/s sweeps"):
        constant_speed_plan(belief, 1, 0.9, FrictionIdentificationConfig(hold_travel=5.0,
                                                                         max_hold=5.0), 0.004032)


def test_camera_joint_angle_inverts_the_forward_kinematics():
    params = default_robot()
    rng = np.random.default_rng(1)
    q_true = np.array([0.1, 0.4, -0.3, 0.2, 0.8, -0.4]) + 0.05 * rng.standard_normal((20, 6))
    points = tool_points(params, q_true)
    for joint in (1, 2, 3):
        q_enc = q_true.copy()
        q_enc[:, joint - 1] += 0.01 * rng.standard_normal(20)  # wrong only in that joint
        q = joint_angle_from_camera(params, joint, q_enc, points)
        assert np.allclose(q, q_true[:, joint - 1], atol=1e-12)  # exact closed form

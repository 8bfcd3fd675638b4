"""Analytic inverse kinematics: every branch verified by the DH forward kinematics."""

import json

import numpy as np
import pytest
from robot_variants import variant_robot as shared_variant_robot

from cornerlab.kinematics.forward import dh_frames, forward_points
from cornerlab.kinematics.inverse import (
    IkSolution,
    ik_6dof,
    ik_point,
    wrist_center_ik,
)
from cornerlab.models.robot_params import default_robot


def variant_robot():
    return shared_variant_robot(tool_offset=False)

TOL = 1e-9  # m for positions, dimensionless for rotation entries (brief: round trip 1e-9)


def angle_diff(a, b):
    return (np.asarray(a) - np.asarray(b) + np.pi) % (2 * np.pi) - np.pi


def random_poses(params, n, seed):
    """Flange poses of random q over the full circle of every joint (all branches occur)."""
    rng = np.random.default_rng(seed)
    qs = rng.uniform(-np.pi, np.pi, size=(n, 6))
    return qs, [dh_frames(params, q)[-1] for q in qs]


def arm_labels_from_geometry(frames):
    """Shoulder/elbow read off the frame origins, independently of the solver's formulas."""
    shoulder_axis, elbow, wc = frames[1][:3, 3], frames[2][:3, 3], frames[4][:3, 3]
    azimuth = np.arctan2(wc[1], wc[0])
    x1 = frames[1][:3, 0]  # horizontal, along the arm
    front = np.cos(np.arctan2(x1[1], x1[0]) - azimuth) > 0
    radial = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    w = np.array([(wc - shoulder_axis) @ radial, (wc - shoulder_axis)[2]])
    e = np.array([(elbow - shoulder_axis) @ radial, (elbow - shoulder_axis)[2]])
    above = w[0] * e[1] - w[1] * e[0] > 0  # elbow on the upper side of shoulder -> wrist
    return front, above, w[0]


@pytest.mark.parametrize("make_params", [default_robot, variant_robot])
def test_every_6dof_branch_round_trips(make_params):
    params = make_params()
    qs, poses = random_poses(params, 150, seed=21)
    n_eight = 0
    for q_true, X in zip(qs, poses, strict=True):
        sols = ik_6dof(params, X)
        assert len(sols) in (4, 8)
        n_eight += len(sols) == 8
        labels = {tuple(sorted(s.branch.items())) for s in sols}
        assert len(labels) == len(sols), "branch labels must be distinct"
        matched = 0
        for s in sols:
            Y = dh_frames(params, s.q)[-1]
            np.testing.assert_allclose(Y, X, atol=TOL, rtol=0, err_msg=f"branch {s.branch}")
            matched += np.max(np.abs(angle_diff(s.q, q_true))) < 1e-7
        assert matched == 1, f"q = {q_true} is not exactly one of the branches"
    assert n_eight > 50  # both shoulders reach most targets: the back branches are exercised


def test_branch_labels_mean_what_they_say():
    params = default_robot()
    qs, poses = random_poses(params, 100, seed=5)
    for X in poses:
        for s in ik_6dof(params, X):
            frames = dh_frames(params, s.q)
            front, above, ahead = arm_labels_from_geometry(frames)
            assert front == (s.branch["shoulder"] == "front")
            if ahead > 0.05:  # "up" is defined for a wrist centre ahead of the shoulder axis
                assert above == (s.branch["elbow"] == "up"), s.branch
            # nominal wrist: noflip is q5 >= 0
            assert (s.q[4] >= 0) == (s.branch["wrist"] == "noflip"), (s.q, s.branch)
            assert np.all(np.abs(s.q[3:]) <= np.pi + 1e-12)  # joints 4-6 closest to 0
    zero = ik_point(params, forward_points(params, np.zeros(6))["wrist_center"])
    assert zero[0].branch == {"shoulder": "front", "elbow": "up"}
    np.testing.assert_allclose(zero[0].q, np.zeros(6), atol=1e-12)


def test_wrist_center_ik_all_four_branches():
    params = default_robot()
    rng = np.random.default_rng(8)
    for _ in range(200):
        q = np.concatenate([rng.uniform(-np.pi, np.pi, 3), np.zeros(3)])
        target = forward_points(params, q)["wrist_center"]
        sols = wrist_center_ik(params, target)
        assert len(sols) in (2, 4)
        for s in sols:
            assert s.q.shape == (3,)
            got = forward_points(params, np.concatenate([s.q, [0.4, -1.0, 2.0]]))["wrist_center"]
            np.testing.assert_allclose(got, target, atol=TOL, rtol=0, err_msg=f"{s.branch}")


def test_wrist_singular_pose_round_trips():
    params = default_robot()
    X = dh_frames(params, [0.3, 0.2, -0.1, 0.5, 0.0, 0.2])[-1]  # q5 = 0: axes 4 and 6 aligned
    sols = ik_6dof(params, X)
    assert len(sols) == 8
    for s in sols:
        np.testing.assert_allclose(dh_frames(params, s.q)[-1], X, atol=TOL, rtol=0)
        if s.branch["shoulder"] == "front" and s.branch["elbow"] == "up":  # the arm of q
            assert any("wrist singular" in n for n in s.notes)
            assert s.q[3] == 0.0 or abs(abs(s.q[3]) - np.pi) < 1e-12  # q4 put at 0 (or pi)


def test_ik_point_flange_default_orientation_faces_up():
    params = default_robot()
    target = [0.6, 0.2, 0.9]
    sols = ik_point(params, target, point="flange")
    assert len(sols) == 8
    for s in sols:
        X = dh_frames(params, s.q)[-1]
        np.testing.assert_allclose(X[:3, 3], target, atol=TOL, rtol=0)
        np.testing.assert_allclose(X[:3, :3], np.eye(3), atol=TOL, rtol=0)  # z6 = +z0
    assert any(s.within_limits for s in sols)
    # The default is the flange orientation of q = (0, 0, 0, 0, -pi/2, 0).
    np.testing.assert_allclose(dh_frames(params, [0, 0, 0, 0, -np.pi / 2, 0])[-1][:3, :3],
                               np.eye(3), atol=1e-15)


def test_ik_point_tool_and_oriented_wrist_center():
    params = default_robot()
    R = dh_frames(params, [0.2, 0.3, -0.4, 0.5, -0.6, 0.7])[-1][:3, :3]
    for point, key in (("tool", "tool"), ("wrist_center", "wrist_center"), ("flange", "flange")):
        target = [0.7, -0.1, 0.6]
        sols = ik_point(params, target, point=point, orientation=R)
        assert len(sols) == 8
        for s in sols:
            np.testing.assert_allclose(forward_points(params, s.q)[key], target, atol=TOL, rtol=0)
            np.testing.assert_allclose(dh_frames(params, s.q)[-1][:3, :3], R, atol=TOL, rtol=0)


def test_square_start_needs_the_tool_down():
    """The thesis square's wrist centre (0.45, 0, 0.13) is too low for a tool facing up."""
    params = default_robot()
    flange_up = [0.45, 0.0, 0.13 + 0.065]
    up = ik_point(params, flange_up, point="flange")
    assert not any(s.within_limits for s in up)
    assert any("joint 5 (joint_5)" in v for s in up for v in s.violations)
    down = ik_point(params, [0.45, 0.0, 0.13 - 0.065], point="flange", orientation="down")
    ok = [s for s in down if s.within_limits]
    assert ok
    np.testing.assert_allclose(forward_points(params, ok[0].q)["wrist_center"], [0.45, 0, 0.13],
                               atol=TOL, rtol=0)


def test_q456_is_used_for_wrist_center_targets():
    params = default_robot()
    sols = ik_point(params, [0.6, 0.3, 0.5], q456=[0.1, 0.2, 0.3])
    assert len(sols) == 4
    for s in sols:
        np.testing.assert_array_equal(s.q[3:], [0.1, 0.2, 0.3])


def test_unreachable_targets_raise_with_numbers():
    params = default_robot()
    with pytest.raises(ValueError, match=r"unreachable.*distance 1\.8500 m .*outside "
                                         r"\[0\.1250, 1\.0750\] m"):
        wrist_center_ik(params, [2.0, 0.0, 0.5])
    far = np.eye(4)
    far[:3, 3] = [0.0, 1.5, 1.2]
    with pytest.raises(ValueError, match="unreachable"):
        ik_6dof(params, far)
    with pytest.raises(ValueError, match="joint-1 axis"):
        wrist_center_ik(params, [0.0, 0.0, 1.0])
    # Inside the front annulus (distance 0 from the joint-2 axis): only the back reaches.
    sols = wrist_center_ik(params, [0.15, 0.0, 0.4865])
    assert {s.branch["shoulder"] for s in sols} == {"back"}


def test_out_of_limit_solutions_are_flagged():
    params = default_robot()
    q = np.array([2.0, 0.3, 0.2, 0.0, 0.0, 0.0])  # q1 beyond its 1.9199 rad limit
    sols = ik_point(params, forward_points(params, q)["wrist_center"])
    front_up = next(s for s in sols if s.branch == {"shoulder": "front", "elbow": "up"})
    np.testing.assert_allclose(front_up.q, q, atol=1e-12)
    assert not front_up.within_limits
    assert front_up.violations == [
        "joint 1 (joint_1) = 2.0000 rad is above its upper limit 1.9199 rad"
    ]
    inside = ik_point(params, forward_points(params, np.zeros(6))["wrist_center"])[0]
    assert inside.within_limits and inside.violations == []


def test_bad_inputs_and_geometry_class():
    params = default_robot()
    with pytest.raises(ValueError, match="proper rotation"):
        ik_6dof(params, np.diag([1.0, 1.0, 2.0, 1.0]))
    with pytest.raises(ValueError, match="3 finite numbers"):
        ik_point(params, [0.5, np.nan, 0.5])
    with pytest.raises(ValueError, match="point must be"):
        ik_point(params, [0.5, 0.1, 0.5], point="elbow")
    bad = default_robot()
    bad.joints[1].d = 0.05
    with pytest.raises(ValueError, match=r"joint 2 \(joint_2\) d = 0\.05 m, needs 0"):
        wrist_center_ik(bad, [0.6, 0.0, 0.8])
    bad = default_robot()
    bad.joints[3].alpha = 0.0
    with pytest.raises(ValueError, match=r"joint 4 \(joint_4\) alpha"):
        ik_6dof(bad, np.eye(4))


def test_to_json_is_serialisable():
    sol = ik_point(default_robot(), [0.6, 0.3, 0.5])[0]
    assert isinstance(sol, IkSolution)
    data = json.loads(json.dumps(sol.to_json()))
    assert data["branch"] == {"shoulder": "front", "elbow": "up"}
    assert len(data["q"]) == 6 and data["within_limits"] is True

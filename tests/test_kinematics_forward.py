"""Forward kinematics: plant vs the closed-form DH product (eqs 3.1-3.18) vs eq 3.19."""

import numpy as np
import pytest
from robot_variants import variant_robot as shared_variant_robot

from cornerlab.kinematics.forward import (
    dh_frames,
    dh_frames_batch,
    forward_points,
    plant_points,
    tool_points_batch,
)
from cornerlab.models.robot_params import default_robot
from cornerlab.models.robot_plant import make_robot_plant

TOL = 1e-12  # m (positions) and dimensionless (rotation entries): rounding only


def variant_robot():
    return shared_variant_robot(tool_offset=True)


def random_configs(params, n, seed):
    rng = np.random.default_rng(seed)
    lo = np.array([j.position_limits[0] for j in params.joints])
    hi = np.array([j.position_limits[1] for j in params.joints])
    return rng.uniform(lo, hi, size=(n, params.num_joints))


def test_batched_chain_equals_the_plant_with_a_placed_base():
    """The batched DH chain (the diagnosis' forward kinematics at every camera sample)
    against the MultibodyPlant, an independent implementation, with the base placed off
    the world origin and turned (the lab model's registration): 1e-12 m."""
    params = variant_robot()
    params.base_xyz = [0.3, -0.2, 0.1]
    params.base_rpy = [0.02, -0.05, 0.7]
    model = make_robot_plant(params)
    context = model.plant.CreateDefaultContext()
    Q = random_configs(params, 60, seed=11)
    frames = dh_frames_batch(params, Q)
    tools = tool_points_batch(params, Q)
    for k, q in enumerate(Q):
        plant = plant_points(model, q, context)
        np.testing.assert_allclose(tools[k], plant["tool"], atol=TOL, rtol=0)
        X_flange = model.bodies[-1].body_frame().CalcPoseInWorld(context).GetAsMatrix4()
        np.testing.assert_allclose(frames[-1][k], X_flange, atol=TOL, rtol=0)
    # Without the base: the same chain relative to DH frame 0.
    X0 = dh_frames_batch(params, Q[:1])[0][0]
    local = tool_points_batch(params, Q, in_world=False)
    np.testing.assert_allclose(local @ X0[:3, :3].T + X0[:3, 3], tools, atol=TOL, rtol=0)


@pytest.mark.parametrize("make_params", [default_robot, variant_robot])
def test_plant_equals_dh_product_at_random_configurations(make_params):
    params = make_params()
    model = make_robot_plant(params)
    context = model.plant.CreateDefaultContext()
    for q in random_configs(params, 120, seed=7):
        frames = dh_frames(params, q)
        plant = plant_points(model, q, context)
        for i, body in enumerate(model.bodies):
            X_plant = body.body_frame().CalcPoseInWorld(context).GetAsMatrix4()
            np.testing.assert_allclose(X_plant, frames[i], atol=TOL, rtol=0,
                                       err_msg=f"DH frame {i} at q = {q}")
        closed = forward_points(params, q)
        for name in ("flange", "wrist_center", "tool"):
            np.testing.assert_allclose(plant[name], closed[name], atol=TOL, rtol=0,
                                       err_msg=f"{name} at q = {q}")


def test_zero_configuration_points():
    params = default_robot()
    pts = forward_points(params, np.zeros(6))
    a1, d1, a2, d4, d6 = 0.15, 0.4865, 0.475, 0.6, 0.065  # Table 3.1
    np.testing.assert_allclose(pts["wrist_center"], [a1 + d4, 0.0, d1 + a2], atol=TOL, rtol=0)
    # q5 = 0 points the flange along the forearm (+x0), the tool 50 mm further out.
    np.testing.assert_allclose(pts["flange"], [a1 + d4 + d6, 0.0, d1 + a2], atol=TOL, rtol=0)
    np.testing.assert_allclose(pts["tool"], [a1 + d4 + d6 + 0.05, 0.0, d1 + a2], atol=TOL, rtol=0)
    frames = dh_frames(params, np.zeros(6))
    assert len(frames) == 7
    np.testing.assert_array_equal(frames[0], np.eye(4))


def test_flange_equals_thesis_eq_3_19():
    """o_6 as printed in the thesis (eq 3.19, nominal offsets folded in), to 1e-12 m."""
    params = default_robot()
    a1, d1, a2, d4, d6 = 0.15, 0.4865, 0.475, 0.6, 0.065
    for q in random_configs(params, 50, seed=3):
        c1, c2, c3, c4, c5, c6 = np.cos(q)
        s1, s2, s3, s4, s5, s6 = np.sin(q)
        o6 = [
            a1 * c1 + d6 * (c5 * (c1 * c2 * c3 - c1 * s2 * s3)
                            - s5 * (s1 * s4 + c4 * (c1 * c2 * s3 + c1 * c3 * s2)))
            + d4 * (c1 * c2 * c3 - c1 * s2 * s3) + a2 * c1 * s2,
            a1 * s1 + d6 * (c5 * (c2 * c3 * s1 - s1 * s2 * s3)
                            + s5 * (c1 * s4 - c4 * (c2 * s1 * s3 + c3 * s1 * s2)))
            + d4 * (c2 * c3 * s1 - s1 * s2 * s3) + a2 * s1 * s2,
            d1 + a2 * c2 - d4 * (c2 * s3 + c3 * s2)
            - d6 * (c5 * (c2 * s3 + c3 * s2) + c4 * s5 * (c2 * c3 - s2 * s3)),
        ]
        np.testing.assert_allclose(forward_points(params, q)["flange"], o6, atol=TOL, rtol=0)


def test_tool_is_flange_pose_times_tracked_point():
    params = variant_robot()
    q = random_configs(params, 1, seed=11)[0]
    X = dh_frames(params, q)[-1]
    expected = X[:3, :3] @ np.array(params.tool.tracked_point) + X[:3, 3]
    np.testing.assert_allclose(forward_points(params, q)["tool"], expected, atol=TOL, rtol=0)


def test_wrong_joint_vector_is_rejected():
    params = default_robot()
    with pytest.raises(ValueError, match=r"shape \(5,\), expected \(6,\)"):
        dh_frames(params, np.zeros(5))
    with pytest.raises(ValueError, match=r"joint 3 \(joint_3\) is nan"):
        forward_points(params, [0, 0, np.nan, 0, 0, 0])

"""Forward kinematics: the closed-form DH product (thesis eqs 3.1-3.18) and the plant's.

``dh_frames`` multiplies the DH matrices of eq 3.3 directly and never touches the
MultibodyPlant, so tests can use it as an independent check of the plant that
models/robot_plant.py builds; ``plant_points`` asks the plant the same questions.
All positions are in metres in the world frame of the plant: the base frame (DH frame 0)
placed by ``RobotParams.base_xyz`` / ``base_rpy`` (the identity by default, so for the IRB
1600 world = base frame).
"""

from __future__ import annotations

import numpy as np

from cornerlab.kinematics.joint_checks import check_joint_vector
from cornerlab.models.robot_params import RobotParams
from cornerlab.models.robot_plant import base_transform, dh_transforms

POINT_NAMES = ("flange", "wrist_center", "tool")


def dh_frames(params: RobotParams, q) -> list[np.ndarray]:
    """Poses X_W T_0^i (eq 3.18) of DH frames i = 0..n in the world frame, as 4x4 arrays.

    T_0^i = A_1 ... A_i (eq 3.1) with theta_i = sign_i q_i + theta_offset_i + zero_offset_i,
    prepended by the base pose X_W = base_transform(params) (identity by default). Frame 0
    is the base, frame n the flange. q is not limit-checked.
    """
    q = check_joint_vector(params, q, check_limits=False)
    return [np.array(X[0]) for X in dh_frames_batch(params, q[None, :])]


def dh_frames_batch(params: RobotParams, Q, *, in_world: bool = True) -> list[np.ndarray]:
    """``dh_frames`` for joint vectors Q (N, n) at once: a list of n + 1 arrays (N, 4, 4).

    in_world=False leaves out the base pose (frames relative to DH frame 0). The diagnosis
    evaluates the chain at every camera sample, many times: one numpy product per joint
    instead of one Python loop per sample."""
    Q = np.atleast_2d(np.asarray(Q, float))
    if Q.shape[1] != params.num_joints:
        raise ValueError(f"joint array has {Q.shape[1]} columns, the robot "
                         f"{params.num_joints}")
    X0 = base_transform(params) if in_world else np.eye(4)
    frames = [np.broadcast_to(X0, (len(Q), 4, 4))]
    for k, jp in enumerate(params.joints):
        theta = jp.sign * Q[:, k] + jp.theta_offset + jp.zero_offset
        frames.append(frames[-1] @ dh_transforms(theta, jp.d, jp.a, jp.alpha))
    return frames


def tool_points_batch(params: RobotParams, Q, *, in_world: bool = True) -> np.ndarray:
    """The tracked tool point (N, 3) of ``forward_points`` for joint vectors Q (N, n)."""
    flange = dh_frames_batch(params, Q, in_world=in_world)[-1]
    tip = np.asarray(params.tool.tracked_point, float)
    return np.einsum("nij,j->ni", flange[:, :3, :3], tip) + flange[:, :3, 3]


def _points_from_poses(X_flange: np.ndarray, p_wc: np.ndarray, params: RobotParams) -> dict:
    tool = X_flange[:3, :3] @ np.asarray(params.tool.tracked_point, float) + X_flange[:3, 3]
    return {"flange": X_flange[:3, 3].copy(), "wrist_center": np.array(p_wc, float), "tool": tool}


def forward_points(params: RobotParams, q) -> dict:
    """Flange origin, wrist centre (origin of frame ``params.wrist_center_frame``) and
    tracked tool point (flange pose applied to ``params.tool.tracked_point``), m, world frame."""
    frames = dh_frames(params, q)
    return _points_from_poses(frames[-1], frames[params.wrist_center_frame][:3, 3], params)


def plant_points(model, q, context=None) -> dict:
    """``forward_points`` through the MultibodyPlant of ``model`` (a RobotModel).

    Pass a plant context to reuse it across calls (it is overwritten with q).
    """
    q = check_joint_vector(model.params, q, check_limits=False)
    plant = model.plant
    if context is None:
        context = plant.CreateDefaultContext()
    for joint, qi in zip(model.joints, q, strict=True):
        joint.set_angle(context, qi)
    X_flange = model.flange_frame.CalcPoseInWorld(context).GetAsMatrix4()
    p_wc = model.wrist_center_frame.CalcPoseInWorld(context).translation()
    points = _points_from_poses(X_flange, p_wc, model.params)
    # The plant's own tool frame, not the flange pose times tracked_point: an independent
    # read of the same point.
    points["tool"] = np.array(model.tool_frame.CalcPoseInWorld(context).translation(), float)
    return points

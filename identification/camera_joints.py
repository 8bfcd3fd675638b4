"""One joint's angle from camera points (thesis sec 4.1: velocities "from the camera").

When a single joint i moves, the tool point turns on a circle about joint i's axis
(z of DH frame i-1, through its origin). With the other joints at their encoder values,
the camera point fixes the angle of joint i in closed form: project the predicted point
(all joints at the encoder values) and the measured point onto the plane normal to the
axis; the signed angle between the projections is the correction to the encoder angle,
divided by the joint's DH sign. The component along the axis (and any camera error
in it) drops out.

All positions in the robot base frame, m; angles rad. Vectorized over samples.
"""

import numpy as np

from cornerlab.kinematics.forward import dh_frames_batch, tool_points_batch


def dh_chain(params, Q):
    """Frames T_0^0..T_0^n for joint vectors Q (N, n): list of (N, 4, 4), base frame."""
    return dh_frames_batch(params, Q, in_world=False)


def tool_points(params, Q) -> np.ndarray:
    """The tracked tool point (N, 3) for joint vectors Q (N, n), base frame."""
    return tool_points_batch(params, Q, in_world=False)


def joint_angle_from_camera(params, joint, q_encoder, camera_xyz) -> np.ndarray:
    """Angle of joint `joint` (1-based) that puts the tool point at camera_xyz (N, 3), the
    other joints at q_encoder (N, n). Rows with NaN camera points give NaN."""
    q_encoder = np.atleast_2d(np.asarray(q_encoder, float))
    p_cam = np.atleast_2d(np.asarray(camera_xyz, float))
    if len(q_encoder) != len(p_cam):
        raise ValueError(f"{len(q_encoder)} encoder rows for {len(p_cam)} camera rows")
    if not 1 <= joint <= params.num_joints:
        raise ValueError(f"joint {joint} out of range 1..{params.num_joints}")
    frames = dh_chain(params, q_encoder)
    axis_frame = frames[joint - 1]
    z = axis_frame[:, :3, 2]
    origin = axis_frame[:, :3, 3]
    flange = frames[-1]
    tip = np.asarray(params.tool.tracked_point, float)
    p_pred = np.einsum("nij,j->ni", flange[:, :3, :3], tip) + flange[:, :3, 3]

    def project(p):
        r = p - origin
        return r - np.einsum("ni,ni->n", r, z)[:, None] * z

    a, b = project(p_pred), project(p_cam)
    radius = np.linalg.norm(a, axis=1)
    if np.any(radius < 1e-3):
        raise ValueError(f"joint {joint}: the tool point lies on the joint axis (within 1 mm);"
                         " its angle cannot be seen by the camera")
    delta = np.arctan2(np.einsum("ni,ni->n", z, np.cross(a, b)), np.einsum("ni,ni->n", a, b))
    return q_encoder[:, joint - 1] + delta / params.joints[joint - 1].sign


def encoder_at(times, axis_t, q_encoder) -> np.ndarray:
    """Encoder joint vectors (N, n) linearly interpolated at other (camera) times."""
    q_encoder = np.asarray(q_encoder, float)
    return np.column_stack([np.interp(times, axis_t, q_encoder[:, k])
                            for k in range(q_encoder.shape[1])])

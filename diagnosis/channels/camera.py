"""The camera channel: the camera must see the belief's forward kinematics of the
encoders. What the motor-side encoders cannot see appears here (catalog: joint_offset,
link_length, camera_registration, backlash, joint_elasticity)."""

import numpy as np

from cornerlab.diagnosis.channels.whitening import candidates, make_channel, stacked_rows


def tool_points(params, q):
    from cornerlab.kinematics.forward import tool_points_batch

    return tool_points_batch(params, q)


def tool_jacobian(params, q, h=1e-7):
    """d p_tool / d q by central differences of the closed-form FK (error ~h^2 = 1e-14)."""
    m, n = q.shape
    # All 2n shifted joint arrays through one batched chain.
    shifts = np.concatenate([np.eye(n) * h, -np.eye(n) * h])  # (2n, n)
    p = tool_points(params, (q[None, :, :] + shifts[:, None, :]).reshape(-1, n))
    p = p.reshape(2 * n, m, 3)
    return np.stack([(p[j] - p[n + j]) / (2 * h) for j in range(n)], axis=-1)  # (M, 3, n)


def apply_registration(params, p):
    eff = getattr(params, "effects", None)
    if eff is None or (not any(eff.camera_rpy) and not any(eff.camera_translation)):
        return p
    from pydrake.math import RollPitchYaw

    R = RollPitchYaw(eff.camera_rpy).ToRotationMatrix().matrix()
    return p @ R.T + np.asarray(eff.camera_translation)


def camera_residual(signals, belief):
    """Camera minus the belief's FK of the encoders at the camera times, (M_total, 3) m."""
    out = []
    for sig in signals:
        if sig.camera_xyz is None:
            continue
        predicted = apply_registration(belief, tool_points(belief, sig.camera_q))
        out.append(sig.camera_xyz - predicted)
    return np.vstack(out) if out else np.zeros((0, 3))


def interp_columns(t_new, t, values):
    return np.column_stack([np.interp(t_new, t, values[:, i]) for i in range(values.shape[1])])


def build_camera_channel(signals, belief, axis_config):
    """Camera minus the belief's forward kinematics and the catalog's camera-channel
    candidates (None without camera data)."""
    from cornerlab.diagnosis.catalog import CameraContext
    from cornerlab.diagnosis.channels.dynamics import applied_torque

    d = axis_config.computation_delay_samples
    cam = [s for s in signals if s.camera_xyz is not None and len(s.camera_t)]
    if not cam:
        return None
    r = camera_residual(cam, belief)
    chan, scales = make_channel("camera", r, stacked_rows(cam, "camera_fit"),
                                stacked_rows(cam, "camera_select"), "m")
    cq = np.vstack([s.camera_q for s in cam])
    J = tool_jacobian(belief, cq)  # (M, 3, n)
    velocity = np.vstack([interp_columns(s.camera_t, s.t, s.qd) for s in cam])
    v_tool = np.einsum("mij,mj->mi", J, velocity)
    shared = np.concatenate([np.full(len(s.camera_t), s.camera_clock_shared) for s in cam])
    if not shared.all():
        # A camera on its own clock: its fine offset d (t_true = t_camera - d), r ~ -v d,
        # is fitted with every hypothesis (fixed at 0 on shared-clock runs).
        chan.nuisance = (np.where(shared[:, None], 0.0, -v_tool) / scales).reshape(-1, 1)
        chan.nuisance_names = ("camera_clock_offset_s",)
    tau_app = np.vstack([interp_columns(s.camera_t, s.t, applied_torque(s, d)) for s in cam])
    qdd = np.vstack([s.camera_qdd for s in cam])
    jm = np.array([j.gear_ratio ** 2 * j.rotor_inertia for j in belief.joints])
    # The gear transmits the motor torque less the motor's own inertia torque.
    ctx = CameraContext(belief=belief, q=cq, p=tool_points(belief, cq), J=J,
                        gear_torque=tau_app - jm * qdd,
                        tool_velocity_shared_clock=np.where(shared[:, None], v_tool, 0.0))
    return chan, candidates("camera", ctx, scales)

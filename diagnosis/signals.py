"""From a measured run to the aligned signals the diagnosis works with.

Encoder positions are differentiated with a Savitzky-Golay filter (a local cubic fit:
quantization noise would explode in plain differences); the camera is put on the axis
computer's clock (its clock offset estimated against the encoders' forward kinematics)
and the encoder signals are interpolated to the camera's sample times. Every sample
carries a fit/held-out flag: the first `1 - holdout_fraction` of a run fits the
effects, the rest scores them.
"""

import dataclasses as dc

import numpy as np


@dc.dataclass
class RunSignals:
    name: str
    period: float
    t: np.ndarray  # (N,)
    q: np.ndarray  # (N, n) encoder position (motor side, on the joint side)
    qd: np.ndarray  # smoothed velocity
    qdd: np.ndarray  # smoothed acceleration
    tau: np.ndarray  # commanded torque at sample k
    q_ref: np.ndarray
    qd_ref: np.ndarray
    tau_ff: np.ndarray
    qd_hat: np.ndarray  # the drive's own velocity estimate (encoder difference)
    kp: np.ndarray
    kv: np.ndarray
    ki: np.ndarray
    fit: np.ndarray  # (N,) bool: sample used for fitting
    q_link: np.ndarray | None = None  # link-side encoders (NaN where absent)
    camera_t: np.ndarray | None = None  # camera times on the axis clock
    camera_xyz: np.ndarray | None = None  # (M, 3), finite rows only
    camera_q: np.ndarray | None = None  # encoder q interpolated to camera times
    camera_tau: np.ndarray | None = None
    camera_qdd: np.ndarray | None = None
    camera_fit: np.ndarray | None = None
    camera_clock_offset: float = 0.0
    camera_clock_score: float = float("nan")
    tool_offset: np.ndarray | None = None


def smooth_derivatives(q, period, window=15, order=3):
    """Velocity and acceleration from sampled positions (Savitzky-Golay, per column)."""
    from scipy.signal import savgol_filter

    window = min(window, (len(q) // 2) * 2 - 1)
    if window < order + 2:
        raise ValueError(f"run too short to differentiate ({len(q)} samples)")
    qd = savgol_filter(q, window, order, deriv=1, delta=period, axis=0, mode="interp")
    qdd = savgol_filter(q, window, order, deriv=2, delta=period, axis=0, mode="interp")
    return qd, qdd


def signals_from_run(run, belief, *, holdout_fraction=0.4, estimate_clock=True, name=""):
    """Aligned signals of one run. `belief` (RobotParams) gives the FK for the clock."""

    n = run.num_joints
    t = run.t
    period = run.meta.period
    q = run.matrix("q")
    if q is None or run.matrix("tau") is None:
        raise ValueError(f"run {name or '?'}: no encoder (q_*) or torque (tau_*) columns")
    qd, qdd = smooth_derivatives(q, period)
    qd_hat = run.matrix("qd_hat")
    if qd_hat is None:  # the drive's estimate, recomputed when the run lacks it
        qd_hat = np.vstack([np.zeros((1, n)), np.diff(q, axis=0) / period])
    gains = {}
    for g in ("kp", "kv", "ki"):
        values = run.gain(g)
        if values is None:
            raise ValueError(f"run {name or '?'}: no {g} gains in run.yaml or axis.csv")
        gains[g] = values
    fit = np.zeros(len(t), bool)
    fit[: int(round((1.0 - holdout_fraction) * len(t)))] = True
    signals = RunSignals(
        name=name, period=period, t=t, q=q, qd=qd, qdd=qdd, tau=run.matrix("tau"),
        q_ref=run.matrix("q_ref"), qd_ref=run.matrix("qd_ref"), tau_ff=run.matrix("tau_ff"),
        qd_hat=qd_hat, fit=fit, q_link=run.matrix("q_link"),
        tool_offset=np.asarray(run.meta.tool_offset, float), **gains)
    xyz = run.camera_xyz
    if xyz is not None:
        seen = np.all(np.isfinite(xyz), axis=1)
        cam_t, xyz = run.camera["t"][seen], xyz[seen]
        if estimate_clock and len(cam_t) > 50:
            offset, score = estimate_clock_offset(t, q, cam_t, xyz, belief, period)
            signals.camera_clock_offset, signals.camera_clock_score = offset, score
            cam_t = cam_t - offset
        inside = (cam_t >= t[0]) & (cam_t <= t[-1])
        cam_t, xyz = cam_t[inside], xyz[inside]
        signals.camera_t = cam_t
        signals.camera_xyz = xyz
        signals.camera_q = _interp_columns(t, q, cam_t)
        signals.camera_tau = _interp_columns(t, signals.tau, cam_t)
        signals.camera_qdd = _interp_columns(t, qdd, cam_t)
        signals.camera_fit = cam_t < t[fit][-1] if fit.any() else np.zeros(len(cam_t), bool)
    return signals


def estimate_clock_offset(t, q, cam_t, xyz, belief, period):
    """Camera clock offset (t_true = t_camera - offset) and the correlation score.

    A cross-correlation of velocities (runs/validation.py) finds the coarse offset. Only
    a shift of more than half a sample is applied here: the fine part is confounded with
    kinematic errors (a joint offset also leaves a velocity-correlated residual), so the
    camera channel fits it jointly with the effects (diagnosis/channels.py).
    """
    from cornerlab.kinematics.forward import forward_points
    from cornerlab.runs.validation import estimate_camera_clock_offset

    tool = np.array([forward_points(belief, x)["tool"] for x in q])
    try:
        offset, score = estimate_camera_clock_offset(t, tool, cam_t, xyz)
    except ValueError:
        return 0.0, float("nan")  # too little motion to correlate
    if not np.isfinite(score) or score < 0.9:
        return 0.0, float(score)
    if abs(offset) < 0.5 * period:
        return 0.0, float(score)
    return float(offset), float(score)


def _interp_columns(t, values, t_new):
    return np.column_stack([np.interp(t_new, t, values[:, i]) for i in range(values.shape[1])])

"""From a measured run to the aligned signals the diagnosis works with.

Encoder positions are differentiated with a Savitzky-Golay filter (a local cubic fit:
quantization noise would explode in plain differences); the camera is put on the axis
computer's clock (its clock offset estimated against the encoders' forward kinematics)
and the encoder signals are interpolated to the camera's sample times; link encoders
(q_link) are put on the motor encoders' clock the same way. Every sample
carries a fit and a select flag (split_rows): samples with neither are scored only.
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
    qdd: np.ndarray  # smoothed acceleration (its shape and sign: gear torques, views)
    tau: np.ndarray  # commanded torque at sample k
    q_ref: np.ndarray
    qd_ref: np.ndarray
    tau_ff: np.ndarray
    qd_hat: np.ndarray  # the drive's own velocity estimate (encoder difference)
    kp: np.ndarray
    kv: np.ndarray
    ki: np.ndarray
    fit: np.ndarray  # (N,) bool: sample used for fitting
    # (N,) bool: samples that decide which candidates are accepted (disjoint from fit);
    # neither fit nor select: never touched before the reported gain.
    select: np.ndarray | None = None
    q_link: np.ndarray | None = None  # link-side encoders (NaN where absent)
    camera_t: np.ndarray | None = None  # camera times on the axis clock
    camera_xyz: np.ndarray | None = None  # (M, 3), finite rows only
    camera_q: np.ndarray | None = None  # encoder q interpolated to camera times
    camera_tau: np.ndarray | None = None
    camera_qdd: np.ndarray | None = None
    camera_fit: np.ndarray | None = None
    camera_select: np.ndarray | None = None
    camera_clock_offset: float = 0.0
    camera_clock_score: float = float("nan")
    # The acceleration the belief's inverse dynamics is evaluated on (DYNAMICS_FILTER);
    # None: qdd.
    qdd_dynamics: np.ndarray | None = None
    # The camera stamps on the axis clock (RunMeta.camera_clock "shared"): no offset is
    # estimated, and a lead of the tool over the encoders is theirs to explain.
    camera_clock_shared: bool = False
    tool_offset: np.ndarray | None = None
    # The logged feedforward starts at 0 and the drive holds the resting torque on top
    # (diagnosis/drive_settings.py).
    feedforward_relative_to_start: bool = False
    # Link encoders' clock relative to the motor encoders' (t_true = t_link - offset),
    # estimated and removed from q_link (estimate_link_clock_offset).
    link_clock_offset: float = 0.0


# The derivative filters. The default, a cubic over 15 samples (60 ms), is quiet: the
# gear torque's sign and the camera's gap and elasticity signatures read its shape. It
# rounds off a corner's or a reversal's acceleration, though: on it the belief's inertia
# torque on joint 1 (no gravity to dilute it) came out 0.7 % low on constant-velocity
# runs and 3 % low on squares, so torque constants were named 3-6 sigma low (seeds 22-24:
# 9 of 20 outside 2 sigma). The inverse dynamics compared with the torque log takes a
# quintic over 25 samples (100 ms): the same noise, and a 0.2 s pulse's acceleration
# kept to 1.4 % (the cubic: 5.8 %). Everywhere (commit b9f3959, seeds 25-27) the
# quintic also made the camera name a gap at constant velocity an elasticity (14 of 20
# gaps named, 20 of 21 before): it is the dynamics' alone. (window, order):
DYNAMICS_FILTER = (25, 5)


def dynamics_acceleration(q, period):
    """The acceleration for the inverse dynamics (DYNAMICS_FILTER)."""
    window, order = DYNAMICS_FILTER
    return smooth_derivatives(q, period, window=window, order=order)[1]


def smooth_derivatives(q, period, window=15, order=3):
    """Velocity and acceleration from sampled positions (Savitzky-Golay, per column)."""
    from scipy.signal import savgol_filter

    window = min(window, (len(q) // 2) * 2 - 1)
    if window < order + 2:
        raise ValueError(f"run too short to differentiate ({len(q)} samples)")
    qd = savgol_filter(q, window, order, deriv=1, delta=period, axis=0, mode="interp")
    qdd = savgol_filter(q, window, order, deriv=2, delta=period, axis=0, mode="interp")
    return qd, qdd


# Interleaved blocks for the three-way split: long against the derivative filters'
# windows (15 and 25 samples) and the residuals' correlation, short against a run's phases (a
# constant-velocity run goes out in its first half and back in its second).
SPLIT_BLOCK_SECONDS = 0.25
GOLDEN = (5 ** 0.5 - 1) / 2


def split_rows(n_rows, holdout_fraction, select_fraction=0.0, block_rows=None):
    """(fit, select) row masks of a run; rows in neither are scored (never touched).

    select_fraction 0: the first 1 - holdout_fraction of the run fits, the rest is held
    out (select is None: a caller that only scores, or selects on the held-out part).
    select_fraction > 0: the run is cut into blocks of `block_rows` and each block goes,
    by a golden-ratio sequence, to fit / select / score in the proportions
    (1 - h)(1 - s) : (1 - h) s : h, so every phase of the run is in all three sets."""
    fit = np.zeros(n_rows, bool)
    if select_fraction <= 0:
        fit[: int(round((1.0 - holdout_fraction) * n_rows))] = True
        return fit, None
    select = np.zeros(n_rows, bool)
    block_rows = max(int(block_rows or 1), 1)
    f_fit = (1.0 - holdout_fraction) * (1.0 - select_fraction)
    f_select = (1.0 - holdout_fraction) * select_fraction
    for b, start in enumerate(range(0, n_rows, block_rows)):
        u = (b * GOLDEN) % 1.0
        rows = slice(start, start + block_rows)
        if u < f_fit:
            fit[rows] = True
        elif u < f_fit + f_select:
            select[rows] = True
    return fit, select


def signals_from_run(run, belief, *, holdout_fraction=0.4, select_fraction=0.0,
                     estimate_clock=True, name=""):
    """Aligned signals of one run. `belief` (RobotParams) gives the FK for the clock;
    fit / select / scored rows by split_rows."""
    from cornerlab.diagnosis.drive_settings import drive_settings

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
    fit, select = split_rows(len(t), holdout_fraction, select_fraction,
                             block_rows=round(SPLIT_BLOCK_SECONDS / period))
    signals = RunSignals(
        name=name, period=period, t=t, q=q, qd=qd, qdd=qdd,
        qdd_dynamics=dynamics_acceleration(q, period), tau=run.matrix("tau"),
        q_ref=run.matrix("q_ref"), qd_ref=run.matrix("qd_ref"), tau_ff=run.matrix("tau_ff"),
        qd_hat=qd_hat, fit=fit, select=select, q_link=run.matrix("q_link"),
        tool_offset=np.asarray(run.meta.tool_offset, float),
        feedforward_relative_to_start=drive_settings(run).feedforward_relative_to_start,
        **gains)
    if signals.q_link is not None and estimate_clock:
        offset = estimate_link_clock_offset(t, q, qd, qdd, signals.tau, signals.q_link)
        if offset is not None:
            signals.link_clock_offset = offset
            signals.q_link = shift_columns(t, signals.q_link, offset)
    xyz = run.camera_xyz
    if xyz is not None:
        seen = np.all(np.isfinite(xyz), axis=1)
        cam_t, xyz = run.camera["t"][seen], xyz[seen]
        if run.meta.camera_clock == "shared":
            signals.camera_clock_shared = True
            cam_t = cam_t - run.meta.camera_latency  # when the camera saw the tool
        elif estimate_clock and len(cam_t) > 50:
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
        signals.camera_fit = _rows_at(t, fit, cam_t)
        if select is not None:
            signals.camera_select = _rows_at(t, select, cam_t)
    return signals


def estimate_clock_offset(t, q, cam_t, xyz, belief, period):
    """Camera clock offset (t_true = t_camera - offset) and the correlation score.

    A cross-correlation of velocities (runs/validation.py) finds the coarse offset. Only
    a shift of more than half a sample is applied here: the fine part is confounded with
    kinematic errors (a joint offset also leaves a velocity-correlated residual), so the
    camera channel fits it jointly with the effects (diagnosis/channels.py).
    """
    from cornerlab.kinematics.forward import tool_points_batch
    from cornerlab.runs.validation import estimate_camera_clock_offset

    tool = tool_points_batch(belief, q)
    try:
        offset, score = estimate_camera_clock_offset(t, tool, cam_t, xyz)
    except ValueError:
        return 0.0, float("nan")  # too little motion to correlate
    if not np.isfinite(score) or score < 0.9:
        return 0.0, float(score)
    if abs(offset) < 0.5 * period:
        return 0.0, float(score)
    return float(offset), float(score)


def estimate_link_clock_offset(t, q, qd, qdd, tau, q_link, max_offset=0.02):
    """The link encoders' clock offset d (s) against the motor encoders', shared by all
    joints with link encoders: q_link(t) = link(t - d), so q_link - q ~ c_j - d qd_j +
    (gear deflection ~ tau_j - J_m qdd_j). Least squares over every such joint with a
    constant, a torque and an acceleration column per joint (an offset and an elastic
    gear are not clock errors).

    The KUKA KR300's secondary encoders read 2.7-3.5 ms behind its motor encoders on
    axes 1-3 in both recorded runs (link - motor = -2.8e-3 s x velocity, the gear's
    deflection is ten times smaller). Returns None without finite link columns or
    motion, or when |d| exceeds max_offset (then it is not a clock offset).
    """
    cols = [j for j in range(q_link.shape[1]) if np.all(np.isfinite(q_link[:, j]))]
    if not cols or max(np.ptp(q[:, j]) for j in cols) < 1e-3:
        return None
    m, N = len(cols), len(t)
    blocks, rhs = [], []
    for c, j in enumerate(cols):
        X = np.zeros((N, 3 * m + 1))
        X[:, c] = 1.0
        X[:, m + c] = tau[:, j]
        X[:, 2 * m + c] = qdd[:, j]
        X[:, -1] = -qd[:, j]
        blocks.append(X)
        rhs.append(q_link[:, j] - q[:, j])
    A, b = np.vstack(blocks), np.concatenate(rhs)
    scale = np.maximum(np.abs(A).max(axis=0), 1e-300)
    p, *_ = np.linalg.lstsq(A / scale, b, rcond=None)
    d = float(p[-1] / scale[-1])
    return d if abs(d) <= max_offset else None


def shift_columns(t, values, offset):
    """values(t + offset) per column (linear, ends held): a signal stamped `offset` late
    put back on the clock of t."""
    out = values.copy()
    for j in range(values.shape[1]):
        if np.all(np.isfinite(values[:, j])):
            out[:, j] = np.interp(t + offset, t, values[:, j])
    return out


def _interp_columns(t, values, t_new):
    return np.column_stack([np.interp(t_new, t, values[:, i]) for i in range(values.shape[1])])


def _rows_at(t, mask, t_new):
    """A row mask of the log carried to other sample times (the nearest log sample's)."""
    idx = np.clip(np.searchsorted(t, t_new), 0, len(t) - 1)
    return mask[idx]

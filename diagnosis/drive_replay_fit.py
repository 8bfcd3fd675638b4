"""The hidden integral gains refined by the replay, within the drive's tolerance.

The controller channel (drive_estimation.py) reads the hidden gains off the torque log,
where the integrator's share is small beside the torque noise on a run that tracks well
(1-sigma ~10 % on axis 2 of a 3 s sine). The encoders see the same gains through the
closed loop far above their resolution, so the gains are refined on the encoder
residual of the replay: scipy's bounded least squares over replays, on the fitting rows
only, with the Jacobian taken once at the start from one replay with every gain stepped
(the chord method, each gain's column its own joint's encoders), then one replay per
iteration, each gain held within the tolerance band around its default (DRIVE_TOLERANCE)
and within 2 sigma of the torque log's estimate. A gain beyond the band stays a cause
for the catalog (`hidden_integrator`, which the encoder channel also fits through the
closed loop).
"""

import numpy as np

# Iterations the refinement may spend, one replay each (the chord Jacobian costs one
# replay, at the start).
MAX_ITERATIONS = 8
# Forward-difference step of the chord Jacobian, in units of the gain's default.
DIFF_STEP = 0.02
# A refined gain within this share of its interval's width from a bound is "at the bound".
BOUND_SHARE = 0.02


def active_joints(signals, hidden_ki, min_samples):
    """Joints whose hidden gain is the effective one (logged Ki below it) on at least
    `min_samples` samples of the runs."""
    hidden = np.asarray(hidden_ki, float)
    counts = sum(np.sum(np.asarray(s.ki, float) <= hidden, axis=0) for s in signals)
    return [j for j in range(len(hidden)) if counts[j] >= min_samples and hidden[j] > 0]


def own_joint_chord_jacobian(fun, z0, f0, lo, hi, step, joints, num_joints):
    """The encoder residual's Jacobian in the hidden gains from ONE replay with every gain
    stepped at once, each gain's column its own joint's encoder rows (the residual is the
    runs' (samples x num_joints) encoder arrays, raveled row by row), kept for every
    iteration (the chord method). A drive's integral torque moves its own joint: another
    joint's encoder sees it only through the mass matrix's coupling, far below its own
    response, so a joint-by-joint difference (one replay per gain) bought little for its
    cost. (`refinement.chord_jacobian` is the full-column form; the encoder channel's
    `EncoderContext.own_joint_sensitivities` is the same idea on models, not on this flat
    residual of the drive's gains.)"""
    cache = {}

    def jac(z):
        if "J" not in cache:
            h = step * np.maximum(1.0, np.abs(z0))
            h = np.where(z0 + h > hi, -h, h)  # step inward at an upper bound
            change = fun(z0 + h) - f0
            joint_of_entry = np.arange(len(f0)) % num_joints
            J = np.zeros((len(f0), len(z0)))
            for i, j in enumerate(joints):
                own = joint_of_entry == j
                J[own, i] = change[own] / h[i]
            cache["J"] = J
        return cache["J"]

    return jac


def refine_hidden_ki(runs, signals, belief, estimate, nuisance, defaults, *, replayer,
                     reference_delay_beyond_band=False, tolerance=None):
    """`nuisance` (DriveEstimate.nuisance) with its hidden gains refined by replay.

    runs: the runs as read; estimate: the torque log's DriveEstimate;
    replayer(runs, signals) -> model -> residuals (diagnose's); defaults: the drive's
    default hidden gains; reference_delay_beyond_band: the estimate's reference dead time
    is outside the drive's tolerance (a `delay` to come). Returns (nuisance, note),
    unchanged with a note when nothing is refined (no joint's hidden gain acts, the
    torque log fixes them, or the belief states its own hidden gains)."""
    from scipy.optimize import least_squares

    from cornerlab.diagnosis.drive_estimation import DRIVE_TOLERANCE, MIN_ACTIVE_SAMPLES, with_drive

    tol = tolerance or DRIVE_TOLERANCE
    if belief.effects.hidden_ki:
        return nuisance, "not refined: the model states its hidden gains"
    if reference_delay_beyond_band:
        # The encoders carry a dead time the catalog will name: a gain fitted to them
        # now would absorb part of it.
        return nuisance, "not refined: the reference dead time is beyond the drive's band"
    joints = active_joints(signals, nuisance["hidden_ki"], MIN_ACTIVE_SAMPLES)
    if not joints:
        return nuisance, "not refined: Ki is above the hidden gain on every joint"
    defaults = np.asarray(defaults, float)
    # Within the drive's band and within 2 sigma of the torque log's estimate: the
    # encoders sharpen what the torque log says, they do not overrule it (their residual
    # also carries whatever the catalog is about to name).
    est = np.asarray(estimate.hidden_ki, float)[joints]
    sigma = np.asarray(estimate.hidden_ki_sigma, float)[joints]
    lo = np.maximum(defaults[joints] * (1 - tol.hidden_ki_relative), est - 2 * sigma)
    hi = np.minimum(defaults[joints] * (1 + tol.hidden_ki_relative), est + 2 * sigma)
    x0 = np.clip(np.asarray(nuisance["hidden_ki"], float)[joints],
                 np.minimum(lo, hi), np.maximum(lo, hi))
    free = hi - lo > 1e-6 * np.maximum(defaults[joints], 1e-9)
    if not np.any(free):
        return nuisance, "not refined: the torque log fixes the hidden gains"
    joints = [j for j, f in zip(joints, free, strict=True) if f]
    lo, hi, x0 = lo[free], hi[free], x0[free]

    def drive_with(x):
        hidden = list(nuisance["hidden_ki"])
        for j, v in zip(joints, x, strict=True):
            hidden[j] = float(v)
        return {**nuisance, "hidden_ki": hidden}

    def encoder_residual(x):
        trial = [with_drive(r, drive_with(x)) for r in runs]
        res = replayer(trial, signals)(belief)
        # Fitting rows only: selection and scoring never see this fit.
        return np.concatenate([r.encoder[~r.holdout].ravel() for r in res])

    from cornerlab.diagnosis.diagnose import ReplayStopped

    # In units of the defaults: the chord's step and the solver's trust region alike.
    scale = defaults[joints]
    lo_z, hi_z = lo / scale, hi / scale
    # least_squares wants a strictly feasible start.
    eps = 1e-9 * (hi_z - lo_z)
    z0 = np.clip(x0 / scale, lo_z + eps, hi_z - eps)

    start = {}

    def scaled_residual(z):
        # The start's residual is the chord's f0 and the solver's first evaluation.
        if start and np.array_equal(z, start["z"]):
            return start["f"]
        return encoder_residual(z * scale)

    try:
        start.update(z=z0.copy(), f=scaled_residual(z0))
        f0 = start["f"]
        jacobian = own_joint_chord_jacobian(scaled_residual, z0, f0, lo_z, hi_z, DIFF_STEP,
                                            joints, belief.num_joints)
        fit = least_squares(scaled_residual, z0, jac=jacobian, bounds=(lo_z, hi_z),
                            max_nfev=MAX_ITERATIONS)
    except ReplayStopped as err:
        return nuisance, f"not refined: a trial replay stopped ({err})"
    # A gain the encoders push onto its bound is not the drive's: the residual carries
    # something the band cannot hold (a friction change, a cause to come). That joint
    # keeps the torque log's estimate and the catalog sees the rest.
    fitted = fit.x * scale
    at_bound = np.minimum(fitted - lo, hi - fitted) <= BOUND_SHARE * (hi - lo)
    x = np.where(at_bound, np.clip(est[free], lo, hi), fitted)  # free joints: lo < hi
    refined = drive_with(x)
    kept = [j + 1 for j, b in zip(joints, at_bound, strict=True) if b]
    replays = 1 + fit.nfev  # the Jacobian's one replay; the start counted once
    note = (f"hidden gains of joints {[j + 1 for j in joints]} refined by "
            f"{replays} replays on the encoders' fitting rows")
    if kept:
        note += f"; joints {kept} kept the torque log's estimate (the refinement ran to its bound)"
    return refined, note

"""The encoder channel: the measured motor encoders minus the replay of the model verified
so far (diagnosis/replay.py). Unlike the other channels it needs the closed loop: the
position loop is a sensor. A torque the model lacks (friction a few per cent off) moves
the encoders by what the loop lets through, about 1e-5 rad for 0.1 N m, far above their
quantization, while the torque log's noise (0.3-0.7 N m) hides it from the dynamics
channel; a hidden integral gain beyond the drive's band, likewise, on a run with Ki = 0.
A signature is the replay's sensitivity to a parameter (one replay for all
joints' candidates, catalog.EncoderContext), so the channel is built only on joints
whose encoder residual stands above `SIGNIFICANT_RATIO` times its noise on the fitting
rows (at most `MAX_JOINTS`, the largest).
"""

import numpy as np

from cornerlab.diagnosis.channels.whitening import candidates, make_channel, stacked_rows

# Encoder residual RMS over its noise (fitting rows) that makes a joint worth replays,
# and the most joints tried (the largest ratios).
SIGNIFICANT_RATIO = 4.0
MAX_JOINTS = 3


def _stack(signals, residuals, field):
    return np.vstack([getattr(res, field)[:len(sig.t)] for sig, res in
                      zip(signals, residuals, strict=True)])


def build_encoder_channel(signals, model, residuals, replay_all, skip_joints=(),
                          drive_hidden_ki=(), hidden_ki_estimate=((), ()), hidden_refit=(),
                          friction_secants=None):
    """(Channel, candidates) of the encoders' residual of `model` (`residuals`: its
    Residuals per run; replay_all(model) -> Residuals per run), or None when no joint
    outside `skip_joints` (1-based) stands above its noise. drive_hidden_ki: the hidden
    integral gains the runs' drive uses (the model's own, when it states them, win);
    hidden_ki_estimate: (estimate, sigma), the torque log's (NaN where not identified);
    hidden_refit: joints of skip_joints whose hidden gain the torque log's channel named,
    where only that gain is tried again (through the closed loop), if their encoders still
    stand above their noise. friction_secants: EncoderContext.friction_secants."""
    from cornerlab.diagnosis.catalog import EncoderContext
    from cornerlab.diagnosis.drive_estimation import MIN_ACTIVE_SAMPLES
    from cornerlab.diagnosis.drive_replay_fit import active_joints

    if any(len(res.t) != len(sig.t) for sig, res in zip(signals, residuals, strict=True)):
        return None  # a replay shorter than its run: nothing to compare row by row
    r = _stack(signals, residuals, "encoder")
    fit_rows = stacked_rows(signals, "fit")
    chan, scales = make_channel("encoder", r, fit_rows, stacked_rows(signals, "select"), "rad")
    ratio = np.sqrt(np.mean(r[fit_rows] ** 2, axis=0)) / scales
    joints = [int(j) + 1 for j in np.argsort(-ratio)
              if ratio[j] > SIGNIFICANT_RATIO and j + 1 not in skip_joints][:MAX_JOINTS]
    refit = tuple(int(j) for j in hidden_refit if ratio[j - 1] > SIGNIFICANT_RATIO)
    if not joints and not refit:
        return None
    measured = np.vstack([sig.q for sig in signals])
    replayed = measured - r

    def replay(changed):
        return measured - _stack(signals, replay_all(changed), "encoder")

    hidden = list(model.effects.hidden_ki or drive_hidden_ki)
    active = tuple(j + 1 for j in active_joints(signals, hidden, MIN_ACTIVE_SAMPLES)) \
        if hidden else ()
    ctx = EncoderContext(belief=model, joints=joints, replayed=replayed, replay=replay,
                         hidden_ki=hidden, hidden_active=active,
                         hidden_ki_estimate=list(hidden_ki_estimate[0]),
                         hidden_ki_sigma=list(hidden_ki_estimate[1]), hidden_refit=refit,
                         friction_secants=dict(friction_secants or {}))
    return chan, candidates("encoder", ctx, scales)

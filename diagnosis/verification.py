"""Causes verified by replay: the extended model must beat the nominal one in simulation.

The linear signatures (diagnosis/channels/) are fitted around the belief; whether the
named causes really make a better model is decided by replaying the runs through the
extended model (diagnosis/replay.py), on the selection rows (never used for fitting):

  * each cause is left out in turn: its contribution in a channel is
    1 - RMS(all causes) / RMS(all but this one); it must be at least
    `min_contribution` in a channel it shows in (catalog `verified_in`), on its own
    joint's columns for a joint's cause (reported per channel over all joints);
  * no channel may get worse beyond its noise: RMS(with) > RMS(without) (1 + tol) +
    0.1 noise, and above the channel's numerical floor;

causes that fail the first test are dropped together, else the worst offender of the
second, and the rest replayed again until every cause passes.
"""

import dataclasses as dc

import numpy as np

# A channel "worse beyond its noise": relative tolerance and share of its noise level.
WORSE_RELATIVE = 0.02
WORSE_NOISE_SHARE = 0.1


@dc.dataclass
class VerificationConfig:
    min_contribution: float = 0.02
    # A cause found in the replayed encoders (the encoder channel, fitted to what the
    # verified model left) must be what is left: explain at least half of its joint's
    # encoder residual. A partial projection of something else onto its sensitivity
    # (an imperfect fit of another cause) explains less. Set after the 2026-12-21 sweep
    # of seed 0 showed both kinds; the seed-4 sweep (docs/results/
    # detection_sweep_seed4.json) is the check on new cases.
    min_closed_loop_contribution: float = 0.5


def rows_of(sig, res, which):
    """(log rows, camera rows) masks of a run's residuals: fit, select, score or all."""
    k = len(res.t)
    fit = sig.fit[:k]
    select = sig.select[:k] if sig.select is not None else ~fit
    rows = {"fit": fit, "select": select, "score": ~(fit | select),
            "all": np.ones(k, bool)}[which]
    cam = None
    if res.camera is not None:
        cfit = sig.camera_fit
        csel = sig.camera_select if sig.camera_select is not None else ~cfit
        cam = {"fit": cfit, "select": csel, "score": ~(cfit | csel),
               "all": np.ones(len(cfit), bool)}[which]
    return rows, cam


def channel_sums(res, rows, cam_rows, joint=None):
    """Per channel (sum of squares, count) on the rows: pooled over runs by adding.
    joint (1-based): the joint channels (encoder, torque, link) of that joint only."""
    out = {}
    pick = slice(None) if joint is None else slice(joint - 1, joint)

    def add(name, x):
        x = x[np.isfinite(x)]
        if x.size:
            out[name] = (float(np.sum(x ** 2)), int(x.size))

    add("encoder", res.encoder[rows][:, pick].ravel())
    add("torque", res.torque[rows][:, pick].ravel())
    if res.camera is not None and cam_rows is not None and cam_rows.any():
        add("camera", np.sqrt(np.sum(res.camera[cam_rows] ** 2, axis=1)))
    if res.link is not None:
        cols = np.isfinite(res.link).any(axis=0)
        if joint is not None:
            cols = cols & (np.arange(len(cols)) == joint - 1)
        add("link", res.link[rows][:, cols].ravel())
    return out


def pooled_rms(res_list, signals, which, joint=None):
    """RMS per channel over the chosen rows of every run (encoder, torque, link: over
    joints and samples, or of one joint; camera: the 3-D distance)."""
    total = {}
    for res, sig in zip(res_list, signals, strict=True):
        for k, (ss, n) in channel_sums(res, *rows_of(sig, res, which), joint).items():
            a, b = total.get(k, (0.0, 0))
            total[k] = (a + ss, b + n)
    return {k: float(np.sqrt(ss / n)) for k, (ss, n) in total.items() if n}


def channel_noise(res_list):
    """Each replay channel's white-noise level (robust sigma of differences, RMS over
    joints; the camera's over its three axes in quadrature)."""
    from cornerlab.diagnosis.channels.whitening import robust_sigma

    out = {}
    for name in ("encoder", "torque", "link"):
        levels = []
        for res in res_list:
            x = getattr(res, name)
            if x is None:
                continue
            levels += [robust_sigma(x[:, j]) for j in range(x.shape[1])
                       if np.all(np.isfinite(x[:, j]))]
        if levels:
            out[name] = float(np.sqrt(np.mean(np.square(levels))))
    cams = [res.camera for res in res_list if res.camera is not None and len(res.camera) > 2]
    if cams:
        out["camera"] = float(np.sqrt(np.mean([sum(robust_sigma(c[:, i]) ** 2
                                                    for i in range(3)) for c in cams])))
    return out


def worse(channel, rms_with, rms_without, noise) -> bool:
    from cornerlab.diagnosis.unexplained import FLOOR

    return (rms_with > rms_without * (1 + WORSE_RELATIVE) + WORSE_NOISE_SHARE
            * noise.get(channel, 0.0) and rms_with > FLOOR.get(channel, 0.0))


def contributions(rms_all, rms_without):
    return {k: float(1.0 - rms_all[k] / rms_without[k]) if rms_without.get(k, 0) > 0
            else None for k in rms_all}


def extend(belief, fitted):
    model = belief.copy()
    for f in fitted:
        f.candidate.apply(model, f.params)
    return model


@dc.dataclass
class Verified:
    kept: list  # FittedEffect
    dropped: list  # (FittedEffect, reason)
    model: object  # the extended RobotParams
    residuals: list  # Residuals of the extended model, per run
    contribution: dict  # {candidate key: {channel: gain}} on the selection rows
    rms_select: dict


def verify_by_replay(runs, signals, belief, fitted, nominal_res, replay_all,
                     config: VerificationConfig | None = None, progress=None,
                     known: Verified | None = None) -> Verified:
    """replay_all(model) -> [Residuals] per run (raises when a replay stops). known: an
    earlier verification of some of these causes, whose model's replay is reused."""
    from cornerlab.diagnosis.catalog import verified_in

    config = config or VerificationConfig()
    kept, dropped = list(fitted), []
    rms_nom = pooled_rms(nominal_res, signals, "select")
    noise = channel_noise(nominal_res)
    cache = {(): nominal_res}  # replays by the set of causes (a round's model is often
    # the previous round's leave-one-out model)
    if known is not None and known.kept:
        cache[tuple(sorted(id(g) for g in known.kept))] = known.residuals

    def replay(causes):
        key = tuple(sorted(id(g) for g in causes))
        if key not in cache:
            cache[key] = replay_all(extend(belief, causes))
        return cache[key]

    while True:
        if not kept:
            return Verified([], dropped, belief.copy(), nominal_res, {}, rms_nom)
        model = extend(belief, kept)
        ext_res = replay(kept)
        rms_all = pooled_rms(ext_res, signals, "select")
        contrib, without, own = {}, {}, {}
        for f in kept:
            res_without = replay([g for g in kept if g is not f])
            without[f.candidate.key] = pooled_rms(res_without, signals, "select")
            contrib[f.candidate.key] = contributions(rms_all, without[f.candidate.key])
            # Its own joint's channels (a joint's cause is judged where it acts: the
            # wrist's large residuals must not hide axis 1's), robot-wide: all joints.
            j = f.candidate.joint
            own[f.candidate.key] = contrib[f.candidate.key] if j is None else contributions(
                pooled_rms(ext_res, signals, "select", j),
                pooled_rms(res_without, signals, "select", j))
        verdicts = []
        for f in kept:
            key = f.candidate.key
            channels = [c for c in verified_in(f.candidate.effect, f.candidate.channel)
                        if own[key].get(c) is not None]
            ch = max(channels, key=lambda c: own[key][c]) if channels else \
                verified_in(f.candidate.effect, f.candidate.channel)[0]
            gain = own[key].get(ch)
            needed = (config.min_closed_loop_contribution if f.candidate.channel == "encoder"
                      else config.min_contribution)
            if gain is None or gain < needed:
                where = f"joint {f.candidate.joint}'s " if f.candidate.joint else "the "
                verdicts.append((gain if gain is not None else -np.inf, f,
                                 f"rejected by replay: gains {_pct(gain)} in {where}{ch} channel "
                                 f"on the selection data (needs >= {needed:.0%})"))
                continue
            for c in rms_all:
                if worse(c, rms_all[c], without[key][c], noise):
                    verdicts.append((contrib[key][c], f, f"rejected by replay: makes the {c} "
                                     f"channel {-contrib[key][c]:.1%} worse on the selection "
                                     "data"))
                    break
        # The whole model against the nominal: a channel worse beyond its noise is the
        # fault of the cause whose leaving out helps that channel most.
        if not verdicts:
            for c in rms_all:
                if c in rms_nom and worse(c, rms_all[c], rms_nom[c], noise):
                    f = min(kept, key=lambda g: contrib[g.candidate.key].get(c) or 0.0)
                    verdicts.append((-np.inf, f, f"rejected by replay: the extended model is "
                                     f"{rms_all[c] / rms_nom[c] - 1:.1%} worse than the nominal "
                                     f"in the {c} channel"))
        if not verdicts:
            return Verified(kept, dropped, model, ext_res, contrib, rms_all)
        # Causes that gain too little in their own channel all go at once (each replay
        # of a long run costs seconds); of those that only make another channel worse,
        # the worst, then the rest are replayed again.
        weak = [v for v in verdicts if "gains" in v[2]]
        for _, f, reason in weak or [min(verdicts, key=lambda v: v[0])]:
            kept = [g for g in kept if g is not f]
            dropped.append((f, reason))


def _pct(x):
    return "nothing" if x is None else f"{x:.1%}"

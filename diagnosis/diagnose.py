"""`cornerlab diagnose`: what the simulation gets wrong, its cause, the extended model, the gain.

Fit, select and score use three disjoint sets of samples:

  fit     blocks of each run (diagnosis/signals.py split_rows: 0.25 s blocks dealt to the
          three sets, so every phase of a run is in each): the catalog's linear
          signatures are fitted here (bounded: only admissible models, selection.py);
  select  an inner split of the fitting data (other blocks): which candidates are
          accepted, and whether the extended model beats the nominal in the replay
          (every cause left out in turn, diagnosis/verification.py);
  score   `holdout_fraction` of each run's blocks, never touched by the two steps
          above: the reported gain (gain_kind "within_run"). With several runs the
          headline gain is leave-one-run-out (gain_kind "cross_run"): the whole
          diagnosis on the other runs, scored on the whole run left out.

1. read and validate the runs (runs/validation.py; the camera clock offset is estimated
   against the encoders' forward kinematics and reported);
2. replay them through the belief (diagnosis/replay.py): residuals per channel, plotted
   in the views that reveal causes (diagnosis/views.py);
3. per channel (diagnosis/channels/): camera and link encoders (where the robot has
   them) first, then the drive law, then the dynamics around the kinematically
   corrected belief; every catalog entry's signature (diagnosis/catalog.py) competes;
   impossible values are rejected, equally good candidates reported as alias groups;
4. verify by replay; a gear gap that rattles (a limit cycle the replay reproduces in
   amplitude, not in phase) is named from its fast band (diagnosis/rattle.py); write the
   extended model, score it;
5. what stays unexplained: every channel and joint not at its noise floor after the
   extension, with its character (diagnosis/unexplained.py).
"""

import dataclasses as dc
import json
import math
import time
from pathlib import Path

import numpy as np

from cornerlab.diagnosis.replay import rms_improvement
from cornerlab.diagnosis.selection import SelectionConfig


def affected_channel(candidate) -> str:
    """The replay channel a fitted candidate shows in (the catalog's shows_in)."""
    from cornerlab.diagnosis.catalog import shows_in

    return shows_in(candidate.effect, candidate.channel)


class ReplayStopped(RuntimeError):
    """The replay through a model stopped at a safety limit (e.g. unstable logged gains):
    no residual of that run can be trusted (the CLI exits with 3)."""


def complete_replay(replay, name):
    if not replay.complete:
        raise ReplayStopped(f"{name}: the replay through the model stopped "
                            f"({replay.stop_reason}); check the run's gains and drive settings")
    return replay


def load_belief(runs, model):
    from cornerlab.models.robot_params import load_robot

    if model:
        return load_robot(model)
    # read_run resolved robot_model against each run's folder (runs/run_format.py).
    paths = {getattr(r, "model_path", None) or r.meta.robot_model for r in runs}
    if len(paths) != 1 or not next(iter(paths)):
        raise ValueError("runs name different or no robot models; give --model FILE")
    return load_robot(next(iter(paths)))


def _uncertainty(describe, p, se):
    """1-sigma uncertainty of each reported parameter (linear propagation)."""
    base = describe(p)
    out = {}
    for i, _ in enumerate(p):
        step = np.zeros_like(p)
        step[i] = se[i] if np.isfinite(se[i]) and se[i] > 0 else 0.0
        plus = describe(p + step)
        for key, value in plus.items():
            if value is None or base.get(key) is None:
                continue
            d = float(value) - float(base[key])
            out[key] = float(np.sqrt(out.get(key, 0.0) ** 2 + d * d))
    return out


# Shares of each run's blocks: HOLDOUT is scored, SELECT of the rest selects.
HOLDOUT_FRACTION = 0.3
SELECT_FRACTION = 1.0 / 3.0


@dc.dataclass
class CoreResult:
    """The diagnosis of a set of runs, before scoring: the causes and the evidence."""

    kept: list  # FittedEffect, verified by replay
    verified: object  # verification.Verified
    aliases: list
    rejected: list  # {effect, joint, reason}
    logs: dict
    nominal_res: list
    gap_gears: dict = dc.field(default_factory=dict)  # {key: record} (diagnosis/gap_gear.py)


def fit_causes(signals, belief, axis_config, selection):
    """Bounded fits and selection, channel after channel (kinematics first). Returns
    (fitted, logs, aliases, rejected) with aliases and rejected as candidates."""
    from cornerlab.diagnosis.channels import (
        build_camera_channel,
        build_controller_channel,
        build_dynamics_channel,
        build_link_channel,
    )
    from cornerlab.diagnosis.selection import select_channel

    fitted, logs, aliases, rejected = [], {}, [], []

    def select(name, built, config=None):
        if built is None:
            return []
        out = select_channel(built[0], built[1], config or selection)
        logs[name] = [{"candidate": c, "bic_drop": float(b), "selection_gain": float(g)}
                      for c, b, g in out.log]
        fitted.extend(out.effects)
        aliases.extend(out.aliases)
        rejected.extend(out.rejected)
        return out.effects

    # A longer link also changes gravity, and an elastic gear moves the link the
    # dynamics acts on: the dynamics channel is built around the kinematic fit.
    kinematic = belief.copy()
    for f in select("camera", build_camera_channel(signals, belief, axis_config)):
        f.candidate.apply(kinematic, f.params)
    # Link encoders (where a robot has them) see each gear's offset, deflection and dead
    # zone directly: up to three effects per such joint; a gear's deflection (0.1 mrad)
    # may be far smaller than another joint's encoder offset (mrad) and still be real,
    # so no threshold relative to the first effect (BIC and selection checks remain).
    link = build_link_channel(signals, belief, axis_config)
    if link is not None:
        per_joint = len({c.joint for c in link[1]})
        link_selection = dc.replace(selection, max_effects_per_channel=max(
            selection.max_effects_per_channel, 3 * per_joint),
            retry_after_holdout_failure=True, min_relative_bic=0.0)
        for f in select("link", link, link_selection):
            f.candidate.apply(kinematic, f.params)
    select("controller", build_controller_channel(signals, belief, axis_config))
    select("dynamics", build_dynamics_channel(signals, kinematic, axis_config))
    return fitted, logs, aliases, rejected


def _replayer(runs, signals):
    from cornerlab.diagnosis.replay import replay_run, residuals

    def replay_all(model):
        return [residuals(sig, complete_replay(replay_run(run, model), sig.name))
                for run, sig in zip(runs, signals, strict=True)]

    return replay_all


def diagnose_core(runs, signals, belief, axis_config, selection, nominal_res=None,
                  verification=None, drive=None, refine=False, gap_gear=None) -> CoreResult:
    """Fit, select and verify on these runs' fit and select rows (scored by the caller).
    drive: the runs' drive estimate (diagnosis/drive_estimation.py): a named delay takes
    its fractional dead time. refine: a cause the replay rejects at its linear values is
    refined by replay and verified again (diagnosis/refinement.py). gap_gear: how a
    fitted gap's gear is chosen (diagnosis/gap_gear.GapGearConfig)."""
    from cornerlab.diagnosis.drive_estimation import fractional_delay
    from cornerlab.diagnosis.gap_gear import choose_gap_gears, replay_time_step

    replay_all = _replayer(runs, signals)
    if nominal_res is None:
        nominal_res = replay_all(belief)
    excluded, dropped_before, gap_gears = set(), [], {}
    for _round in range(1 + SELECTION_ROUNDS_AFTER_REJECTION):
        round_selection = dc.replace(selection, exclude=frozenset(excluded))
        fitted, logs, aliases, rejected = fit_causes(signals, belief, axis_config,
                                                     round_selection)
        fitted = fractional_delay(fitted, drive, axis_config)
        # A gap's gear stiffness (a nuisance) chosen on the fitting rows' fast band.
        fitted, round_gears = choose_gap_gears(signals, belief, fitted, replay_all,
                                               replay_time_step(runs[0]),
                                               axis_config.computation_delay_samples,
                                               gap_gear)
        gap_gears.update(round_gears)
        rejected = [{"effect": r["candidate"].effect, "joint": r["candidate"].joint,
                     "channel": r["candidate"].channel, "reason": r["reason"]}
                    for r in rejected]
        verified = _verify(runs, signals, belief, fitted, nominal_res, replay_all,
                           verification)
        if refine and verified.dropped:
            from cornerlab.diagnosis.refinement import rescue_rejected

            verified = rescue_rejected(runs, signals, belief, verified, nominal_res,
                                       replay_all, verification)
        verified = _encoder_stage(runs, signals, belief, verified, nominal_res, replay_all,
                                  verification, round_selection, logs, aliases, rejected,
                                  axis_config.hidden_ki, _identified_hidden_ki(drive))
        dropped_before += verified.dropped
        # A cause the replay rejected may have taken the place of the right one in its
        # channel (an alias that fits the linear signature but not the simulation):
        # select again without it and its alias group.
        new = {(f.candidate.channel, f.candidate.key) for f, _ in verified.dropped} - excluded
        if not new:
            break
        for a in aliases:
            if (a["preferred"].channel, a["preferred"].key) in new:
                new |= {(m.channel, m.key) for m in a["members"]}
        excluded |= new
    kept_keys = {f.candidate.key for f in verified.kept}
    for f, reason in dropped_before:
        if f.candidate.key not in kept_keys:
            rejected.append({"effect": f.candidate.effect, "joint": f.candidate.joint,
                             "channel": f.candidate.channel, "reason": reason})
    return CoreResult(verified.kept, verified, aliases, rejected, logs, nominal_res,
                      {f.candidate.key: gap_gears[f.candidate.key] for f in verified.kept
                       if f.candidate.key in gap_gears})


def _encoder_stage(runs, signals, belief, verified, nominal_res, replay_all, verification,
                   selection, logs, aliases, rejected, drive_hidden_ki=(),
                   hidden_ki_estimate=((), ())):
    """What the verified model still leaves in the encoders, fitted through the closed
    loop (diagnosis/channels/encoder.py), and then every cause verified again with it.
    Only joints the other channels left without a cause: on a joint with one, what its
    encoders keep is mostly that cause's imperfect linear fit, which a closed-loop
    signature would partly absorb. A robot-wide cause in the torques (a payload, a dead
    time) moves every joint's encoders, so with one named no joint is tried. The one
    exception: a joint whose only cause is a hidden gain the torque log named, which the
    encoders fit again (that gain only)."""
    from cornerlab.diagnosis.channels.encoder import build_encoder_channel
    from cornerlab.diagnosis.selection import select_channel

    if any(f.candidate.joint is None and f.candidate.channel in ("dynamics", "controller")
           for f in verified.kept):
        return verified
    named = {f.candidate.joint for f in verified.kept if f.candidate.joint is not None}
    # A hidden gain the torque log named is fitted again through the closed loop, where it
    # shows far above the encoders' resolution (on the torque log it is ~10 % of the noise:
    # seed 2's sweep had two 10-20 % off at 2.5-2.8 sigma); the encoders' fit replaces it.
    from_torque_log = {f.candidate.joint: f for f in verified.kept
                       if f.candidate.effect == "hidden_integrator"
                       and f.candidate.channel == "controller" and f.candidate.joint is not None
                       and sum(g.candidate.joint == f.candidate.joint for g in verified.kept) == 1}
    hidden = list(verified.model.effects.hidden_ki or drive_hidden_ki)
    estimate, secants = hidden_ki_estimate, {}
    for _ in range(SECANT_PASSES):
        built = build_encoder_channel(signals, verified.model, verified.residuals, replay_all,
                                      skip_joints=named, drive_hidden_ki=drive_hidden_ki,
                                      hidden_ki_estimate=estimate,
                                      hidden_refit=tuple(sorted(from_torque_log)),
                                      friction_secants=secants)
        if built is None:
            return verified
        out = select_channel(built[0], built[1], selection)
        estimate, moved = _hidden_secant_point(out.effects, estimate, hidden,
                                               refit=tuple(from_torque_log))
        secants, moved_friction = _friction_secant_points(out.effects, secants)
        if not (moved or moved_friction):
            break
    logs["encoder"] = [{"candidate": c, "bic_drop": float(b), "selection_gain": float(g)}
                       for c, b, g in out.log]
    aliases.extend(out.aliases)
    rejected.extend({"effect": r["candidate"].effect, "joint": r["candidate"].joint,
                     "channel": r["candidate"].channel, "reason": r["reason"]}
                    for r in out.rejected)
    if not out.effects:
        return verified
    refits = {id(f) for f in out.effects if f.candidate.effect == "hidden_integrator"
              and f.candidate.joint in from_torque_log}
    replaced = {id(from_torque_log[f.candidate.joint]) for f in out.effects if id(f) in refits}
    earlier = [f for f in verified.kept if id(f) not in replaced]
    # The verified model's replay is the new causes' leave-one-out (not replayed again),
    # except a refitted gain's: that is the model without the gain the torque log named.
    again = _verify(runs, signals, belief, earlier + out.effects, nominal_res,
                    replay_all, verification, known=verified)
    added = {id(f) for f in out.effects}
    # A closed-loop cause the replay rejects is reported, and the earlier causes stand:
    # it does not send the channels to select again without its key.
    for f, reason in again.dropped:
        if id(f) in added:
            rejected.append({"effect": f.candidate.effect, "joint": f.candidate.joint,
                             "channel": f.candidate.channel, "reason": reason})
    if not any(id(f) in added for f in again.kept) and all(
            id(f) in added for f, _ in again.dropped):
        return verified
    if any(id(f) in refits for f, _ in again.dropped):
        return verified  # the encoders' refit did not hold up: the torque log's gain stands
    again.dropped = verified.dropped + [(f, r) for f, r in again.dropped if id(f) not in added]
    return again


# Passes of the encoder channel: a hidden gain it names is fitted on the secant from the
# replay's gain to the torque log's estimate; when the fit lands off that point the secant
# is taken again to the fitted gain (the encoders respond less than linearly: on a sine a
# gain of 3.65 fitted on the secant to the log's 3.40 came out 3.61, 2.6 sigma low; on the
# secant to 3.65 it came out 3.6515). The same for a friction level with pre-sliding.
SECANT_PASSES = 3


def _friction_secant_points(effects, secants):
    """(secants, moved): the friction entry's two-parameter fits of this pass that landed
    more than one sigma (in either parameter) from their secant point become the next
    pass's points (catalog._presliding_signatures)."""
    from cornerlab.diagnosis.catalog import (
        FRICTION_SCALE_STEP,
        PRESLIDING_NAMES,
        PRESLIDING_STEP,
    )

    secants, moved = dict(secants), False
    for f in effects:
        if f.candidate.effect != "friction" or tuple(f.candidate.param_names) != \
                PRESLIDING_NAMES:
            continue
        j = f.candidate.joint
        point = np.array(secants.get(j, (FRICTION_SCALE_STEP, PRESLIDING_STEP)))
        fitted = np.asarray(f.params, float)
        # A secant needs a step: a level change of a few per cent or a displacement of a
        # few microradians is taken to that size.
        fitted = np.where(np.abs(fitted) < [0.02, 5e-6], np.copysign([0.02, 5e-6], fitted),
                          fitted)
        if np.any(np.abs(fitted - point) > np.asarray(f.stderr, float)):
            secants[j] = (float(fitted[0]), float(fitted[1]))
            moved = True
    return secants, moved


def _hidden_secant_point(effects, estimate, hidden, refit=()):
    """(estimate, moved): `estimate` with each hidden gain the encoder channel fitted more
    than one of its sigma away from its secant's point replaced by the fit (its sigma the
    fit's), and whether any secant (catalog.secant_step from the replay's gains `hidden`;
    catalog.refit_step on the `refit` joints, 1-based) changes with it."""
    from cornerlab.diagnosis.catalog import refit_step, secant_step

    n = len(hidden)
    values = list(estimate[0]) or [np.nan] * n
    sigmas = list(estimate[1]) or [np.nan] * n
    moved = False
    for f in effects:
        if f.candidate.effect != "hidden_integrator" or f.candidate.joint is None:
            continue
        j = f.candidate.joint - 1
        fitted = float(f.candidate.describe(f.params)["hidden_ki"])
        sigma = float(f.stderr[0])
        point = values[j]
        if not np.isfinite(point) or abs(fitted - point) > sigma:
            values[j], sigmas[j] = fitted, sigma
            step = refit_step if j + 1 in refit else secant_step
            moved = moved or step(hidden[j], fitted) != step(hidden[j], point)
    return (values, sigmas), moved


def _identified_hidden_ki(drive):
    """(estimate, sigma) of the torque log's hidden gains, NaN where it could not
    identify them (no drive estimate: empty)."""
    if drive is None:
        return (), ()
    pairs = [(float(h), float(s)) if ok else (np.nan, np.nan) for h, s, ok in zip(
        drive.hidden_ki, drive.hidden_ki_sigma, drive.hidden_ki_identified, strict=True)]
    return [p[0] for p in pairs], [p[1] for p in pairs]


# Selections run again after the replay rejects a cause (each without the rejected).
SELECTION_ROUNDS_AFTER_REJECTION = 2


def _verify(runs, signals, belief, fitted, nominal_res, replay_all, verification,
            known=None):
    from cornerlab.diagnosis.verification import Verified, verify_by_replay

    try:
        return verify_by_replay(runs, signals, belief, fitted, nominal_res, replay_all,
                                verification, known=known)
    except ReplayStopped as err:
        # The extended model cannot even be simulated on these runs: nothing is named.
        return Verified([], [(f, f"rejected by replay: the extended model's replay "
                              f"stopped ({err})") for f in fitted], belief.copy(),
                        nominal_res, {}, {})


def diagnose(run_dirs, out_dir=None, *, model=None, holdout_fraction=None, progress=True,
             selection: SelectionConfig | None = None, plots=True, refine=False,
             gap_gear=None):
    """The whole diagnosis. Returns the report dict (and writes it when out_dir is given).

    holdout_fraction: the scored part of each run (default 0.3 with one run; with several
    runs the left-out runs score and every run is fitted and selected on whole).
    refine: the named causes' parameters refined together by replay
    (diagnosis/refinement.py); the linear values stay in parameters_linear.
    gap_gear: diagnosis/gap_gear.GapGearConfig (default: its defaults)."""
    from cornerlab.diagnosis.catalog import entry, shows_in
    from cornerlab.diagnosis.drive_estimation import (
        drive_report,
        estimate_for_diagnosis,
        with_drive,
    )
    from cornerlab.diagnosis.drive_replay_fit import refine_hidden_ki
    from cornerlab.diagnosis.drive_settings import drive_settings
    from cornerlab.diagnosis.signals import SPLIT_BLOCK_SECONDS, signals_from_run
    from cornerlab.diagnosis.unexplained import find_unexplained, public
    from cornerlab.diagnosis.verification import pooled_rms
    from cornerlab.models.effects import RobotEffects
    from cornerlab.runs.run_format import read_run

    wall0 = time.perf_counter()
    selection = selection or SelectionConfig()
    runs = [read_run(Path(d)) for d in run_dirs]
    belief = load_belief(runs, model)
    if not hasattr(belief, "effects") or belief.effects is None:
        belief.effects = RobotEffects()
    # The drive's delays, integral and position-loop encoders, in log samples: the
    # channels recompute its law from the logs (IRB 1600 defaults for cornerlab's runs).
    axis_config = drive_settings(runs[0], where=str(run_dirs[0])).log_axis_config()
    cross_run = len(runs) > 1
    if holdout_fraction is None:
        holdout_fraction = 0.0 if cross_run else HOLDOUT_FRACTION
    steps = _steps(progress, 3 + (len(runs) if cross_run else 0))
    signals = [signals_from_run(r, belief, holdout_fraction=holdout_fraction,
                                select_fraction=SELECT_FRACTION, name=str(d))
               for r, d in zip(runs, run_dirs, strict=True)]
    steps.update(1)
    # The drive's delays and hidden gains, estimated from the fitting rows (nuisance):
    # the replay and the channels use them within the drive's tolerance.
    drive, drive_note = estimate_for_diagnosis(runs, signals, axis_config, belief)
    refined_note = ""
    if drive is not None:
        first = drive.nuisance(axis_config)
        nuisance, refined_note = refine_hidden_ki(
            runs, signals, belief, drive, first, axis_config.hidden_ki, replayer=_replayer,
            reference_delay_beyond_band=drive.leaves_a_dead_time(first))
        runs = [with_drive(r, nuisance) for r in runs]
        axis_config = drive_settings(runs[0], where=str(run_dirs[0])).log_axis_config()
    replay_all = _replayer(runs, signals)
    nominal_res = replay_all(belief)
    steps.update(1)
    core = diagnose_core(runs, signals, belief, axis_config, selection, nominal_res,
                         drive=drive, refine=refine, gap_gear=gap_gear)
    extended, extended_res = core.verified.model, core.verified.residuals
    linear_params, refinement = {}, None
    if refine and core.kept:
        from cornerlab.diagnosis.refinement import refine_in_diagnosis

        extended, extended_res, linear_params, refinement = refine_in_diagnosis(
            core, runs, signals, belief, replay_all, progress=progress)
    # A gap rattling in its gear (a limit cycle) is named from its fast band's amplitude
    # (diagnosis/rattle.py): its phase is not predictable, so the sample-by-sample
    # gains below are the model's without it.
    from cornerlab.diagnosis.rattle import name_rattles, with_rattles

    torque_noise = drive.torque_noise if drive is not None else None
    rattles, rattle_rejected = name_rattles(runs, signals, extended, extended_res,
                                            replay_all, torque_noise)
    steps.update(1)

    # The reported gain, on samples neither fitting nor selection touched.
    if cross_run:
        gain_kind = "cross_run"
        scored_nominal, scored_extended, per_run = [], [], {}
        for i, (run, sig) in enumerate(zip(runs, signals, strict=True)):
            others = [k for k in range(len(runs)) if k != i]
            sub = diagnose_core([runs[k] for k in others], [signals[k] for k in others],
                                belief, axis_config, selection,
                                [nominal_res[k] for k in others], drive=drive,
                                gap_gear=gap_gear)
            left_out = _replayer([run], [sig])(sub.verified.model)
            nom = pooled_rms([nominal_res[i]], [sig], "all")
            ext = pooled_rms(left_out, [sig], "all")
            scored_nominal.append(nom)
            scored_extended.append(ext)
            per_run[sig.name] = {"causes": [f.candidate.key for f in sub.kept],
                                 "gain": rms_improvement(ext, nom)}
            steps.update(1)
        nominal_rms = _pool(scored_nominal)
        extended_rms = _pool(scored_extended)
        gain_detail = per_run
    else:
        gain_kind = "within_run"
        nominal_rms = pooled_rms(nominal_res, signals, "score")
        extended_rms = pooled_rms(extended_res, signals, "score")
        gain_detail = {}
    steps.close()

    causes = []
    for f in core.kept:
        cand = f.candidate
        refined = cand.describe(f.params)
        linear = (cand.describe(linear_params[cand.key]) if cand.key in linear_params
                  else refined)
        uncertainty = _uncertainty(cand.describe, f.params, f.stderr)
        gear = core.gap_gears.get(cand.key)
        if gear is not None:  # the gear's unknown stiffness, in quadrature (gap_gear.py)
            gear["width_sigma_statistical_rad"] = uncertainty["backlash"]
            uncertainty["backlash"] = float(np.hypot(uncertainty["backlash"],
                                                     gear["width_sigma_from_gear_rad"]))
        causes.append({
            "effect": cand.effect, "joint": cand.joint, "channel": cand.channel,
            "shows_in": shows_in(cand.effect, cand.channel),
            "parameters": refined, "parameters_linear": linear,
            "refined": cand.key in linear_params,
            "uncertainty": uncertainty,
            "contribution": core.verified.contribution.get(cand.key, {}),
            "bic_drop": f.bic_drop, "selection_gain": f.holdout_gain,
            "text": entry(cand.effect).text,
            **({"gap_gear": gear} if gear is not None else {}),
        })
    for r in rattles:
        causes.append({
            "effect": "backlash", "joint": r.joint, "channel": "rattle", "shows_in": "torque",
            "parameters": {"backlash": r.width}, "parameters_linear": {"backlash": r.width},
            "refined": False, "uncertainty": {"backlash": r.sigma}, "contribution": {},
            "rattle": r.record, "bic_drop": None, "selection_gain": None,
            "text": entry("backlash").text + ", rattling (a limit cycle of the loop)",
        })
    aliases = [_alias(a) for a in core.aliases]
    series = _unexplained_series(signals, extended_res, nominal_res, torque_noise=torque_noise)
    series += _dynamics_series(signals, extended, belief, axis_config)
    found, tested = find_unexplained(series)
    for u in found:
        if u.get("fast_oscillation") and u["joint"] in {r.joint for r in rattles}:
            u["fast_oscillation"]["named"] = f"backlash[{u['joint']}], rattling"
    extended = with_rattles(extended, rattles)
    report = {
        "runs": [str(d) for d in run_dirs],
        "camera_clock_offset_s": {s.name: s.camera_clock_offset for s in signals},
        "link_clock_offset_s": {s.name: s.link_clock_offset for s in signals
                                if s.q_link is not None},
        "warnings": {str(d): r.warnings for r, d in zip(runs, run_dirs, strict=True)},
        "split": {"holdout_fraction": holdout_fraction, "select_fraction": SELECT_FRACTION,
                  "block_seconds": SPLIT_BLOCK_SECONDS,
                  "fit": "interleaved blocks of each run", "select": "other blocks",
                  "score": "the left-out runs" if cross_run else "the remaining blocks"},
        "nominal_rms": nominal_rms,
        "extended_rms": extended_rms,
        "gain": rms_improvement(extended_rms, nominal_rms),
        "gain_kind": gain_kind,
        "gain_per_left_out_run": gain_detail,
        "causes": causes,
        "aliases": aliases,
        "rejected": core.rejected + rattle_rejected,
        "unexplained": [public(u) for u in found],
        "noise_tests": tested,
        "drive_settings": {**drive_report(drive, drive_note, axis_config, belief),
                           "hidden_ki_by_replay": refined_note},
        "refinement": refinement,
        "selection_log": core.logs,
        "extended_model": None,
        "wall_seconds": None,
    }
    if out_dir is not None:
        out_dir = Path(out_dir)
        from cornerlab.models.robot_params import save_robot
        from cornerlab.runs.atomic import write_text_atomic

        model_path = out_dir / "extended_model.yaml"
        extended.notes = (f"{belief.notes} | extended by cornerlab diagnose: "
                          + ", ".join(c["effect"] + (f"[{c['joint']}]" if c["joint"] else "")
                                      for c in causes))
        save_robot(extended, model_path)
        report["extended_model"] = str(model_path)
        figures = []
        if plots:
            from cornerlab.diagnosis.unexplained import plot_unexplained
            from cornerlab.diagnosis.views import plot_residual_views

            figures = plot_residual_views(out_dir, signals[0], nominal_res[0], belief)
            figure = plot_unexplained(out_dir, found, {"encoder": "rad", "torque": "N m",
                                                       "camera": "m", "link": "rad",
                                                       "dynamics": "N m"})
            if figure is not None:
                figures.append(figure)
        report["plots"] = [p.name for p in figures]
        report["wall_seconds"] = time.perf_counter() - wall0
        write_text_atomic(out_dir / "report.json", to_json(report))
        write_text_atomic(out_dir / "report.md", report_markdown(report))
    report["wall_seconds"] = time.perf_counter() - wall0
    report["_extended"] = extended
    return report


def _pool(per_run):
    keys = set().union(*per_run) if per_run else set()
    return {k: float(np.sqrt(np.mean([r[k] ** 2 for r in per_run if k in r]))) for k in keys}


def _alias(group):
    from cornerlab.diagnosis.catalog import entry

    pref = group["preferred"]
    others = [c for c in group["members"] if c is not pref]
    experiments = [entry(c.effect).separating_experiment(c.joint) for c in others]
    return {"members": [{"effect": c.effect, "joint": c.joint} for c in group["members"]],
            "preferred": {"effect": pref.effect, "joint": pref.joint},
            "channel": pref.channel,
            "separating_experiment": "; ".join(dict.fromkeys(e for e in experiments if e))}


def _unexplained_series(signals, extended_res, nominal_res, torque_noise=None):
    """Every channel and joint of the extended model's residual, with the signals its
    character is read against (log rows; camera rows for the camera's axes). torque_noise:
    the torque log's own noise per joint (the drive estimate's), the torque series'
    sensor noise."""
    from cornerlab.diagnosis.channels.camera import interp_columns

    series = []
    for sig, res, nom in zip(signals, extended_res, nominal_res, strict=True):
        k = len(res.t)
        base = {"t": res.t, "q": sig.q[:k], "qd": sig.qd[:k], "qdd": sig.qdd[:k],
                "tau": sig.tau[:k], "run": sig.name}
        for name in ("encoder", "torque", "link"):
            x, xn = getattr(res, name), getattr(nom, name)
            if x is None:
                continue
            for j in range(x.shape[1]):
                if not np.all(np.isfinite(x[:, j])):
                    continue
                series.append({**base, "channel": name, "joint": j + 1, "r": x[:, j],
                               "nominal_rms": float(np.sqrt(np.mean(xn[:, j] ** 2)))})
                if name == "torque" and torque_noise is not None:
                    series[-1]["sensor_noise"] = float(torque_noise[j])
        if res.camera is not None:
            ct = res.camera_t
            cam = {"t": ct, "q": sig.camera_q, "qd": interp_columns(ct, sig.t, sig.qd),
                   "qdd": sig.camera_qdd, "tau": sig.camera_tau, "run": sig.name}
            for i, axis in enumerate("xyz"):
                series.append({**cam, "channel": "camera", "joint": None, "axis": axis,
                               "r": res.camera[:, i],
                               "nominal_rms": float(np.sqrt(np.mean(nom.camera[:, i] ** 2)))})
    return series


def _dynamics_series(signals, extended, belief, axis_config):
    """The dynamics channel's residual per joint around the extended model (its gears'
    link motion where it has transmissions) and around the belief, for find_unexplained."""
    from cornerlab.diagnosis.channels.dynamics import (
        dynamics_residual,
        link_side_belief,
        link_side_signals,
    )

    d = axis_config.computation_delay_samples
    series = []
    for sig in signals:
        ext = dynamics_residual([link_side_signals(sig, extended, d)],
                                link_side_belief(extended), d)
        nom = dynamics_residual([link_side_signals(sig, belief, d)], link_side_belief(belief), d)
        for j in range(ext.shape[1]):
            series.append({"t": sig.t, "q": sig.q, "qd": sig.qd, "qdd": sig.qdd,
                           "tau": sig.tau, "run": sig.name, "channel": "dynamics",
                           "joint": j + 1, "r": ext[:, j],
                           "nominal_rms": float(np.sqrt(np.mean(nom[:, j] ** 2)))})
    return series


def to_json(report) -> str:
    """report.json's text: NaN and infinities as null (figures/results_file.py's rule),
    private "_" keys left out."""
    from cornerlab.figures.results_file import _finite

    clean = _finite({k: v for k, v in report.items() if not k.startswith("_")})
    return json.dumps(clean, indent=2, allow_nan=False, default=str) + "\n"


def _num(x, fmt=".4g"):
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        format(x, fmt)


def report_markdown(report) -> str:
    lines = ["# cornerlab diagnosis", "", f"Runs: {', '.join(report['runs'])}", ""]
    kind = ("leave-one-run-out: each run scored by the model diagnosed on the others"
            if report["gain_kind"] == "cross_run" else
            "within the run: its scored blocks, used neither for fitting nor for selection")
    lines += [f"## Gain of the extended model ({kind})", "",
              "| channel | nominal RMS | extended RMS | gain |", "|---|---|---|---|"]
    for k, v in sorted(report["nominal_rms"].items()):
        g = report["gain"].get(k)
        lines.append(f"| {k} | {_num(v)} | {_num(report['extended_rms'].get(k))} | "
                     f"{_num(g, '.1%')} |")
    lines += ["", "## Named causes (verified by replay)", ""]
    if not report["causes"]:
        lines.append("None named.")
    for c in report["causes"]:
        joint = f" joint {c['joint']}" if c["joint"] else ""
        params = ", ".join(f"{k} = {_num(v)} ± {_num(c['uncertainty'].get(k), '.2g')}"
                           for k, v in c["parameters"].items())
        contrib = ", ".join(f"{k} {_num(v, '.1%')}" for k, v in c["contribution"].items())
        if c.get("rattle"):
            lines.append(f"* **{c['effect']}**{joint} ({c['text']}): {params}. "
                         + rattle_words(c["rattle"]))
            continue
        lines.append(f"* **{c['effect']}**{joint} ({c['channel']} channel; {c['text']}): "
                     f"{params}. Its own contribution (left out in the replay): {contrib}.")
    lines += ["", "## Alias groups (equally good within noise)", ""]
    if not report["aliases"]:
        lines.append("None.")
    for a in report["aliases"]:
        members = " = ".join(f"{m['effect']}" + (f"[{m['joint']}]" if m["joint"] else "")
                             for m in a["members"])
        pref = a["preferred"]
        lines.append(f"* {members}: named {pref['effect']}"
                     + (f"[{pref['joint']}]" if pref["joint"] else "")
                     + f" (the prior's choice); to separate them: {a['separating_experiment']}.")
    lines += ["", "## Rejected", ""]
    if not report["rejected"]:
        lines.append("None.")
    for r in report["rejected"]:
        joint = f" joint {r['joint']}" if r["joint"] else ""
        lines.append(f"* {r['effect']}{joint}: {r['reason']}")
    lines += ["", "## Unexplained (not at the noise floor after the extension)", ""]
    if not report["unexplained"]:
        lines.append("Nothing: every channel and joint is at its noise floor.")
    for u in report["unexplained"]:
        lines.append(f"* {describe_unexplained(u)}")
    from cornerlab.diagnosis.drive_estimation import drive_markdown

    lines += drive_markdown(report["drive_settings"])
    lines += ["", "## Camera clock offsets", ""]
    for k, v in report["camera_clock_offset_s"].items():
        lines.append(f"* {k}: {v * 1e3:.2f} ms")
    if report.get("link_clock_offset_s"):
        lines += ["", "## Link encoder clock offsets (against the motor encoders)", ""]
        for k, v in report["link_clock_offset_s"].items():
            lines.append(f"* {k}: {v * 1e3:.2f} ms")
    for name in report.get("plots", []):
        lines += ["", f"![{name}]({name})"]
    return "\n".join(lines) + "\n"


def describe_unexplained(u) -> str:
    """One unexplained residual in words."""
    ch = u["character"]
    where = f"joint {u['joint']}" if u["joint"] else f"axis {u.get('axis', '')}"
    words = [f"{u['channel']} {where}: RMS {_num(u['rms'], '.3g')}, {u['ratio']:.1f}x its "
             f"noise ({_num(u['noise'], '.2g')})"]
    per = ch.get("periodic_in_position") or {}
    if per.get("periodic"):
        words.append(f"periodic in joint {per['joint']}'s position (period "
                     f"{per['period_rad']:.3g} rad, R² {per['r2']:.2f})")
    corr = {"velocity": ch.get("velocity"), "sign of velocity": ch.get("velocity_sign"),
            "acceleration": ch.get("acceleration"), "gear torque": ch.get("gear_torque"),
            "time": ch.get("time")}
    if ch.get("position"):
        corr[f"position of joint {ch['position']['joint']}"] = ch["position"]["corr"]
    strong = sorted(((k, v) for k, v in corr.items() if v is not None and abs(v) >= 0.5),
                    key=lambda kv: -abs(kv[1]))
    if strong:
        words.append("correlates with " + ", ".join(f"{k} ({v:+.2f})" for k, v in strong))
    lead = ch.get("velocity_lead_s")
    if u["channel"] in ("encoder", "link") and lead is not None and \
            abs(ch.get("velocity") or 0.0) >= 0.7:
        words.append(f"as if the measurement {'led' if lead > 0 else 'lagged'} the model by "
                     f"{abs(lead) * 1e3:.1f} ms")
    if ch.get("dominant_frequency_hz") is not None:
        words.append(f"dominant frequency {ch['dominant_frequency_hz']:.3g} Hz "
                     f"({ch['dominant_frequency_power_share']:.0%} of its power)")
    fast = u.get("fast_oscillation")
    if fast:
        change = fast["sample_to_sample_noise"]
        words.append(f"a fast oscillation: it changes {_num(change, '.2g')} from sample to "
                     f"sample, {change / fast['sensor_noise']:.0f}x the sensor's noise (a "
                     "limit cycle: a gear gap rattling, or a loop at its stability limit)"
                     + (f"; its amplitude is the named {fast['named']}" if fast.get("named")
                        else ""))
    return "; ".join(words)


def rattle_words(r) -> str:
    """A rattling gap's evidence in words (diagnosis/rattle.py's record)."""
    score, freq, sigma = r["score_rms"], r["frequency_hz"], r["sigma"]
    return (f"Named from its rattle, the torque residual above {r['cutoff_hz']:.3g} Hz: on the "
            f"scored rows {_num(score['measured'], '.3g')} N m RMS measured, "
            f"{_num(score['model'], '.3g')} N m in the replay (none without the gap), at "
            f"{freq['measured']:.3g} Hz measured and {freq['model']:.3g} Hz replayed. Its "
            "phase is not predictable: the gains above are the model's without it. Its σ: "
            f"{_num(sigma['statistical'], '.2g')} rad from the blocks, "
            f"{_num(sigma['gear_stiffness'], '.2g')} rad from the gear's stiffness, which the "
            "run does not identify.")


def _steps(enabled, total):
    if enabled:
        from tqdm import tqdm

        return tqdm(total=total, desc="diagnose", unit="step", leave=False)

    class _Null:
        def update(self, n):
            pass

        def close(self):
            pass

    return _Null()

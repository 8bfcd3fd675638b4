"""The gear a fitted gap sits on: its contact stiffness, a nuisance the run shows only in
whether the gap rattles.

The catalog's gap on a joint the model holds rigid sits on the stiffest gear the plant
step accepts with the drivetrain's margin (drivetrain.STIFFEST_MARGIN: 4.25e5 N m/rad on
the IRB 1600's axis 1). The run does not identify the gear's contact stiffness
(rattle.py's sigma spans the same range), yet whether the sampled loop limit-cycles
inside the gap depends on it sharply. Seed 10's sweep case 13 (a 0.70 mrad gap on axis 1
on a 5e5 N m/rad gear, a sine) does not rattle; its replay with the hidden width and
drive rattles in axis 1's torque above 20 Hz on the catalog's gear and on every softer
one, not on 5e5 (benchmarks/gap_gear_scan.py, docs/results/gap_gear_scan.json). So the
replay's verification rejected the gap the camera had fitted at 0.68 mrad, though the
width was right. On fresh seeds the choice below names no more gaps than the catalog's
gear alone (the same file): it is kept as the gear the data prefer, not for a rate.

So before verification, each fitted gap on a gear the model holds rigid is replayed on
two gears, the catalog's and one at `GapGearConfig.stiff_margin` of the joint's limit
(capped by drivetrain.STIFFEST_GEAR_CAP: 5e5 on axis 1), and moves to the stiffer when
that makes its joint's torque residual above `RattleConfig.cutoff_hz` smaller by more
than `min_reduction` on the fitting rows. The selection rows, which verify the gap, and
the scored rows are not looked at. A run that does rattle is rattle.py's.

The gear's stiffness also moves the width a fit reports: a gap read through a gear of
compliance c_fit when the truth's is c_true leaves tau (c_true - c_fit) in the link's
position, whose projection on the gap's footprint -s/2 (s the gear torque's sign) is a
width error of 2 mean|tau| (c_true - c_fit). So the width's sigma gets, in quadrature,
2 mean|tau_gear| |1/k_catalog - 1/k_stiff| over the fitting rows, whichever gear is
chosen: on tests/test_refinement.py's 3 mrad gap (a sine on axis 1) the two gears'
widths differ by 1.1e-5 rad, four times the fit's statistical sigma.

The gear is a margin, not a stiffness, so the drivetrain resolves it for whatever model
carries the gap: the other named causes change a joint's limit (with the causes named
beside tests/test_refinement.py's wide gap, a fixed 5e5 N m/rad gear was beyond it).
"""

import dataclasses as dc

import numpy as np


@dc.dataclass
class GapGearConfig:
    # The stiffer gear's share of the joint's omega-h limit: inside it with room for the
    # coupled gears' spectral-radius check.
    stiff_margin: float = 0.95
    # The fast band's RMS must drop by this share: the two gears' replays of a run that
    # rattles on neither differ by ~1 % (sensor noise dominates the band). 1.0 never
    # moves a gap (the catalog's gear only: benchmarks/gap_gear_scan.py's comparison).
    min_reduction: float = 0.15


def on_gear(apply, joint, margin):
    """The candidate's apply, then its gap on the stiffest gear at `margin` of the
    joint's limit (the gap's gear must be a stiffest one)."""
    from cornerlab.diagnosis.catalog import _transmission

    def apply_on_gear(model, p):
        apply(model, p)
        _transmission(model, joint).stiffest_margin = float(margin)

    return apply_on_gear


def gear_stiffness(model, joint, time_step) -> float:
    """The stiffness (N m/rad) the drivetrain gives joint's gear in `model`."""
    from cornerlab.systems.drivetrain import resolve_transmissions

    resolved = resolve_transmissions(model, model.effects.transmissions, time_step)
    return float(next(r.stiffness for r in resolved if r.joint == joint))


def fast_band_rms(signals, residuals, joint, cutoff_hz, which="fit"):
    """RMS over the runs' `which` rows of joint's torque residual above cutoff_hz."""
    from cornerlab.diagnosis.rattle import high_pass
    from cornerlab.diagnosis.verification import rows_of

    bands, rows = [], []
    for sig, res in zip(signals, residuals, strict=True):
        bands.append(high_pass(res.torque[:, joint - 1], sig.period, cutoff_hz))
        rows.append(rows_of(sig, res, which)[0])
    band, mask = np.concatenate(bands), np.concatenate(rows)
    return float(np.sqrt(np.mean(band[mask] ** 2))) if mask.any() else 0.0


def replay_time_step(run) -> float:
    """The plant step the run's replay takes (s)."""
    from cornerlab.diagnosis.drive_settings import drive_settings
    from cornerlab.diagnosis.replay import plant_steps_per_period

    period = drive_settings(run).controller_period
    return period / plant_steps_per_period(period)


def width_sigma_from_gear(signals, belief, joint, computation_delay, stiffness) -> float:
    """2 mean|tau_gear| |1/k_0 - 1/k_1| over the fitting rows (rad): the width error a
    gear of the other stiffness would make."""
    from cornerlab.diagnosis.channels import gear_torque

    tau = np.concatenate([np.abs(gear_torque(sig, belief, computation_delay)[sig.fit, joint - 1])
                          for sig in signals])
    return float(2.0 * np.mean(tau) * abs(1.0 / stiffness[0] - 1.0 / stiffness[1]))


def choose_gap_gears(signals, belief, fitted, replay_all, time_step, computation_delay,
                     config: GapGearConfig | None = None):
    """(fitted with each gap on its chosen gear, {candidate key: record}). The record
    states both gears' stiffness with the gap alone in the belief, their fast-band RMS
    on the fitting rows, the one chosen and the width's sigma from the gear.
    time_step: the replay's plant step (`replay_time_step`), which bounds the gear;
    computation_delay: the drive's, in log samples (the gear torque's)."""
    from cornerlab.diagnosis.catalog import _transmission
    from cornerlab.diagnosis.diagnose import ReplayStopped
    from cornerlab.diagnosis.rattle import RattleConfig

    config = config or GapGearConfig()
    cutoff = RattleConfig().cutoff_hz
    out, records = [], {}
    for f in fitted:
        cand = f.candidate
        if cand.effect != "backlash" or cand.joint is None:
            out.append(f)
            continue
        applies = (cand.apply, on_gear(cand.apply, cand.joint, config.stiff_margin))
        models = []
        for apply in applies:
            model = belief.copy()
            apply(model, f.params)
            models.append(model)
        if not _transmission(models[0], cand.joint).stiffest:
            out.append(f)  # the model's own elastic gear carries the gap
            continue
        stiffness = [gear_stiffness(m, cand.joint, time_step) for m in models]
        if stiffness[1] <= 1.001 * stiffness[0]:
            out.append(f)  # the catalog's gear is already at the cap
            continue
        rms = []
        for model in models:
            try:
                rms.append(fast_band_rms(signals, replay_all(model), cand.joint, cutoff))
            except (ReplayStopped, ValueError):
                rms.append(np.inf)  # verification says why if this gear is kept
        moved = bool(rms[1] < (1.0 - config.min_reduction) * rms[0])
        records[cand.key] = {
            "stiffness_n_m_per_rad": stiffness,
            "torque_fast_band_fit_rms_n_m": [float(r) for r in rms],
            "cutoff_hz": cutoff,
            "chosen_n_m_per_rad": stiffness[1] if moved else stiffness[0],
            "width_sigma_from_gear_rad": width_sigma_from_gear(
                signals, belief, cand.joint, computation_delay, stiffness)}
        if moved:
            f = dc.replace(f, candidate=dc.replace(cand, apply=applies[1]))
        out.append(f)
    return out, records

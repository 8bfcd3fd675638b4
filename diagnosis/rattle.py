"""A rattling gear gap: a limit cycle the replay reproduces in amplitude, not in phase.

With the drive's loop near its stability margin (longer dead times), a motor inside its
gear's gap, free of the link's inertia, can rattle from flank to flank: a limit cycle of
the sampled loop (seed 4's sweep case 233: 49.6 Hz, a fifth of the 248 Hz sample rate;
32 N m in axis 1's torque log, 0.48 mrad at its motor encoder, for a 0.64 mrad gap).
The catalog's linear signatures cannot fit it (the gear torque's sign flips at the
rattle's rate), and a sample-by-sample replay cannot verify it: two limit cycles of the
same amplitude and another phase differ by sqrt(2) of either. What the model does
predict is the rattle's size and frequency. So a gap is named here from the torque
residual's fast band (above `RattleConfig.cutoff_hz`), where unexplained.py's test calls
it a fast oscillation:

  fit      the gap width whose replay rattles with the measured RMS on the fitting rows
           (a secant in log width and log RMS: the RMS grows about linearly with the
           width);
  verify   on the selection rows, the model's rattle has the measured RMS within
           `verify_tolerance` and the measured dominant frequency within
           `frequency_tolerance`; else the gap is rejected, saying why;
  score    the rattle's RMS on the scored rows, measured against the model's (the
           cause's `rattle` record);
  sigma    the spread of the per-block ratios (statistical), and the gear's contact
           stiffness, which the run does not identify (the encoder and torque amplitudes
           scale together, 1.5e-5 rad per N m at 3e5-5e5 N m/rad): the width fitted on
           the stiffest gear the step accepts minus the width on the model's, in
           quadrature.

The gap joins the extended model (extended_model.yaml); the sample-by-sample gains are
those of the model without it, since its phase cannot be predicted.
"""

import dataclasses as dc

import numpy as np


@dc.dataclass
class RattleConfig:
    # Above the motion and the loop's response (a few Hz), below the rattles seen (44-50 Hz).
    cutoff_hz: float = 20.0
    max_replays: int = 6
    converged: float = 0.02  # |model RMS / measured RMS - 1| on the fitting rows
    verify_tolerance: float = 0.15  # the same on the selection rows (blocks vary ~5 %)
    frequency_tolerance: float = 0.05
    joints: tuple = (1, 2, 3)  # the gears the catalog's gap is drawn on
    max_width: float = 5e-3  # rad: 17 arcmin, far beyond any gear play the catalog draws


@dc.dataclass
class Rattle:
    joint: int
    width: float
    sigma: float
    record: dict  # measured and model RMS and frequency per row set, sigma's parts


def high_pass(x, period, cutoff_hz):
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, cutoff_hz, "highpass", fs=1.0 / period, output="sos")
    return sosfiltfilt(sos, np.asarray(x, float), axis=0)


def band_rms(x, rows, noise=0.0, noise_share=0.0):
    """RMS of x on rows, less a white noise of sigma `noise` of which `noise_share` of the
    power passes the filter (in quadrature)."""
    x = np.asarray(x)[rows]
    if x.size == 0:
        return 0.0
    power = float(np.mean(x ** 2)) - noise_share * noise ** 2
    return float(np.sqrt(max(power, 0.0)))


def _blocks(rows, block_rows):
    """Row masks of the contiguous stretches of `rows`, cut into blocks of block_rows."""
    idx = np.flatnonzero(rows)
    if idx.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(idx) > 1) + 1
    out = []
    for run in np.split(idx, cuts):
        for start in range(0, len(run), block_rows):
            part = run[start:start + block_rows]
            if len(part) >= block_rows // 2:
                m = np.zeros(len(rows), bool)
                m[part] = True
                out.append(m)
    return out


def rattling_joints(signals, residuals, torque_noise, config: RattleConfig):
    """Joints whose torque residual is a fast oscillation (unexplained.fast_oscillation)
    on every run."""
    from cornerlab.diagnosis.unexplained import fast_oscillation

    if torque_noise is None:
        return []
    out = []
    for j in config.joints:
        if j > signals[0].q.shape[1]:
            continue
        if all(fast_oscillation(res.torque[:, j - 1], torque_noise[j - 1], "torque")
               for res in residuals):
            out.append(j)
    return out


class _Rattles:
    """Measured and replayed fast bands of one joint's torque over the runs."""

    def __init__(self, signals, residuals, joint, torque_noise, config):
        from cornerlab.diagnosis.verification import rows_of

        self.joint, self.config = joint, config
        self.period = signals[0].period
        self.noise = float(torque_noise[joint - 1])
        # White noise's share of power above the cutoff (up to Nyquist).
        self.noise_share = max(0.0, 1.0 - 2.0 * config.cutoff_hz * self.period)
        self.measured = [high_pass(r.torque[:, joint - 1], self.period, config.cutoff_hz)
                         for r in residuals]
        self.rows = {which: [rows_of(s, r, which)[0] for s, r in
                             zip(signals, residuals, strict=True)]
                     for which in ("fit", "select", "score")}

    def measured_rms(self, which):
        return self.pooled_rms(self.measured, which, noise=True)

    def model_band(self, replay_residuals, base_residuals):
        j = self.joint - 1
        # measured - replayed(model) minus (measured - replayed(base)): the model's rattle.
        return [high_pass(b.torque[:, j] - r.torque[:, j], self.period, self.config.cutoff_hz)
                for r, b in zip(replay_residuals, base_residuals, strict=True)]

    def pooled_rms(self, bands, which, noise=False):
        """The bands' RMS over the runs' `which` rows (less the sensor's noise: `noise`)."""
        return band_rms(np.concatenate(bands), np.concatenate(self.rows[which]),
                        self.noise if noise else 0.0, self.noise_share)

    def block_ratios(self, bands, which, block_rows):
        ratios = []
        for x, y, m in zip(self.measured, bands, self.rows[which], strict=True):
            for b in _blocks(m, block_rows):
                model = band_rms(y, b)
                if model > 0:
                    ratios.append(band_rms(x, b, self.noise, self.noise_share) / model)
        return np.asarray(ratios)

    def frequency(self, bands):
        from cornerlab.diagnosis.unexplained import spectral_peak

        return spectral_peak(np.concatenate(bands), self.period)[0]


def _with_gap(model, joint, width, stiffness=None):
    """A copy of `model` with a gap of `width` on joint's gear: the catalog's form (the
    stiffest gear the step accepts for the model's margin) or a given stiffness."""
    from cornerlab.diagnosis.catalog import _apply_backlash, _transmission

    m = model.copy()
    _apply_backlash(joint)(m, [width])
    if stiffness is not None:
        tr = _transmission(m, joint)
        tr.stiffest, tr.stiffness = False, float(stiffness)
    return m


def stiffest_accepted(model, joint, time_step):
    """(the model's gap-gear stiffness, the stiffest the explicit coupling accepts at
    time_step): the catalog's gap sits on a margin below that limit (drivetrain.py)."""
    from cornerlab.models.effects import TransmissionParams
    from cornerlab.systems.drivetrain import (
        MAX_OMEGA_H,
        STIFFEST_GEAR_CAP,
        resolve_transmissions,
    )

    r = resolve_transmissions(model, [TransmissionParams(joint=joint, backlash=1e-3,
                                                         stiffest=True)], time_step)[0]
    limit = (MAX_OMEGA_H / time_step) ** 2 * min(r.motor_inertia, r.link_inertia_min)
    return float(r.stiffness), float(min(STIFFEST_GEAR_CAP, limit))


def _fit_width(bands_of, target, start, config):
    """Secant in (log width, log RMS) to the width whose model RMS on the fitting rows is
    `target`. bands_of(width) -> (bands, fit RMS) or None (the replay stopped). Returns
    (width, bands, log slope, replays) or None."""
    points, width, slope = [], start, 1.0
    for replays in range(1, config.max_replays + 1):
        out = bands_of(width)
        if out is None:
            return None
        bands, rms = out
        if rms <= 0:
            width *= 2.0  # no rattle at this width: a wider gap
        else:
            points.append((np.log(width), np.log(rms)))
            if abs(rms / target - 1.0) <= config.converged:
                return width, bands, slope, replays
            if len(points) >= 2:
                (x0, y0), (x1, y1) = points[-2], points[-1]
                if x1 != x0 and (y1 - y0) / (x1 - x0) > 0.1:
                    slope = (y1 - y0) / (x1 - x0)
            width = float(np.exp(np.log(width) + (np.log(target) - np.log(rms)) / slope))
        if not 0.0 < width <= config.max_width:
            return None
    return None


def name_rattles(runs, signals, model, residuals, replay_all, torque_noise,
                 config: RattleConfig | None = None):
    """Gaps named from rattles: (rattles, rejected). model: the extended model (its
    replay's residuals are `residuals`); torque_noise: the torque log's noise per joint
    (the drive estimate's; None: nothing is tried)."""
    from cornerlab.diagnosis.diagnose import ReplayStopped
    from cornerlab.diagnosis.drive_settings import drive_settings
    from cornerlab.diagnosis.replay import plant_steps_per_period
    from cornerlab.diagnosis.signals import SPLIT_BLOCK_SECONDS

    config = config or RattleConfig()
    named = {tr.joint for tr in model.effects.transmissions if tr.backlash > 0}
    joints = [j for j in rattling_joints(signals, residuals, torque_noise, config)
              if j not in named]
    rattles, rejected = [], []
    if not joints:
        return rattles, rejected
    period = drive_settings(runs[0]).controller_period
    time_step = period / plant_steps_per_period(period)
    block_rows = max(1, round(SPLIT_BLOCK_SECONDS / signals[0].period))
    for j in joints:
        band = _Rattles(signals, residuals, j, torque_noise, config)
        target = band.measured_rms("fit")

        def bands_of(width, stiffness=None, j=j, band=band):
            try:
                res = replay_all(_with_gap(model, j, width, stiffness))
            except (ReplayStopped, ValueError):
                return None
            bands = band.model_band(res, residuals)
            return bands, band.pooled_rms(bands, "fit")

        # The motor swings across the gap: its encoder's fast band, peak to peak ~ twice
        # its RMS, is the first guess.
        encoder = np.concatenate([high_pass(r.encoder[:, j - 1], band.period, config.cutoff_hz)
                                  for r in residuals])
        start = float(min(max(2.0 * np.sqrt(np.mean(encoder ** 2)), 1e-5), config.max_width))
        fit = _fit_width(bands_of, target, start, config)
        if fit is None:
            rejected.append({"effect": "backlash", "joint": j, "channel": "rattle",
                             "reason": "no gap on this gear rattles with the measured RMS "
                                       f"({target:.3g} N m) in the replay"})
            continue
        width, bands, slope, replays = fit
        measured_f, model_f = band.frequency(band.measured), band.frequency(bands)
        select_measured, select_model = band.measured_rms("select"), band.pooled_rms(bands,
                                                                                   "select")
        ratio = select_model / select_measured if select_measured > 0 else np.inf
        record = {
            "fit_rms": {"measured": target, "model": band.pooled_rms(bands, "fit")},
            "select_rms": {"measured": select_measured, "model": select_model},
            "score_rms": {"measured": band.measured_rms("score"),
                          "model": band.pooled_rms(bands, "score"), "nominal": 0.0},
            "frequency_hz": {"measured": measured_f, "model": model_f},
            "cutoff_hz": config.cutoff_hz, "replays": replays,
        }
        if abs(ratio - 1.0) > config.verify_tolerance or \
                abs(model_f / measured_f - 1.0) > config.frequency_tolerance:
            rejected.append({"effect": "backlash", "joint": j, "channel": "rattle",
                             "reason": f"a {width:.3g} rad gap rattles with {ratio:.2f} of "
                                       f"the measured RMS on the selection rows, at "
                                       f"{model_f:.3g} Hz for {measured_f:.3g} Hz"})
            continue
        ratios = band.block_ratios(bands, "fit", block_rows)
        se = float(np.std(ratios, ddof=1) / np.sqrt(len(ratios))) if len(ratios) > 1 else 0.0
        sigma_stat = width * se / slope
        k_model, k_stiffest = stiffest_accepted(model, j, time_step)
        sigma_stiffness = 0.0
        if k_stiffest > k_model * 1.001:
            out = bands_of(width, k_stiffest)
            if out is not None and out[1] > 0:
                stiff_width = width * (target / out[1]) ** (1.0 / slope)
                sigma_stiffness = abs(stiff_width - width)
        record["sigma"] = {"statistical": sigma_stat, "gear_stiffness": sigma_stiffness,
                           "stiffness_n_m_per_rad": [k_model, k_stiffest]}
        rattles.append(Rattle(j, width, float(np.hypot(sigma_stat, sigma_stiffness)), record))
    return rattles, rejected


def with_rattles(model, rattles):
    """The extended model with the named rattling gaps (the catalog's gap form)."""
    for r in rattles:
        model = _with_gap(model, r.joint, r.width)
    return model

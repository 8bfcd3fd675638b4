"""What stays unexplained after the extension: per channel and joint, at the noise floor or not.

The channels are the replay's (encoder, torque, camera, link: measured minus the
extended model's simulation) and the dynamics channel (the applied torque minus the
extended model's inverse dynamics on the measured motion): a torque the model lacks
is seen there as itself, in the replay only through the loop's response to it.

A residual is at its noise floor when its RMS is close to the white noise its sample-
to-sample differences show (robust_sigma): ratio = RMS / noise. Above `ratio_limit`
(and above the channel's numerical floor, and not mostly removed by the extension) it
is *unexplained*, and described by its character.

Where the sensor's own noise is known (the torque log's, from the drive law's residual,
diagnosis/drive_estimation.py) and the differences show far more (`fast_factor` times),
the residual changes fast from sample to sample but is not the sensor's noise: a fast
oscillation (a limit cycle: a gear gap rattling, a loop at its stability limit). Its
noise floor is then the sensor's (a gap rattling at 49 Hz on axis 1 left a 32 N m torque
residual whose differences read as 32 N m of "noise" on a log with 0.3 N m). The
character:

  correlation with the position of each joint (the strongest named), the velocity (and
  the time shift r = lead x velocity it would be), the sign of the velocity, the
  acceleration and the gear torque of its own joint, and time;
  the dominant frequency (share of the detrended residual's power);
  periodic in a joint's position: the best single sinusoid in q_j (Lomb-Scargle over
  spatial frequencies with at least `min_cycles` periods inside the motion): its period
  in rad and the share of variance it explains in each direction of motion (the
  smaller), against the best sinusoid in time.
"""

import dataclasses as dc

import numpy as np

# Below these a residual is numerics, not a model error (rad, N m, m, rad, N m). The
# dynamics channel (applied torque minus the model's inverse dynamics on the measured
# motion) carries the accelerations' finite-difference error: 0.03-0.14 N m on the
# IRB 1600's joints 2-3 in lab-twin sine runs with nothing hidden there.
FLOOR = {"encoder": 2e-6, "torque": 0.05, "camera": 3e-6, "link": 2e-6, "dynamics": 0.25}


@dc.dataclass
class UnexplainedConfig:
    ratio_limit: float = 3.0
    # The extension must leave at least this share of the nominal residual's RMS for a
    # residual to count as unexplained (a fit that removed 80 % of an effect named it).
    min_remaining_share: float = 0.2
    min_cycles: float = 2.0
    periodic_r2: float = 0.5
    # Sample-to-sample noise above this many times the sensor's is a fast oscillation: in
    # seed 4's 300 sweep cases the torque residuals' read 0.85-1.65 times the drive's
    # torque noise estimate (1788 joints), except two rattling gaps' (107 and 386 times).
    fast_factor: float = 3.0


def noise_level(x):
    from cornerlab.diagnosis.channels.whitening import robust_sigma

    return robust_sigma(x)


def _corr(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.std() == 0 or b.std() == 0:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def _sinusoid_r2(x, r, omega, subsets=()):
    """R^2 of r ~ a sin(omega x) + b cos(omega x) + c; with subsets (row masks), the
    smallest R^2 of that one fit on each subset."""
    A = np.column_stack([np.sin(omega * x), np.cos(omega * x), np.ones_like(x)])
    p, *_ = np.linalg.lstsq(A, r, rcond=None)

    def r2(m):
        rc = r[m] - r[m].mean()
        return float(1.0 - np.sum((r[m] - A[m] @ p) ** 2) / max(np.sum(rc ** 2), 1e-300))

    return min([r2(np.ones(len(r), bool))] + [r2(m) for m in subsets])


# Rows a periodogram sees at most: Lomb-Scargle costs rows x frequencies (0.4 s for one
# series of a 10 s KUKA log at 0.8 ms, seven series per unexplained residual), and a
# longer series is seen on every k-th row (in time), its frequency range that of the
# rows seen. The sweep's and the square's logs are shorter: searched on every row.
PERIODOGRAM_ROWS = 3000


def best_sinusoid(x, r, min_cycles=2.0, n_freq=600, subsets=()):
    """(period, R^2) of the best single sinusoid of r in the variable x (x need not be
    sorted: a joint's position during a motion), at least min_cycles periods in x's range.
    subsets: row masks on each of which the same sinusoid must hold (R^2 is the least,
    over every row of each)."""
    from scipy.signal import lombscargle

    span = float(np.ptp(x))
    if span <= 0 or len(x) < 20:
        return None, 0.0
    rc = r - r.mean()
    stride = -(-len(x) // PERIODOGRAM_ROWS)
    seen_x, seen_r = x[::stride], rc[::stride]
    steps = np.abs(np.diff(np.sort(seen_x)))
    step = np.median(steps[steps > 0]) if np.any(steps > 0) else span / len(seen_x)
    lo = 2 * np.pi * min_cycles / span
    hi = min(2 * np.pi / (4 * step), 2 * np.pi * len(seen_x) / (4 * span))
    if hi <= lo:
        return None, 0.0
    omegas = np.geomspace(lo, hi, n_freq)
    power = lombscargle(seen_x, seen_r, omegas)
    omega = float(omegas[int(np.argmax(power))])
    return 2 * np.pi / omega, _sinusoid_r2(x, r, omega, subsets)


def spectral_peak(x, dt):
    """(frequency, share of the power) of the strongest non-zero frequency of x sampled
    every dt (Hann window), or None for fewer than 3 frequencies."""
    spec = np.abs(np.fft.rfft(np.asarray(x, float) * np.hanning(len(x)))) ** 2
    if len(spec) <= 2:
        return None
    k = 1 + int(np.argmax(spec[1:]))
    return float(np.fft.rfftfreq(len(x), dt)[k]), float(spec[k] / spec[1:].sum())


def character(r, t, q, qd, qdd, tau, joint, config: UnexplainedConfig):
    """The character of a residual r sampled at t (q, qd, qdd, tau at the same times;
    joint: its 0-based joint, or None for a camera axis)."""
    n = q.shape[1]
    moving = [j for j in range(n) if np.ptp(q[:, j]) > 1e-3]
    pos = {j + 1: _corr(r, q[:, j]) for j in moving}
    out = {}
    if pos:
        jp = max(pos, key=lambda j: abs(pos[j]))
        out["position"] = {"joint": jp, "corr": pos[jp]}
    own = joint if joint is not None else (max(moving, key=lambda j: abs(_corr(r, qd[:, j])))
                                           if moving else 0)
    out["joint_for_motion_terms"] = own + 1
    out["velocity"] = _corr(r, qd[:, own])
    # A residual proportional to the velocity is a time shift: r = lead * qd (s; for a
    # position channel, measured minus model: the measurement leads by `lead`).
    v = qd[:, own]
    out["velocity_lead_s"] = float(v @ r / (v @ v)) if v @ v > 0 else None
    out["velocity_sign"] = _corr(r, np.sign(qd[:, own]))
    out["acceleration"] = _corr(r, qdd[:, own])
    out["gear_torque"] = _corr(r, tau[:, own]) if tau is not None else None
    out["time"] = _corr(r, t)
    rc = r - np.polyval(np.polyfit(t, r, 1), t)
    peak = spectral_peak(rc, float(np.median(np.diff(t))))
    if peak is not None:
        out["dominant_frequency_hz"], out["dominant_frequency_power_share"] = peak
    # Periodic in a joint's position (cogging, an eccentric encoder) or in time?
    _, r2_time = best_sinusoid(t, r, config.min_cycles)
    best = None
    for j in moving:
        # A function of position holds in both directions of motion; a function of time
        # seen against an out-and-back position does not.
        directions = [m for m in (qd[:, j] > 0, qd[:, j] < 0) if m.mean() >= 0.1]
        period, r2 = best_sinusoid(q[:, j], r, config.min_cycles,
                                   subsets=directions if len(directions) == 2 else ())
        if period is not None and (best is None or r2 > best[2]):
            best = (j + 1, period, r2)
    out["best_sinusoid_in_time_r2"] = r2_time
    if best is not None:
        out["periodic_in_position"] = {
            "joint": best[0], "period_rad": best[1], "r2": best[2],
            "periodic": bool(best[2] >= config.periodic_r2 and best[2] > r2_time)}
    return out


def fast_oscillation(r, sensor_noise, channel, config: UnexplainedConfig | None = None):
    """(sample-to-sample noise, the sensor's noise) when residual r changes from sample to
    sample `fast_factor` times more than its sensor's noise (sensor_noise; None: not
    known), else None."""
    config = config or UnexplainedConfig()
    if sensor_noise is None or not np.isfinite(sensor_noise):
        return None
    floor = 0.5 * FLOOR[channel]
    noise, sensor = max(noise_level(r), floor), max(float(sensor_noise), floor)
    return (noise, sensor) if noise > config.fast_factor * sensor else None


def find_unexplained(series, config: UnexplainedConfig | None = None):
    """series: [{channel, joint (1-based or None), axis, r, nominal_rms, t, q, qd, qdd,
    tau[, sensor_noise]}] (sensor_noise: the sensor's own noise sigma, where known).
    Returns the unexplained entries (report.json's `unexplained[]`) and the
    per-series noise test (every series, for the report)."""
    config = config or UnexplainedConfig()
    found, tested = [], []
    for s in series:
        r = np.asarray(s["r"], float)
        finite = np.isfinite(r)
        if finite.sum() < 20:
            continue
        r = r[finite]
        rms = float(np.sqrt(np.mean(r ** 2)))
        # The noise floor: the white noise, or the channel's numerical floor when the
        # residual is almost noise-free (a quantized encoder's differences are mostly 0).
        noise = max(noise_level(r), 0.5 * FLOOR[s["channel"]])
        fast = fast_oscillation(r, s.get("sensor_noise"), s["channel"], config)
        if fast:
            sample_to_sample, noise = fast
        ratio = rms / noise if noise > 0 else float("inf")
        share = rms / s["nominal_rms"] if s.get("nominal_rms") else 1.0
        row = {"channel": s["channel"], "joint": s["joint"], "rms": rms, "noise": noise,
               "ratio": ratio, "remaining_share": share}
        if s.get("axis"):
            row["axis"] = s["axis"]
        if fast:
            row["fast_oscillation"] = {"sample_to_sample_noise": sample_to_sample,
                                       "sensor_noise": noise}
        tested.append(row)
        if ratio > config.ratio_limit and rms > FLOOR[s["channel"]] \
                and share >= config.min_remaining_share:
            def pick(x, keep=finite):
                return None if x is None else np.asarray(x)[keep]

            j0 = None if s["joint"] is None else s["joint"] - 1
            row = dict(row)
            row["character"] = character(r, pick(s["t"]), pick(s["q"]), pick(s["qd"]),
                                         pick(s["qdd"]), pick(s["tau"]), j0, config)
            row["_r"], row["_t"] = r, pick(s["t"])
            row["_q"] = pick(s["q"])
            found.append(row)
    return found, tested


def plot_unexplained(out_dir, found, units):
    """One row per unexplained residual: over time, and against the position of the joint
    its character names (periodic or most correlated)."""
    from pathlib import Path

    from cornerlab.plots.figures import new_figure, save_figure

    if not found:
        return None
    rows = found[:8]
    fig, axes = new_figure(len(rows), 2, figsize=(10, 2.6 * len(rows)), squeeze=False)
    for i, u in enumerate(rows):
        label = f"{u['channel']} joint {u['joint']}" if u["joint"] else \
            f"{u['channel']} {u.get('axis', '')}"
        ax = axes[i][0]
        ax.plot(u["_t"], u["_r"], lw=0.6)
        ax.set_title(f"{label}: {u['ratio']:.1f}x its noise", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(units.get(u["channel"], ""))
        ch = u["character"]
        per = ch.get("periodic_in_position") or {}
        j = per.get("joint") if per.get("periodic") else (ch.get("position") or {}).get("joint")
        ax = axes[i][1]
        if j:
            ax.plot(u["_q"][:, j - 1], u["_r"], ".", ms=1.5)
            ax.set_xlabel(f"q{j} [rad]")
            ax.set_title(f"against joint {j}'s position"
                         + (f" (periodic, {per['period_rad']:.3g} rad)"
                            if per.get("periodic") else ""), fontsize=9)
    return save_figure(fig, Path(out_dir) / "unexplained.png")


def public(row):
    """The entry without its plotting arrays."""
    return {k: v for k, v in row.items() if not k.startswith("_")}

"""Whitened residual channels and the candidates fitted in them.

Residuals are whitened per joint/axis by a robust noise estimate, so channels and
joints with different units compare on one scale; every catalog signature built in a
channel (diagnosis/catalog.py) becomes a Candidate with the same whitening.
"""

import dataclasses as dc

import numpy as np


@dc.dataclass
class Channel:
    name: str
    residual: np.ndarray  # (N,) whitened
    fit: np.ndarray  # (N,) bool: rows the parameters are fitted on
    scale: np.ndarray  # (N,) whitening scale: physical = whitened * scale
    units: str
    # Columns fitted with every candidate but not effects themselves (the camera's fine
    # clock offset), whitened, and their names.
    nuisance: np.ndarray | None = None
    nuisance_names: tuple = ()
    # Rows that decide which candidates are accepted (an inner split of the fitting
    # data, disjoint from `fit`); None: the complement of fit.
    select: np.ndarray | None = None
    # Residual columns per time row (rows are flattened time-major: row // columns is the
    # sample): the uncertainty counts the serial correlation along time.
    columns: int = 1


@dc.dataclass
class Candidate:
    effect: str
    joint: int | None  # 1-based, None for robot-wide effects
    channel: str
    param_names: list[str]
    X: np.ndarray  # (N, k) whitened regressors
    apply: object  # callable(model, p) -> None: write the effect into a RobotParams
    describe: object = None  # callable(p) -> {name: value}
    extra_delay: int = 0  # controller channel: the candidate's dead time
    lower: np.ndarray | None = None  # admissible bounds of p
    upper: np.ndarray | None = None
    bound_words: tuple = ()

    @property
    def key(self) -> str:
        return self.effect if self.joint is None else f"{self.effect}[{self.joint}]"


def robust_sigma(x):
    """Noise level of a signal from its sample-to-sample differences (MAD): a slowly
    varying effect barely changes differences, white noise of sigma gives sigma*sqrt(2)."""
    from scipy.stats import median_abs_deviation

    d = np.diff(np.asarray(x, float))
    if d.size == 0:
        return 1.0
    s = median_abs_deviation(d, scale="normal") / np.sqrt(2.0)
    return float(s) if s > 0 else float(np.std(d) / np.sqrt(2.0) + 1e-300)


# Below these a residual is numerics, not measurement (joint side N m, camera m).
ABSOLUTE_FLOOR = {"controller": 1e-3, "dynamics": 1e-2, "camera": 1e-6, "link": 1e-7,
                  "encoder": 1e-7}


def whiten(residual_2d, fit_rows, floor_fraction=0.02, absolute_floor=1e-12):
    """Whiten each column by its robust noise level; flatten row-major.

    The level is floored at `floor_fraction` of the largest column's RMS: a joint whose
    residual is almost noise-free (a resting wrist) would otherwise turn tiny model
    approximations (finite-difference accelerations) into huge whitened residuals.
    Returns (white, fit, scale, per-column scales)."""
    scales = np.array([robust_sigma(residual_2d[:, i]) for i in range(residual_2d.shape[1])])
    rms = np.sqrt(np.mean(residual_2d**2, axis=0))
    scales = np.maximum(scales, floor_fraction * rms.max())
    scales = np.maximum(scales, absolute_floor)
    white = residual_2d / scales
    fit = np.repeat(fit_rows[:, None], residual_2d.shape[1], axis=1)
    scale = np.broadcast_to(scales, residual_2d.shape)
    return white.ravel(), fit.ravel(), scale.ravel(), scales


def make_channel(name, residual_2d, fit_rows, select_rows, units):
    """A whitened Channel from a (rows, columns) residual; returns (channel, scales)."""
    white, fit, scale, scales = whiten(residual_2d, fit_rows,
                                       absolute_floor=ABSOLUTE_FLOOR[name])
    select = None
    if select_rows is not None:
        select = np.repeat(select_rows[:, None], residual_2d.shape[1], axis=1).ravel()
    return Channel(name, white, fit, scale, units, select=select,
                   columns=residual_2d.shape[1]), scales


def candidates(channel_name, ctx, scales):
    """Every catalog entry's signatures in this channel, whitened like the residual."""
    from cornerlab.diagnosis.catalog import entries_for

    out = []
    for entry in entries_for(channel_name):
        for sig in entry.signatures[channel_name](ctx):
            X = sig.X / scales[None, :, None]
            out.append(Candidate(entry.name, sig.joint, channel_name, list(sig.param_names),
                                 X=X.reshape(-1, X.shape[-1]), apply=sig.apply,
                                 describe=sig.describe, extra_delay=sig.extra_delay,
                                 lower=sig.lower, upper=sig.upper,
                                 bound_words=tuple(sig.bound_words)))
    return out


def stacked_rows(signals, which, attr=None):
    """The per-run row masks (`fit`, `select`; camera_... for camera rows) stacked; None
    when a run has none."""
    masks = [getattr(s, attr or which) for s in signals]
    if any(m is None for m in masks):
        return None
    return np.concatenate(masks)

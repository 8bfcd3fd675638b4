"""The measured-run contract's rules: which columns a run has and which values are plausible.

``validate_run`` checks a run read from (or about to be written to) a run folder and raises
``RunFormatError`` naming file, column and 1-based data row (row 1 is the first line after
the CSV header). Non-fatal findings come back as a list of warnings.

``estimate_camera_clock_offset`` aligns the camera's own clock with the encoders' clock.

This module holds rules only; reading and writing files is ``run_format``'s job.
"""

import math
from pathlib import Path

import numpy as np

from cornerlab.runs.contract import (  # noqa: F401 - re-exported: the rules' vocabulary
    AXIS_CSV,
    CAMERA_CLOCKS,
    CAMERA_COLUMNS,
    CAMERA_CSV,
    GAIN_PREFIXES,
    MAX_ANGLE_RAD,
    MAX_CAMERA_COORD,
    MAX_JOINT_SPEED,
    MAX_STEP_PERIODS,
    PERIOD_TOLERANCE,
    REQUIRED_AXIS_PREFIXES,
    RUN_FILES,
    RUN_YAML,
    STEP_DEVIATION_WARN,
    Run,
    RunFormatError,
    RunMeta,
    joint_columns,
)
from cornerlab.runs.plausibility import (
    camera_overlap_warning,
    check_axis_bounds,
    check_camera_bounds,
    check_meta_bounds,
    check_uniform_time,
    robot_limits,
)


def required_axis_columns(num_joints: int) -> list[str]:
    cols = ["t"]
    for prefix in REQUIRED_AXIS_PREFIXES:
        cols += joint_columns(prefix, num_joints)
    return cols


def validate_run(run: Run, path: "str | Path | None" = None, robot=None) -> list[str]:
    """Check ``run`` against the contract; return warnings, raise ``RunFormatError`` on errors.

    ``path`` is the run folder, used only to name files in messages. ``robot`` (RobotParams,
    the run's robot model) sharpens the plausibility limits (runs/plausibility.py): speeds
    and torques against its limits, the camera within its reach.
    """
    limits = None if robot is None else robot_limits(robot)
    folder = Path(path) if path is not None else None

    def where(name: str) -> str:
        return str(folder / name) if folder is not None else name

    errors: list[str] = []
    warnings: list[str] = []
    _check_meta(run.meta, where(RUN_YAML), errors, warnings)
    if errors:  # the axis checks need a sane num_joints and period
        raise RunFormatError(errors)
    _check_axis(run.axis, run.meta, where(AXIS_CSV), errors, warnings, limits)
    if run.camera is not None:
        _check_camera(run.camera, run.meta, where(CAMERA_CSV), errors, warnings, limits)
        if not errors and "t" in run.axis:
            note = camera_overlap_warning(run.axis["t"], run.camera["t"], where(CAMERA_CSV))
            if note:
                warnings.append(note)
    if errors:
        raise RunFormatError(errors)
    return warnings


# ---------------------------------------------------------------------------------------------
# run.yaml


def _check_meta(meta: RunMeta, where: str, errors: list[str], warnings: list[str]) -> None:
    n = meta.num_joints
    if not isinstance(n, int) or n < 1:
        errors.append(f"{where} key num_joints: must be an integer >= 1, got {n!r}")
        return
    if not (math.isfinite(meta.period) and meta.period > 0):
        errors.append(f"{where} key period: must be a positive number of s, got {meta.period}")
    if len(meta.tool_offset) != 3 or not all(math.isfinite(v) for v in meta.tool_offset):
        errors.append(f"{where} key tool_offset: needs 3 finite metres, got {meta.tool_offset}")
    for key, values in meta.gains.items():
        if key not in GAIN_PREFIXES:
            errors.append(f"{where} key gains.{key}: unknown gain, expected one of {GAIN_PREFIXES}")
        elif len(values) != n:
            errors.append(f"{where} key gains.{key}: {len(values)} values for {n} joints")
        elif not all(math.isfinite(v) for v in values):
            errors.append(f"{where} key gains.{key}: values must be finite, got {values}")
    if not (math.isfinite(meta.camera_period) and meta.camera_period >= 0):
        errors.append(f"{where} key camera_period: must be >= 0 s, got {meta.camera_period}")
    if not math.isfinite(meta.camera_latency):
        errors.append(f"{where} key camera_latency: must be finite, got {meta.camera_latency}")
    if meta.camera_clock not in CAMERA_CLOCKS:
        errors.append(f"{where} key camera_clock: must be one of {', '.join(CAMERA_CLOCKS)}, "
                      f"got {meta.camera_clock!r}")
    if not errors:
        check_meta_bounds(meta, where, errors)
    if not meta.complete:
        reason = meta.stop_reason or "no stop_reason given"
        warnings.append(f"{where}: the run is incomplete ({reason})")


# ---------------------------------------------------------------------------------------------
# axis.csv


def _check_axis(
    axis: dict, meta: RunMeta, where: str, errors: list[str], warnings: list[str], limits=None
) -> None:
    n = meta.num_joints
    if not _check_lengths(axis, where, errors, min_rows=2):
        return

    missing = [c for c in required_axis_columns(n) if c not in axis]
    if missing:
        errors.append(f"{where}: missing column(s) {', '.join(missing)}")
    gain_cols = []
    for prefix in GAIN_PREFIXES:
        cols = joint_columns(prefix, n)
        present = [c for c in cols if c in axis]
        if present and len(present) != n:
            absent = [c for c in cols if c not in axis]
            errors.append(
                f"{where}: per-sample gain columns {prefix}_* are incomplete, "
                f"missing column(s) {', '.join(absent)}"
            )
        gain_cols += present
    if not gain_cols and not meta.gains:
        warnings.append(f"{where}: no controller gains, neither as columns nor in run.yaml")
    for prefix in (*REQUIRED_AXIS_PREFIXES, *GAIN_PREFIXES):
        beyond = f"{prefix}_{n + 1}"
        if beyond in axis:
            warnings.append(f"{where}: column {beyond} is beyond num_joints = {n}")

    present_required = [c for c in required_axis_columns(n) if c in axis]
    for col in present_required + gain_cols:
        bad = np.flatnonzero(~np.isfinite(axis[col]))
        if bad.size:
            errors.append(
                f"{where} column {col} row {bad[0] + 1}: value {axis[col][bad[0]]} is not finite"
                + (f" ({bad.size} such rows)" if bad.size > 1 else "")
            )

    if "t" in axis and np.all(np.isfinite(axis["t"])):
        if _check_increasing(axis["t"], where, errors):
            _check_period(axis["t"], meta.period, where, errors, warnings)
            check_uniform_time(axis["t"], meta.period, where, errors)

    for col in axis:
        if col.startswith(("q_ref_", "q_link_")) or _is_joint_column(col, "q"):
            _check_max_abs(axis[col], MAX_ANGLE_RAD, f"{where} column {col}",
                           "looks like degrees, the format wants radians", errors)
    check_axis_bounds(axis, meta, limits, where, errors, fallback_speed=MAX_JOINT_SPEED)


def _is_joint_column(col: str, prefix: str) -> bool:
    head, _, index = col.rpartition("_")
    return head == prefix and index.isdigit()


def _check_lengths(columns: dict, where: str, errors: list[str], min_rows: int) -> bool:
    lengths = {}
    for name, values in columns.items():
        arr = np.asarray(values)
        if arr.ndim != 1:
            errors.append(f"{where} column {name}: expected a 1-D array, got shape {arr.shape}")
            return False
        lengths[name] = arr.shape[0]
    if len(set(lengths.values())) > 1:
        first = next(iter(lengths))
        odd = [f"{c} ({k})" for c, k in lengths.items() if k != lengths[first]]
        errors.append(
            f"{where}: columns differ in length: {first} has {lengths[first]} rows but "
            + ", ".join(odd)
        )
        return False
    rows = next(iter(lengths.values()), 0)
    if rows < min_rows:
        errors.append(f"{where}: {rows} data rows, need at least {min_rows}")
        return False
    return True


def _check_increasing(t: np.ndarray, where: str, errors: list[str]) -> bool:
    bad = np.flatnonzero(~(np.diff(t) > 0))
    if bad.size:
        k = bad[0] + 1  # 0-based index of the offending sample
        errors.append(
            f"{where} column t row {k + 1}: t = {float(t[k])!r} is not after row {k} "
            f"(t = {float(t[k - 1])!r});"
            " time must strictly increase"
        )
        return False
    return True


def _check_period(
    t: np.ndarray, period: float, where: str, errors: list[str], warnings: list[str]
) -> None:
    steps = np.diff(t)
    median = float(np.median(steps))
    rel = abs(median - period) / period
    if rel > PERIOD_TOLERANCE:
        errors.append(
            f"{where} column t: median step over all {t.size} rows is {median:.6g} s, "
            f"run.yaml says period {period:.6g} s ({100 * rel:.3g} % off, allowed "
            f"{100 * PERIOD_TOLERANCE:.3g} %)"
        )
        return
    off = np.flatnonzero(np.abs(steps - period) > STEP_DEVIATION_WARN * period)
    if off.size:
        warnings.append(
            f"{where} column t: {off.size} of {steps.size} steps deviate from the period "
            f"{period:.6g} s by more than {100 * STEP_DEVIATION_WARN:.3g} % "
            f"(first at row {off[0] + 2})"
        )
    holes = np.flatnonzero(steps > MAX_STEP_PERIODS * period)
    if holes.size:
        k = holes[0] + 1
        errors.append(
            f"{where} column t row {k + 1}: step of {steps[k - 1]:.6g} s after row {k} exceeds "
            f"{MAX_STEP_PERIODS:g} periods ({holes.size} gap(s) in all); samples are missing"
        )


def _check_max_abs(values: np.ndarray, limit: float, what: str, hint: str, errors: list) -> None:
    mag = np.abs(np.where(np.isfinite(values), values, 0.0))
    if mag.size and mag.max() > limit:
        k = int(np.argmax(mag))
        errors.append(f"{what} reaches {values[k]:.4g}: {hint} (row {k + 1})")


# ---------------------------------------------------------------------------------------------
# camera.csv


def _check_camera(
    camera: dict, meta: RunMeta, where: str, errors: list[str], warnings: list[str], limits=None
) -> None:
    missing = [c for c in CAMERA_COLUMNS if c not in camera]
    if missing:
        errors.append(f"{where}: missing column(s) {', '.join(missing)}")
        return
    if not _check_lengths(camera, where, errors, min_rows=0):
        return
    t = camera["t"]
    if t.size == 0:
        warnings.append(f"{where}: no data rows")
        return
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        errors.append(f"{where} column t row {bad[0] + 1}: value {t[bad[0]]} is not finite")
        return
    if not _check_increasing(t, where, errors):
        return

    xyz = np.column_stack([camera[c] for c in "xyz"])
    nan = np.isnan(xyz)
    partial = np.flatnonzero(nan.any(axis=1) & ~nan.all(axis=1))
    if partial.size:
        k = partial[0]
        col = "xyz"[int(np.argmax(nan[k]))]
        errors.append(
            f"{where} column {col} row {k + 1}: empty while the row's other coordinates are not;"
            " a lost LED leaves x, y and z all empty"
        )
    infinite = np.isinf(xyz)
    if infinite.any():
        k, j = np.argwhere(infinite)[0]
        errors.append(f"{where} column {'xyz'[j]} row {k + 1}: value {xyz[k, j]} is not finite")
    for j, col in enumerate("xyz"):
        _check_max_abs(xyz[:, j], MAX_CAMERA_COORD, f"{where} column {col}",
                       "looks like millimetres, the format wants metres", errors)
    if not errors:
        check_camera_bounds(xyz, meta.tool_offset, limits, where, errors)

    lost = int(nan.all(axis=1).sum())
    if lost:
        warnings.append(f"{where}: LEDs lost in {lost} of {t.size} rows")
    if meta.camera_period > 0 and t.size > 1:
        median = float(np.median(np.diff(t)))
        rel = abs(median - meta.camera_period) / meta.camera_period
        if rel > PERIOD_TOLERANCE:
            warnings.append(
                f"{where} column t: median step {median:.6g} s differs from run.yaml "
                f"camera_period {meta.camera_period:.6g} s by {100 * rel:.3g} %"
            )


# ---------------------------------------------------------------------------------------------
# camera clock


def estimate_camera_clock_offset(
    t_axis, p_fk, t_cam, p_cam, max_offset: float = 0.5
) -> tuple[float, float]:
    """Estimate how far the camera's clock runs ahead of the encoders' clock.

    Convention: ``t_cam_true = t_cam - offset``; the camera stamps an event that happened at
    axis time tau with ``tau + offset``. The offset therefore also absorbs any camera latency.

    ``p_fk`` (N, 3) is the tracked point from forward kinematics of the encoder angles at
    ``t_axis`` (N,); ``p_cam`` (M, 3) the camera positions at ``t_cam`` (M,), NaN rows where
    the LEDs were lost. Both are resampled onto one grid (the finer of the two median steps)
    and differentiated, so a constant registration offset between the frames drops out; the
    normalised 3-D cross-correlation of the velocities is searched over |offset| <=
    ``max_offset`` and its peak refined to a fraction of a step by a parabola through the
    three best lags.

    Returns ``(offset_s, score)``, score the normalised correlation at the peak (1 = the
    velocities are proportional; below ~0.8 the alignment should not be trusted).
    """
    ta, pa = _clean_track(t_axis, p_fk, "t_axis/p_fk")
    tc, pc = _clean_track(t_cam, p_cam, "t_cam/p_cam")
    dt_axis = float(np.median(np.diff(ta)))
    dt_cam = float(np.median(np.diff(tc)))
    h = min(dt_axis, dt_cam)
    lag_max = int(math.ceil(max_offset / h))
    k = int(math.floor((tc[-1] - tc[0]) / h)) + 1
    grid = tc[0] + h * np.arange(k)
    # FK on a grid extended by the search range, so each lag is a slice of it.
    ext = tc[0] + h * np.arange(-lag_max, k + lag_max)
    # A hole longer than 2.5 samples (lost LEDs, missing log rows) is masked, not bridged.
    v_cam, ok_cam = _velocity_on_grid(tc, pc, grid, 2.5 * dt_cam, h)
    v_fk, ok_fk = _velocity_on_grid(ta, pa, ext, 2.5 * dt_axis, h)

    lags = np.arange(-lag_max, lag_max + 1)
    scores = np.full(lags.size, np.nan)
    counts = np.zeros(lags.size, dtype=int)
    for i, lag in enumerate(lags):
        # Camera at grid time g pairs with FK at g - lag*h (the convention above).
        sl = slice(lag_max - lag, lag_max - lag + k)
        m = ok_cam & ok_fk[sl]
        counts[i] = m.sum()
        c, f = v_cam[m], v_fk[sl][m]
        den = math.sqrt(float(np.sum(c * c)) * float(np.sum(f * f)))
        if den > 0:
            scores[i] = float(np.sum(c * f)) / den
    # Lags that overlap too little give noisy, spuriously high scores.
    scores[counts < 0.5 * counts.max()] = np.nan
    if np.all(np.isnan(scores)):
        raise ValueError(
            "camera clock offset: no motion overlapping in time between camera and encoders "
            f"within +-{max_offset} s"
        )
    i = int(np.nanargmax(scores))
    if i == 0 or i == lags.size - 1 or np.isnan(scores[i - 1]) or np.isnan(scores[i + 1]):
        raise ValueError(
            f"camera clock offset: correlation peak at the edge of the search range "
            f"({lags[i] * h:+.4f} s, max_offset {max_offset} s); widen max_offset"
        )
    y0, y1, y2 = scores[i - 1], scores[i], scores[i + 1]
    curvature = y0 - 2.0 * y1 + y2
    delta = 0.0 if curvature >= 0 else float(np.clip(0.5 * (y0 - y2) / curvature, -0.5, 0.5))
    return float((lags[i] + delta) * h), float(y1 - 0.25 * (y0 - y2) * delta)


def _clean_track(t, p, what: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float)
    if t.ndim != 1 or p.shape != (t.size, 3):
        raise ValueError(f"{what}: expected t (N,) and positions (N, 3), got {t.shape}, {p.shape}")
    keep = np.isfinite(t) & np.all(np.isfinite(p), axis=1)
    t, p = t[keep], p[keep]
    if t.size < 3:
        raise ValueError(f"{what}: fewer than 3 valid samples")
    bad = np.flatnonzero(~(np.diff(t) > 0))
    if bad.size:
        raise ValueError(f"{what}: time not strictly increasing at valid sample {bad[0] + 2}")
    return t, p


def _velocity_on_grid(t, p, grid, max_gap: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference velocity of the linear interpolant of p(t) at ``grid``, and a mask
    of grid points whose neighbours both lie inside the data, away from holes."""
    pos = np.column_stack([np.interp(grid, t, p[:, a]) for a in range(3)])
    hi = np.clip(np.searchsorted(t, grid, side="left"), 0, t.size - 1)
    lo = np.clip(hi - 1, 0, t.size - 1)
    lo = np.where(t[hi] == grid, hi, lo)  # exactly on a sample: no bracket needed
    ok = (grid >= t[0]) & (grid <= t[-1]) & (t[hi] - t[lo] <= max_gap)
    vel = np.zeros_like(pos)
    vel[1:-1] = (pos[2:] - pos[:-2]) / (2.0 * h)
    ok_v = np.zeros_like(ok)
    ok_v[1:-1] = ok[2:] & ok[:-2] & ok[1:-1]
    return vel, ok_v

"""The measured-run format: the project's one data contract.

A run is a folder; every simulation writes one and every analysis reads one::

    run.yaml    RunMeta (Drake typed YAML): robot, period, experiment, controller gains, ...
    axis.csv    t, q_ref_1..n, qd_ref_1..n, tau_ff_1..n, q_1..n, tau_1..n   (SI units)
                [kp_1..n, kv_1..n, ki_1..n]   when gains are scheduled while running
                [any extra columns, e.g. q_link_1..n, qd_1..n]   kept and round-tripped
    camera.csv  optional: t, x, y, z (m, robot base frame as registered, the camera's own
                clock; x, y, z empty where the LEDs were lost) [extra columns]

q is the encoder position converted to the arm side, tau the motor torque command on the arm
side; n = run.yaml num_joints. CSV cells hold repr-exact floats, so write then read gives the
same float64 arrays bit for bit; an empty cell is NaN.

A folder is written whole or not at all: the files go into a hidden sibling folder which is
renamed into place, and run.yaml is written last so a folder left by a crash is never taken
for a run.
"""

import dataclasses as dc
import os
import re
import shutil
import tempfile
import uuid
from pathlib import Path

import numpy as np

from cornerlab.runs.atomic import write_text_atomic
from cornerlab.runs.validation import (
    AXIS_CSV,
    CAMERA_CSV,
    GAIN_PREFIXES,
    RUN_FILES,
    RUN_YAML,
    RunFormatError,
    joint_columns,
    validate_run,
)

IRB1600_PERIOD = 0.004032  # s, the IRB 1600 external-control sample period (thesis sec. 4.1.2)

# Column names go unquoted into the CSV header, so keep them to identifiers.
_COLUMN_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


@dc.dataclass
class RunMeta:
    """run.yaml: everything about a run that is not a sampled signal."""

    robot: str = ""
    robot_model: str = ""  # path or name of the robot parameter file (models/), may be ""
    period: float = IRB1600_PERIOD  # s, nominal sample period of axis.csv
    experiment: str = ""
    controller: str = ""
    num_joints: int = 6
    # "kp", "kv", "ki" -> one value per joint; may be empty when axis.csv has gain columns.
    gains: dict[str, list[float]] = dc.field(default_factory=dict)
    gain_units: str = ""  # free text, e.g. "kp 1/s^2, kv 1/s, ki 1/s^3 (inverse dynamics)"
    tool_offset: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])  # m, flange
    camera_period: float = 0.0  # s, nominal camera sample period, 0 = unknown / no camera
    camera_latency: float = 0.0  # s, known camera latency, 0 = unknown
    complete: bool = True  # False when the run stopped early (see stop_reason)
    stop_reason: str = ""
    notes: str = ""
    extra: dict[str, str] = dc.field(default_factory=dict)  # free metadata


@dc.dataclass(eq=False)
class Run:
    """One run in memory. ``axis``/``camera`` map column name -> 1-D float array, in file order."""

    meta: RunMeta
    axis: dict[str, np.ndarray]
    camera: "dict[str, np.ndarray] | None" = None
    warnings: list[str] = dc.field(default_factory=list)  # filled by read_run

    @property
    def num_joints(self) -> int:
        return self.meta.num_joints

    @property
    def t(self) -> np.ndarray:
        return self.axis["t"]

    def matrix(self, prefix: str) -> "np.ndarray | None":
        """(N, n) array of columns ``prefix_1 .. prefix_n`` ("q", "q_ref", "kp", ...), or None
        when none of them exists."""
        cols = joint_columns(prefix, self.num_joints)
        present = [c in self.axis for c in cols]
        if not any(present):
            return None
        if not all(present):
            absent = [c for c, p in zip(cols, present, strict=True) if not p]
            raise ValueError(f"axis columns {prefix}_*: missing {', '.join(absent)}")
        return np.column_stack([self.axis[c] for c in cols])

    @property
    def has_gain_columns(self) -> bool:
        return any(c in self.axis for p in GAIN_PREFIXES for c in joint_columns(p, self.num_joints))

    def gain(self, name: str) -> "np.ndarray | None":
        """(N, n) gain ``name`` ("kp", "kv", "ki") per sample: the columns if scheduled, else
        run.yaml's constant gains repeated; None if the run records neither."""
        if name not in GAIN_PREFIXES:
            raise ValueError(f"unknown gain {name!r}, expected one of {GAIN_PREFIXES}")
        per_sample = self.matrix(name)
        if per_sample is not None:
            return per_sample
        if name in self.meta.gains:
            return np.tile(np.asarray(self.meta.gains[name], dtype=float), (self.t.size, 1))
        return None

    @property
    def camera_xyz(self) -> "np.ndarray | None":
        """(M, 3) camera positions, NaN rows where the LEDs were lost."""
        if self.camera is None:
            return None
        return np.column_stack([self.camera[c] for c in "xyz"])


def axis_from_matrices(t, channels: dict) -> dict[str, np.ndarray]:
    """Build axis columns: ``t`` first, then each (N, n) channel as name_1..name_n and each
    (N,) channel under its own name, e.g. ``axis_from_matrices(t, {"q_ref": Q, ...})``."""
    axis = {"t": np.asarray(t, dtype=np.float64)}
    for name, values in channels.items():
        arr = np.asarray(values, dtype=np.float64)
        if arr.ndim == 1:
            axis[name] = arr
        elif arr.ndim == 2:
            for j in range(arr.shape[1]):
                axis[f"{name}_{j + 1}"] = arr[:, j].copy()
        else:
            raise ValueError(f"channel {name}: expected (N,) or (N, n), got shape {arr.shape}")
    return axis


# ---------------------------------------------------------------------------------------------
# writing


def write_run(run: Run, directory, *, overwrite: bool = False, validate: bool = True) -> list[str]:
    """Write ``run`` as the folder ``directory``; return the validation warnings.

    The run is validated first (``validate=False`` skips that, for tests and salvage). An
    existing run folder is replaced only with ``overwrite=True``; a path that is not a run
    folder (a file, or a folder holding anything besides run.yaml/axis.csv/camera.csv) is
    never touched. An empty folder counts as free.
    """
    directory = Path(os.path.abspath(directory))
    meta = _plain_meta(run.meta)
    axis = _float_columns(run.axis, AXIS_CSV)
    camera = None if run.camera is None else _float_columns(run.camera, CAMERA_CSV)
    warnings = validate_run(Run(meta, axis, camera), directory) if validate else []
    _check_target(directory, overwrite)

    from pydrake.common.yaml import yaml_dump_typed

    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=directory.parent, prefix=f".{directory.name}.", suffix=".tmp"))
    try:
        write_text_atomic(tmp / AXIS_CSV, format_csv(axis))
        if camera is not None:
            write_text_atomic(tmp / CAMERA_CSV, format_csv(camera))
        # run.yaml last: a folder left without it by a crash is never read as a run.
        write_text_atomic(tmp / RUN_YAML, yaml_dump_typed(meta))
        _fsync_dir(tmp)
        _move_into_place(tmp, directory)
    except BaseException:
        _discard_folder(tmp)
        raise
    return warnings


def format_csv(columns: dict[str, np.ndarray]) -> str:
    """Header line, then one line per sample; repr() is the shortest exact float text."""
    names = list(columns)
    lines = [",".join(names)]
    if names:
        table = np.column_stack([columns[c] for c in names])
        # repr(float) never contains "nan" except for NaN itself, which becomes an empty cell.
        lines += [",".join(map(repr, row)).replace("nan", "") for row in table.tolist()]
    return "\n".join(lines) + "\n"


def _plain_meta(meta: RunMeta) -> RunMeta:
    """A copy with plain Python types (numpy scalars/arrays would not dump as YAML)."""
    return dc.replace(
        meta,
        period=float(meta.period),
        num_joints=int(meta.num_joints),
        gains={str(k): [float(v) for v in vals] for k, vals in meta.gains.items()},
        tool_offset=[float(v) for v in meta.tool_offset],
        camera_period=float(meta.camera_period),
        camera_latency=float(meta.camera_latency),
        complete=bool(meta.complete),
        extra={str(k): str(v) for k, v in meta.extra.items()},
    )


def _float_columns(columns: dict, where: str) -> dict[str, np.ndarray]:
    out = {}
    for name, values in columns.items():
        if not isinstance(name, str) or not _COLUMN_NAME.fullmatch(name):
            raise RunFormatError(
                f"{where} column {name!r}: names must be letters, digits and _ (start a letter)"
            )
        arr = np.asarray(values, dtype=np.float64)
        if arr.ndim != 1:
            raise RunFormatError(f"{where} column {name}: expected a 1-D array, got {arr.shape}")
        out[name] = arr
    lengths = {a.size for a in out.values()}
    if len(lengths) > 1:
        detail = ", ".join(f"{c} ({a.size})" for c, a in out.items())
        raise RunFormatError(f"{where}: columns differ in length: {detail}")
    return out


def _check_target(directory: Path, overwrite: bool) -> None:
    if not os.path.lexists(directory):
        return
    if directory.is_symlink() or not directory.is_dir():
        raise FileExistsError(f"{directory} exists and is not a run folder; not touching it")
    entries = sorted(p.name for p in directory.iterdir())
    if not entries:
        return
    foreign = [e for e in entries if e not in RUN_FILES]
    if foreign or RUN_YAML not in entries:
        raise FileExistsError(
            f"{directory} is not a run folder (it holds {', '.join(foreign or entries)}); "
            "not touching it"
        )
    if not overwrite:
        raise FileExistsError(f"{directory} already holds a run; pass overwrite=True to replace it")


def _move_into_place(tmp: Path, directory: Path) -> None:
    if os.path.lexists(directory):
        # Swap via a hidden name: readers see the old run, then (briefly) nothing, then the new.
        old = directory.with_name(f".{directory.name}.old-{uuid.uuid4().hex}")
        os.rename(directory, old)
        try:
            os.rename(tmp, directory)
        except BaseException:
            os.rename(old, directory)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, directory)  # fails rather than merge if someone created it meanwhile
    _fsync_dir(directory.parent)


def _discard_folder(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)


def _fsync_dir(path: Path) -> None:
    """Make renames/new entries durable; not every platform can open a directory."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# ---------------------------------------------------------------------------------------------
# reading


def read_run(directory, *, validate: bool = True) -> Run:
    """Read the run folder ``directory`` (read-only). With ``validate`` (default) the contract
    is checked (``RunFormatError`` on violations) and warnings land in ``Run.warnings``.
    Unreadable files raise ``RunFormatError`` either way."""
    folder = Path(directory)
    if not folder.is_dir():
        raise RunFormatError(f"{folder}: no such run folder")
    for name in (RUN_YAML, AXIS_CSV):
        if not (folder / name).is_file():
            raise RunFormatError(f"{folder / name}: missing; a run folder needs {name}")
    meta = _read_meta(folder / RUN_YAML)
    axis = parse_csv(_read_text(folder / AXIS_CSV), str(folder / AXIS_CSV))
    camera_path = folder / CAMERA_CSV
    camera = parse_csv(_read_text(camera_path), str(camera_path)) if camera_path.exists() else None
    run = Run(meta, axis, camera)
    if validate:
        run.warnings = validate_run(run, folder)
    return run


def parse_csv(text: str, where: str) -> dict[str, np.ndarray]:
    """Columns of a header-plus-numbers CSV; empty cells are NaN. ``where`` names the file in
    errors, which give the 1-based data row (row 1 = the line after the header)."""
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise RunFormatError(f"{where}: empty file, expected a header line")
    header = [c.strip() for c in lines[0].split(",")]
    seen = set()
    for i, name in enumerate(header, start=1):
        if not _COLUMN_NAME.fullmatch(name):
            raise RunFormatError(f"{where} header, column {i}: {name!r} is not a column name")
        if name in seen:
            raise RunFormatError(f"{where} header, column {i}: {name} appears twice")
        seen.add(name)
    width = len(header)
    cells: list[str] = []
    for row, line in enumerate(lines[1:], start=1):
        parts = line.split(",")
        if len(parts) != width:
            raise RunFormatError(
                f"{where} row {row} (line {row + 1}): {len(parts)} cells, the header has {width}"
            )
        cells += parts
    cells = [c.strip() or "nan" for c in cells]
    try:
        table = np.array(cells, dtype=np.float64)
    except ValueError:
        for i, cell in enumerate(cells):
            try:
                float(cell)
            except ValueError:
                raise RunFormatError(
                    f"{where} column {header[i % width]} row {i // width + 1}: "
                    f"{cell!r} is not a number"
                ) from None
        raise
    table = table.reshape(len(lines) - 1, width)
    return {name: table[:, j].copy() for j, name in enumerate(header)}


def _read_text(path: Path) -> str:
    try:
        return path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise RunFormatError(f"{path}: not UTF-8 text ({e})") from None


def _read_meta(path: Path) -> RunMeta:
    from pydrake.common.yaml import yaml_load, yaml_load_typed

    text = _read_text(path)
    try:
        raw = yaml_load(data=text) if text.strip() else None
        if not isinstance(raw, dict):
            raise RunFormatError(f"{path}: expected a YAML mapping of run metadata")
        # Without an explicit period a run would silently get the IRB 1600's.
        if "period" not in raw:
            raise RunFormatError(f"{path}: missing key period (s, the sample period of axis.csv)")
        return yaml_load_typed(schema=RunMeta, data=text)
    except RunFormatError:
        raise
    except Exception as e:  # Drake reports schema mismatches as RuntimeError/ValueError/...
        raise RunFormatError(f"{path}: {e}") from None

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
import functools
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from cornerlab.runs.atomic import replace_folder, write_text_atomic
from cornerlab.runs.contract import (  # noqa: F401 - Run, RunMeta, ... re-exported
    AXIS_CSV,
    CAMERA_CSV,
    IRB1600_PERIOD,
    RUN_FILES,
    RUN_YAML,
    Run,
    RunFormatError,
    RunMeta,
)
from cornerlab.runs.guarded_read import (
    MAX_TABLE_BYTES,
    InputFileError,
    check_regular_file,
    load_typed,
    load_yaml_text,
    read_text,
)
from cornerlab.runs.validation import validate_run

# Column names go unquoted into the CSV header, so keep them to identifiers.
_COLUMN_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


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
        camera_clock=str(meta.camera_clock),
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
    replace_folder(tmp, directory)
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
    is checked (``RunFormatError`` on violations, plausibility against the run's robot model
    included) and warnings land in ``Run.warnings``. Unreadable files (missing, not regular
    files, too large, not UTF-8) raise ``RunFormatError`` either way."""
    folder = Path(directory)
    if not folder.is_dir():
        raise RunFormatError(f"{folder}: no such run folder")
    meta = _read_meta(folder / RUN_YAML)
    axis = parse_csv(_read_text(folder / AXIS_CSV), str(folder / AXIS_CSV))
    camera_path = folder / CAMERA_CSV
    camera = None
    if os.path.lexists(camera_path):  # a dangling link is an error, not "no camera"
        camera = parse_csv(_read_text(camera_path), str(camera_path))
    run = Run(meta, axis, camera)
    robot = None
    if meta.robot_model:
        run.model_path = resolve_run_model(meta.robot_model, folder)
        if validate:
            robot = _load_run_robot(run.model_path, folder / RUN_YAML)
    if validate:
        run.warnings = validate_run(run, folder, robot=robot)
    return run


def resolve_run_model(robot_model: str, folder) -> Path:
    """run.yaml's ``robot_model``: a name of a file in models/ (``irb1600``), or a path
    relative to the run folder that stays inside it. Anything else is a ``RunFormatError``."""
    from cornerlab.models.robot_params import MODELS_DIR

    where = f"{Path(folder) / RUN_YAML} key robot_model"
    if _MODEL_NAME.fullmatch(robot_model):
        for candidate in (MODELS_DIR / robot_model, MODELS_DIR / f"{robot_model}.yaml"):
            if candidate.is_file():
                return candidate
    rel = Path(robot_model)
    root = Path(os.path.realpath(folder))
    target = Path(os.path.realpath(root / rel))
    if rel.is_absolute() or (target != root and root not in target.parents):
        raise RunFormatError(
            f"{where}: {robot_model!r} is neither a model name from models/ "
            f"({', '.join(sorted(p.stem for p in MODELS_DIR.glob('*.yaml')))}) nor a path "
            "inside the run folder"
        )
    try:
        return check_regular_file(root / rel, "robot model file")
    except InputFileError as e:
        raise RunFormatError(f"{where}: {e}") from None


# A model name: a file stem in models/, no path separators.
_MODEL_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def _load_run_robot(path: Path, where: Path):
    """The run's robot model (only its limits are used), cached per file version."""
    try:
        st = os.stat(path)
        return _cached_robot(os.path.realpath(path), st.st_mtime_ns, st.st_size)
    except (ValueError, OSError) as e:
        raise RunFormatError(f"{where} key robot_model: {e}") from None


@functools.lru_cache(maxsize=16)
def _cached_robot(path: str, mtime_ns: int, size: int):
    from cornerlab.models.robot_params import load_robot

    return load_robot(path)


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
    if "_" in text[len(lines[0]):]:  # float() reads "1_5" as 15
        i = next(i for i, c in enumerate(cells) if "_" in c)
        raise RunFormatError(
            f"{where} column {header[i % width]} row {i // width + 1}: {cells[i]!r} is not a "
            "number (no '_' in numbers)"
        )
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
        return read_text(path, "run file", MAX_TABLE_BYTES)
    except InputFileError as e:
        raise RunFormatError(str(e)) from None


def _read_meta(path: Path) -> RunMeta:
    text = _read_text(path)
    try:
        raw = load_yaml_text(text, str(path))
        if not isinstance(raw, dict):
            raise RunFormatError(f"{path}: expected a YAML mapping of run metadata")
        # Without an explicit period a run would silently get the IRB 1600's.
        if "period" not in raw:
            raise RunFormatError(f"{path}: missing key period (s, the sample period of axis.csv)")
        return load_typed(RunMeta, text=text, where=str(path))
    except RunFormatError:
        raise
    except InputFileError as e:
        raise RunFormatError(str(e)) from None

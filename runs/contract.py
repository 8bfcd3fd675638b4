"""The measured-run contract's vocabulary: file and column names, ``RunMeta``, ``Run`` and
``RunFormatError``.

``validation`` (the rules) and ``run_format`` (reading and writing) both build on this
module, which imports neither of them.
"""

import dataclasses as dc
from pathlib import Path

import numpy as np

from cornerlab.runs.guarded_read import InputFileError

IRB1600_PERIOD = 0.004032  # s, the IRB 1600 external-control sample period (thesis sec. 4.1.2)

RUN_YAML = "run.yaml"
AXIS_CSV = "axis.csv"
CAMERA_CSV = "camera.csv"
RUN_FILES = (RUN_YAML, AXIS_CSV, CAMERA_CSV)

# Per-joint column groups of axis.csv: <prefix>_1 .. <prefix>_n.
REQUIRED_AXIS_PREFIXES = ("q_ref", "qd_ref", "tau_ff", "q", "tau")
GAIN_PREFIXES = ("kp", "kv", "ki")
CAMERA_COLUMNS = ("t", "x", "y", "z")
CAMERA_CLOCKS = ("own", "shared")  # RunMeta.camera_clock

PERIOD_TOLERANCE = 0.01  # relative: median step vs run.yaml period
STEP_DEVIATION_WARN = 0.5  # relative: a step this far off the period is counted in a warning
MAX_STEP_PERIODS = 3.0  # a step longer than this many periods is a hole in the log: error
# Joint angles above this look like degrees. 2*pi + 0.5 = 6.78 rad would be too tight: the
# IRB 1600 axis 6 legally turns +-6.9813 rad (thesis Table 2.2), so the threshold sits above.
MAX_ANGLE_RAD = 7.5
MAX_JOINT_SPEED = 30.0  # rad/s; the IRB 1600's fastest axis does 8 rad/s
MAX_CAMERA_COORD = 20.0  # m; the robot reaches 1.2 m, so beyond this it is millimetres


class RunFormatError(InputFileError):
    """A run folder breaks the contract. ``problems`` lists every finding, one per line."""

    def __init__(self, problems: "list[str] | str"):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("\n".join(self.problems))


def joint_columns(prefix: str, num_joints: int) -> list[str]:
    """``prefix_1 .. prefix_n``: the column names of one per-joint channel."""
    return [f"{prefix}_{j}" for j in range(1, num_joints + 1)]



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
    # Whose clock camera.csv's t is on: "own" (the camera's: its offset from the axis
    # clock is estimated from the motion, and absorbs any latency) or "shared" (the axis
    # computer's: the sample stamped t saw the tool at t - camera_latency, e.g. a camera
    # triggered by the controller; then a lead of the tool over the encoders is the
    # encoders' own dead time, catalog entry encoder_delay).
    camera_clock: str = "own"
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
    # run.yaml's robot_model resolved by read_run (a file in models/ or inside the run
    # folder); None when the run names no model or was built in memory.
    model_path: "Path | None" = None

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

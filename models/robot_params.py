"""Robot parameter sets: the typed schema behind every file in models/.

A robot is described by its standard Denavit-Hartenberg table (thesis eq 3.1,
A_i = Rot_z(theta_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i) with
theta_i = sign_i * q_i + theta_offset_i + zero_offset_i), one rigid link per
joint, a drive per joint (gear ratio, rotor inertia, torque limit), a tool and,
optionally, the joints' friction (the robot's truth: systems/robot_friction.py).
Everything is SI and expressed in the link's own DH frame, so a variant robot
(other link lengths, joint zero offsets, masses, payload, tool) is a YAML file,
never hand-edited XML. Loaded and saved with Drake's typed YAML.
"""


import copy
import dataclasses as dc
import math
from pathlib import Path

from cornerlab.models.effects import RobotEffects

MODELS_DIR = Path(__file__).resolve().parent


@dc.dataclass
class JointParams:
    """One revolute joint: its DH row, limits and drive."""

    name: str = ""
    d: float = 0.0  # m
    a: float = 0.0  # m
    alpha: float = 0.0  # rad
    theta_offset: float = 0.0  # rad, the DH zero configuration (e.g. -pi/2 on joint 2)
    sign: float = 1.0  # +1 or -1: direction of q relative to theta
    zero_offset: float = 0.0  # rad, encoder zero error (0 for the nominal robot)
    position_limits: list[float] = dc.field(default_factory=lambda: [-3.14, 3.14])  # rad
    velocity_limit: float = 1.0  # rad/s, symmetric
    torque_limit: float = 100.0  # N m, joint side
    gear_ratio: float = 100.0  # motor turns per joint turn
    rotor_inertia: float = 1e-4  # kg m^2, motor side


@dc.dataclass
class LinkParams:
    """The rigid body moved by the joint of the same index, in its DH frame."""

    name: str = ""
    mass: float = 1.0  # kg
    com: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])  # m
    # Rotational inertia about the centre of mass, DH-frame axes, kg m^2:
    # [Ixx, Iyy, Izz, Ixy, Ixz, Iyz].
    inertia: list[float] = dc.field(default_factory=lambda: [1e-3, 1e-3, 1e-3, 0.0, 0.0, 0.0])


@dc.dataclass
class ToolParams:
    """The tool on the flange (last DH frame), e.g. the 3-D printed LED tracker."""

    name: str = "tool"
    mass: float = 0.0  # kg
    com: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])  # m, flange frame
    inertia: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    tracked_point: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])  # flange frame
    leds: list[list[float]] = dc.field(default_factory=list)  # LED positions, flange frame


@dc.dataclass
class JointFriction:
    """Joint-side friction torque of one joint, direction dependent (N m, rad/s).

    Per direction s (pos: v > 0, neg: v < 0; levels are magnitudes, >= 0):
        f_s(v) = [Fc_s + (Fs_s - Fc_s) exp(-(v / vs_s)^2)] tanh(v / v_eps) + b_s v,
    blended smoothly across v = 0 (systems/robot_friction.py, `friction_torque`).

    presliding_displacement x_p > 0 adds pre-sliding: the torque relaxes towards that map
    over a displacement x_p instead of following it at once (a Dahl-type bristle, thesis
    sec 4.1's "stick" region): dF/dq = (f(v) - F) / x_p along the motion. 0: the map.
    """

    coulomb_pos: float = 0.0  # N m, Coulomb level Fc for v > 0
    coulomb_neg: float = 0.0  # N m, magnitude for v < 0
    static_pos: float = 0.0  # N m, Stribeck (breakaway) level Fs as v -> 0+
    static_neg: float = 0.0  # N m, magnitude as v -> 0-
    stribeck_velocity_pos: float = 0.1  # rad/s, vs: width of the Stribeck bump
    stribeck_velocity_neg: float = 0.1  # rad/s
    viscous_pos: float = 0.0  # N m s/rad
    viscous_neg: float = 0.0  # N m s/rad
    smoothing_velocity: float = 0.005  # rad/s, v_eps: tanh width of the zero crossing
    presliding_displacement: float = 0.0  # rad, x_p: 0 = no pre-sliding (the map at once)

    LEVELS = ("coulomb_pos", "coulomb_neg", "static_pos", "static_neg", "viscous_pos",
              "viscous_neg")
    VELOCITIES = ("stribeck_velocity_pos", "stribeck_velocity_neg", "smoothing_velocity")


@dc.dataclass
class RobotParams:
    """A whole serial robot."""

    name: str = "robot"
    joints: list[JointParams] = dc.field(default_factory=list)
    links: list[LinkParams] = dc.field(default_factory=list)
    tool: ToolParams = dc.field(default_factory=ToolParams)
    base_mass: float = 0.0  # kg, welded to the world: no dynamic effect, kept for the record
    # Pose of the base (DH frame 0) in the world: X_WB = Trans(base_xyz) Rot(base_rpy), with
    # Drake's roll-pitch-yaw R = Rz(yaw) Ry(pitch) Rx(roll). Zero for a floor-mounted arm
    # whose DH frame 0 has z up (the IRB 1600); the KUKA KR300's DH table is written for a
    # base rotated by pi about x (models/kr300.yaml).
    base_xyz: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])  # m
    base_rpy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])  # rad
    gravity: float = 9.81  # m/s^2, along -z of the world frame
    # Index (0-based) of the DH frame whose origin is the wrist centre
    # (the point the 3-DOF model of thesis sections 4.2 and 5.3 positions).
    wrist_center_frame: int = 4
    # One entry per joint, or empty for a frictionless robot. The robot's truth: the
    # controllers never read it (they use an identified friction map, if any).
    friction: list[JointFriction] = dc.field(default_factory=list)
    # What a real robot has and the nominal model lacks (transmissions, balancer torques,
    # drive and camera deviations): models/effects.py. Empty for the nominal robot.
    effects: RobotEffects = dc.field(default_factory=RobotEffects)
    notes: str = ""

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    def validate(self) -> None:
        """Raise ValueError naming the field when the parameter set is inconsistent."""
        if not self.joints:
            raise ValueError(f"robot {self.name!r}: no joints")
        if len(self.links) != len(self.joints):
            raise ValueError(
                f"robot {self.name!r}: {len(self.joints)} joints but {len(self.links)} links"
            )
        for i, j in enumerate(self.joints, start=1):
            lo, hi = j.position_limits
            if not lo < hi:
                raise ValueError(f"joint {i} ({j.name}): position_limits {lo} >= {hi}")
            if j.sign not in (1.0, -1.0):
                raise ValueError(f"joint {i} ({j.name}): sign must be +1 or -1, got {j.sign}")
            for field in ("velocity_limit", "torque_limit", "gear_ratio"):
                if getattr(j, field) <= 0:
                    raise ValueError(f"joint {i} ({j.name}): {field} must be > 0")
            if j.rotor_inertia < 0:
                raise ValueError(f"joint {i} ({j.name}): rotor_inertia must be >= 0")
        for i, link in enumerate(self.links, start=1):
            if link.mass <= 0:
                raise ValueError(f"link {i} ({link.name}): mass must be > 0")
            if len(link.com) != 3 or len(link.inertia) != 6:
                raise ValueError(f"link {i} ({link.name}): com needs 3 and inertia 6 numbers")
        for field in ("base_xyz", "base_rpy"):
            values = getattr(self, field)
            if len(values) != 3 or not all(math.isfinite(v) for v in values):
                raise ValueError(f"robot {self.name!r}: {field} needs 3 finite numbers, "
                                 f"got {values}")
        if not 0 < self.wrist_center_frame <= self.num_joints:
            raise ValueError(f"wrist_center_frame {self.wrist_center_frame} out of range")
        self._validate_friction()

    def _validate_friction(self) -> None:
        if not self.friction:
            return
        if len(self.friction) != self.num_joints:
            raise ValueError(f"robot {self.name!r}: friction has {len(self.friction)} entries "
                             f"for {self.num_joints} joints (give one per joint, or none)")
        for i, (j, f) in enumerate(zip(self.joints, self.friction, strict=True), start=1):
            for field in JointFriction.LEVELS:
                value = getattr(f, field)
                if not (math.isfinite(value) and value >= 0):
                    raise ValueError(f"joint {i} ({j.name}) friction: {field} must be a finite "
                                     f"number >= 0, got {value}")
            for field in JointFriction.VELOCITIES:
                value = getattr(f, field)
                if not (math.isfinite(value) and value > 0):
                    raise ValueError(f"joint {i} ({j.name}) friction: {field} must be > 0 "
                                     f"rad/s, got {value}")
            x_p = f.presliding_displacement
            if not (math.isfinite(x_p) and 0 <= x_p <= 0.01):
                raise ValueError(f"joint {i} ({j.name}) friction: presliding_displacement must "
                                 f"be in [0, 0.01] rad, got {x_p}")

    def copy(self) -> "RobotParams":
        return copy.deepcopy(self)


def load_robot(path: str | Path) -> "RobotParams":
    """Load a robot parameter file (a path, or a name of a file in models/), through the
    guarded reader (runs/guarded_read.py): errors name the file and the key."""
    from cornerlab.runs.guarded_read import load_typed

    path = resolve_model_path(path)
    params = load_typed(RobotParams, path=path, what="robot parameter file")
    try:
        params.validate()
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    return params


def save_robot(params: RobotParams, path: str | Path) -> None:
    from pydrake.common.yaml import yaml_dump_typed

    from cornerlab.runs.atomic import write_text_atomic

    write_text_atomic(Path(path), yaml_dump_typed(params))


def resolve_model_path(path: str | Path) -> Path:
    """A parameter file by path, or by bare name (``irb1600``) from models/."""
    p = Path(path)
    if p.exists():
        return p
    for candidate in (MODELS_DIR / p, MODELS_DIR / f"{p}.yaml"):
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f"no robot parameter file {str(path)!r} (looked in . and {MODELS_DIR})")


def default_robot() -> "RobotParams":
    """The nominal ABB IRB 1600-6/1.2 of the thesis."""
    return load_robot(MODELS_DIR / "irb1600.yaml")

"""Rigid-body dynamics of the robot from its MultibodyPlant (thesis eq 3.54).

Sign convention (thesis eq 3.54, every term on the LEFT side):

    M(q) qdd + C(q, qd) qd + G(q) = tau

* ``mass_matrix(q)`` = M(q), including the reflected rotor inertia N^2 J_m of every
  drive on its diagonal (Drake keeps it in the plant's M, its inverse dynamics and its
  kinetic energy).
* ``bias(q, v)`` = C(q, v) v, Drake's ``CalcBiasTerm`` (Coriolis and centrifugal terms
  only, no gravity).
* ``gravity(q)`` = G(q) = -``CalcGravityGeneralizedForces`` = dV/dq, V the potential
  energy.
* ``inverse_dynamics(q, v, vdot)`` = M vdot + C v + G, Drake's ``CalcInverseDynamics``
  with gravity as the only applied force (no contact, no external wrench, no
  friction: the joints carry no damping).

tau is the joint-side torque (N m), q in rad, v in rad/s.

The 3-DOF arm of thesis sections 4.2 and 5.3 (joints 1-3, the wrist locked) is a plant
of its own: ``make_arm3_plant(params, q456)`` welds joints 4-6 at q456 (``add_robot``
only builds revolute joints, so the bodies are added here with the same frame
conventions). ``arm3(params, q456)`` wraps it with ``M3 / C3v / G3``.

Each wrapper owns one reusable plant context: cheap per call, not thread-safe.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from cornerlab.models.robot_params import RobotParams
from cornerlab.models.robot_plant import (
    RobotModel,
)


@dc.dataclass
class Arm3Model:
    """A finalized 3-DOF plant: joints 1-3 revolute, joints 4-6 welded at ``q456``."""

    plant: object  # MultibodyPlant_[float]
    params: RobotParams
    q456: np.ndarray
    instance: object
    joints: list  # the three RevoluteJoints
    actuators: list
    bodies: list  # body i carries DH frame i (bodies[0] is the base), all 6 links
    base_frame: object
    flange_frame: object
    wrist_center_frame: object
    tool_frame: object

    @property
    def nq(self) -> int:
        return 3


class RobotDynamics:
    """M, C v, G, inverse dynamics and potential energy of a finalized robot plant.

    ``model`` is a RobotModel (``make_robot_plant``) or an Arm3Model; its joints must
    own positions/velocities 0..n-1 in joint order (checked).
    """

    def __init__(self, model: RobotModel | Arm3Model):
        from pydrake.multibody.tree import MultibodyForces

        self.model = model
        self.plant = model.plant
        self.n = self.plant.num_velocities()
        if self.plant.num_positions() != self.n or len(model.joints) != self.n:
            raise ValueError(
                f"RobotDynamics: plant has {self.plant.num_positions()} positions, "
                f"{self.n} velocities and {len(model.joints)} joints; expected one "
                "revolute joint per coordinate"
            )
        for i, joint in enumerate(model.joints):
            if joint.position_start() != i or joint.velocity_start() != i:
                raise ValueError(
                    f"RobotDynamics: joint {i + 1} ({joint.name()}) owns position "
                    f"{joint.position_start()}, velocity {joint.velocity_start()}; expected {i}"
                )
        self._context = self.plant.CreateDefaultContext()
        self._forces = MultibodyForces(self.plant)

    @classmethod
    def from_params(cls, params: RobotParams | None = None) -> RobotDynamics:
        """The full (6-DOF) robot; ``None`` means the nominal IRB 1600."""
        from cornerlab.models.robot_params import default_robot
        from cornerlab.models.robot_plant import make_robot_plant

        return cls(make_robot_plant(params if params is not None else default_robot()))

    @property
    def reflected_inertia(self) -> np.ndarray:
        """N^2 J_m per joint (kg m^2, joint side), as the plant holds it."""
        return np.array([a.default_reflected_inertia() for a in self.model.actuators])

    def _vector(self, x, what: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f"{what}: expected shape ({self.n},), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{what}: non-finite entry at index {np.flatnonzero(~np.isfinite(x))}")
        return x

    def _set(self, q, v=None) -> None:
        self.plant.SetPositions(self._context, self._vector(q, "q"))
        v = np.zeros(self.n) if v is None else self._vector(v, "v")
        self.plant.SetVelocities(self._context, v)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) of eq 3.54, (n, n), reflected rotor inertia included."""
        self._set(q)
        return self.plant.CalcMassMatrix(self._context)

    def bias(self, q, v) -> np.ndarray:
        """C(q, v) v of eq 3.54 (left side), (n,)."""
        self._set(q, v)
        return self.plant.CalcBiasTerm(self._context)

    def gravity(self, q) -> np.ndarray:
        """G(q) of eq 3.54 (left side): the torque that holds the arm still, (n,)."""
        self._set(q)
        return -self.plant.CalcGravityGeneralizedForces(self._context)

    def inverse_dynamics(self, q, v, vdot) -> np.ndarray:
        """tau = M vdot + C v + G (eq 3.54) for gravity as the only applied force, (n,)."""
        self._set(q, v)
        vdot = self._vector(vdot, "vdot")
        # Gravity enters as body spatial forces through the force elements; the rest of
        # the applied forces stay zero.
        self._forces.SetZero()
        self.plant.CalcForceElementsContribution(self._context, self._forces)
        return self.plant.CalcInverseDynamics(self._context, vdot, self._forces)

    def potential_energy(self, q) -> float:
        """Gravitational potential energy V(q) (J); G = dV/dq."""
        self._set(q)
        return float(self.plant.CalcPotentialEnergy(self._context))

    def kinetic_energy(self, q, v) -> float:
        """Drake's kinetic energy (J), rotor energy 0.5 N^2 J_m v_i^2 included."""
        self._set(q, v)
        return float(self.plant.CalcKineticEnergy(self._context))


class Arm3Dynamics(RobotDynamics):
    """The 3-DOF arm (joints 1-3, wrist locked at ``q456``) with the thesis' names."""

    @property
    def q456(self) -> np.ndarray:
        return self.model.q456

    def M3(self, q123) -> np.ndarray:
        return self.mass_matrix(q123)

    def C3v(self, q123, qd123) -> np.ndarray:
        return self.bias(q123, qd123)

    def G3(self, q123) -> np.ndarray:
        return self.gravity(q123)


def add_arm3(plant, params: RobotParams, q456, name: str = "arm3") -> Arm3Model:
    """Add the robot to an un-finalized plant with joints 4..n welded at ``q456``.

    Same frames as ``models.robot_plant.add_robot``: body i carries DH frame i, joint i
    connects Rot_z(theta_offset + zero_offset) on body i-1 to
    (Trans_z(d) Trans_x(a) Rot_x(alpha))^-1 on body i. A welded joint fixes the
    rotation between those two frames at Rot_z(sign * q_i). Drives exist on joints 1-3
    only (a locked joint's rotor does not move).
    """
    from cornerlab.models.robot_plant import add_robot

    params.validate()
    n = params.num_joints
    if n < 3:
        raise ValueError(f"add_arm3: robot {params.name!r} has {n} joints, needs at least 3")
    q456 = np.asarray(q456, dtype=float).reshape(-1)
    if q456.shape != (n - 3,) or not np.all(np.isfinite(q456)):
        raise ValueError(f"add_arm3: q456 must be {n - 3} finite angles (rad), got {q456}")
    for k, qk in enumerate(q456, start=4):
        lo, hi = params.joints[k - 1].position_limits
        if not lo <= qk <= hi:
            raise ValueError(f"add_arm3: q{k} = {qk} outside joint {k} limits [{lo}, {hi}]")
    model = add_robot(plant, params, name, locked={k: qk for k, qk in enumerate(q456, start=4)})
    return Arm3Model(
        plant=plant,
        params=params,
        q456=q456.copy(),
        instance=model.instance,
        joints=model.joints,
        actuators=model.actuators,
        bodies=model.bodies,
        base_frame=model.base_frame,
        flange_frame=model.flange_frame,
        wrist_center_frame=model.wrist_center_frame,
        tool_frame=model.tool_frame,
    )


def make_arm3_plant(params: RobotParams, q456=(0.0, 0.0, 0.0), time_step: float = 0.0) -> Arm3Model:
    """A standalone finalized 3-DOF plant, wrist joints welded at ``q456`` (rad)."""
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(time_step)
    model = add_arm3(plant, params, q456)
    plant.Finalize()
    return model


def arm3(params: RobotParams | None = None, q456=(0.0, 0.0, 0.0)) -> Arm3Dynamics:
    """Dynamics (M3, C3v, G3) of the 3-DOF arm; ``None`` means the nominal IRB 1600."""
    from cornerlab.models.robot_params import default_robot

    return Arm3Dynamics(make_arm3_plant(params if params is not None else default_robot(), q456))

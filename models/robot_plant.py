"""Build a MultibodyPlant of a serial robot from its parameter set, with no XML.

Body i carries DH frame i, so the plant's kinematics is exactly the DH product of
thesis eq 3.1 (tests compare the two). Joint i rotates body i about z of DH frame
i-1: its frame on the parent is Rot_z(theta_offset + zero_offset) on body i-1 and its
frame on the child is (Trans_z(d) Trans_x(a) Rot_x(alpha))^-1 on body i, so that
X_{i-1,i}(q) = Rot_z(sign*q + theta_offset + zero_offset) Trans_z(d) Trans_x(a) Rot_x(alpha).
Drives enter through JointActuator gear_ratio / rotor_inertia: reflected rotor
inertia N^2 J_m is part of M(q).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from cornerlab.models.robot_params import RobotParams


@dc.dataclass
class RobotModel:
    """A finalized plant and the handles the rest of cornerlab uses."""

    plant: object  # MultibodyPlant_[float]
    params: RobotParams
    instance: object
    joints: list
    actuators: list
    bodies: list  # body i carries DH frame i (bodies[0] is the base)
    base_frame: object
    flange_frame: object
    wrist_center_frame: object
    tool_frame: object  # the tracked tool point

    @property
    def nq(self) -> int:
        return self.params.num_joints


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Thesis eq 3.3: Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha) as a 4x4 matrix."""
    return dh_transforms(float(theta), d, a, alpha)


def dh_transforms(theta, d: float, a: float, alpha: float) -> np.ndarray:
    """Eq 3.3 for an array of theta: shape theta.shape + (4, 4)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    A = np.zeros(np.shape(theta) + (4, 4))
    A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = sa, ca, d
    A[..., 3, 3] = 1.0
    return A


def base_transform(params: RobotParams) -> np.ndarray:
    """X_WB, the base (DH frame 0) in the world, as a 4x4 matrix (numpy only).

    Trans(base_xyz) Rz(yaw) Ry(pitch) Rx(roll), roll-pitch-yaw = params.base_rpy (Drake's
    RollPitchYaw convention); the identity for the default zero pose.
    """
    roll, pitch, yaw = (float(v) for v in params.base_rpy)
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    X = np.eye(4)
    X[:3, :3] = rz @ ry @ rx
    X[:3, 3] = np.asarray(params.base_xyz, float)
    return X


def _spatial_inertia(mass, com, inertia):
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    ixx, iyy, izz, ixy, ixz, iyz = inertia
    return SpatialInertia.MakeFromCentralInertia(
        mass, np.asarray(com, float), RotationalInertia(ixx, iyy, izz, ixy, ixz, iyz)
    )


def add_robot(plant, params: RobotParams, name: str = "robot", locked=None) -> RobotModel:
    """Add the robot to an un-finalized plant, its base welded to the world at
    ``base_transform(params)`` (the identity unless base_xyz / base_rpy are set).

    ``locked`` ({joint number: q}) welds those joints at a fixed angle (the 3-DOF arm of
    the thesis locks the wrist): no joint, no drive, the same frames.
    """
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.tree import FixedOffsetFrame, RevoluteJoint, WeldJoint

    locked = dict(locked or {})

    params.validate()
    instance = plant.AddModelInstance(name)
    base = plant.AddRigidBody(
        "base", instance, _spatial_inertia(max(params.base_mass, 1e-3), [0, 0, 0.1],
                                           [1e-2, 1e-2, 1e-2, 0, 0, 0])
    )
    plant.WeldFrames(plant.world_frame(), base.body_frame(),
                     RigidTransform(base_transform(params)))
    bodies, joints, actuators = [base], [], []
    for i, (jp, lp) in enumerate(zip(params.joints, params.links, strict=True), start=1):
        body = plant.AddRigidBody(lp.name, instance, _spatial_inertia(lp.mass, lp.com, lp.inertia))
        parent = bodies[-1]
        on_parent = plant.AddFrame(
            FixedOffsetFrame(
                f"{jp.name}_parent",
                parent.body_frame(),
                RigidTransform(RotationMatrix.MakeZRotation(jp.theta_offset + jp.zero_offset)),
            )
        )
        X_child_body = RigidTransform(dh_transform(0.0, jp.d, jp.a, jp.alpha))
        on_child = plant.AddFrame(
            FixedOffsetFrame(f"{jp.name}_child", body.body_frame(), X_child_body.inverse())
        )
        bodies.append(body)
        if i in locked:
            X_locked = RigidTransform(RotationMatrix.MakeZRotation(jp.sign * locked[i]))
            plant.AddJoint(WeldJoint(f"{jp.name}_locked", on_parent, on_child, X_locked))
            continue
        joint = plant.AddJoint(
            RevoluteJoint(jp.name, on_parent, on_child, np.array([0.0, 0.0, jp.sign]))
        )
        joint.set_position_limits([jp.position_limits[0]], [jp.position_limits[1]])
        joint.set_velocity_limits([-jp.velocity_limit], [jp.velocity_limit])
        actuator = plant.AddJointActuator(f"{jp.name}_drive", joint, jp.torque_limit)
        actuator.set_default_gear_ratio(jp.gear_ratio)
        actuator.set_default_rotor_inertia(jp.rotor_inertia)
        joints.append(joint)
        actuators.append(actuator)

    flange = bodies[-1]
    tool = params.tool
    if tool.mass > 0:
        tool_body = plant.AddRigidBody(
            tool.name, instance, _spatial_inertia(tool.mass, tool.com, tool.inertia)
        )
        plant.WeldFrames(flange.body_frame(), tool_body.body_frame())
    tool_frame = plant.AddFrame(
        FixedOffsetFrame("tool_point", flange.body_frame(), RigidTransform(tool.tracked_point))
    )
    wrist = plant.AddFrame(
        FixedOffsetFrame(
            "wrist_center", bodies[params.wrist_center_frame].body_frame(), RigidTransform()
        )
    )
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -params.gravity])
    return RobotModel(
        plant=plant,
        params=params,
        instance=instance,
        joints=joints,
        actuators=actuators,
        bodies=bodies,
        base_frame=base.body_frame(),
        flange_frame=flange.body_frame(),
        wrist_center_frame=wrist,
        tool_frame=tool_frame,
    )


def make_robot_plant(params: RobotParams, time_step: float = 0.0) -> RobotModel:
    """A standalone finalized plant (for kinematics, dynamics and controllers' models)."""
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(time_step)
    model = add_robot(plant, params)
    plant.Finalize()
    return model

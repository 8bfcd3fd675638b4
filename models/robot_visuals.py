"""Simple visual geometry for a robot built by models.robot_plant.add_robot, from its DH table.

No meshes: each link is drawn as the two offsets of its DH row (thesis eq 3.1,
A_i = Rot_z(theta_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)):

  * a cylinder along z_{i-1} of length |d_i| (from the origin of DH frame i-1),
  * a cylinder along x_i of length |a_i| (ending at the origin of DH frame i),
  * a sphere at joint i (the origin of DH frame i-1, on the joint axis),

all fixed to body i. In DH frame i those points do not depend on q_i:
origin of frame i-1 = (-a, -d sin(alpha), -d cos(alpha)), the point after Trans_z(d) =
(-a, 0, 0). The base is a box under joint 1, the tool a small cylinder from the flange to
the tracked point with a sphere (and a thin strut) per LED of params.tool.leds.

Visual (illustration + perception) geometry only: nothing here collides.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

# Offsets shorter than this are not drawn (a zero-length cylinder is invalid).
MIN_SEGMENT = 1e-3  # m


@dc.dataclass
class RobotVisualStyle:
    """Sizes (m) and colours (RGBA, 0..1) of the drawing."""

    # Link radius tapers linearly from the shoulder to the flange, like the real arm.
    link_radius_first: float = 0.07
    link_radius_last: float = 0.035
    joint_sphere_scale: float = 1.25  # joint sphere radius / link radius
    tool_radius: float = 0.02
    led_radius: float = 0.008
    led_strut_radius: float = 0.003
    base_height: float = 0.2
    arm_colors: tuple = (
        (0.95, 0.45, 0.08, 1.0),  # ABB orange, alternating shades so links read apart
        (0.85, 0.38, 0.05, 1.0),
    )
    joint_color: tuple = (0.25, 0.25, 0.27, 1.0)
    base_color: tuple = (0.15, 0.15, 0.17, 1.0)
    tool_color: tuple = (0.92, 0.92, 0.9, 1.0)  # white PLA tracker
    led_color: tuple = (1.0, 0.1, 0.1, 1.0)


@dc.dataclass
class RobotVisuals:
    """GeometryIds by what they draw (for tests and for highlighting)."""

    base: list = dc.field(default_factory=list)
    links: list = dc.field(default_factory=list)  # links[i-1]: ids on body i
    joints: list = dc.field(default_factory=list)  # joints[i-1]: the sphere of joint i
    tool: list = dc.field(default_factory=list)
    leds: list = dc.field(default_factory=list)

    @property
    def all(self) -> list:
        return [*self.base, *(g for ids in self.links for g in ids), *self.joints, *self.tool,
                *self.leds]


def joint_origin_in_link(d: float, a: float, alpha: float) -> np.ndarray:
    """Origin of DH frame i-1 (on joint i's axis) expressed in DH frame i."""
    return np.array([-a, -d * np.sin(alpha), -d * np.cos(alpha)])


def add_robot_visuals(plant, robot_model, style: RobotVisualStyle | None = None) -> RobotVisuals:
    """Register visual geometry on every body of ``robot_model`` (from ``add_robot``).

    ``plant`` must be registered with a SceneGraph and not finalized yet.
    """
    from pydrake.geometry import Box, Cylinder, Sphere

    if plant.is_finalized():
        raise ValueError("add_robot_visuals: the plant is finalized; call it before Finalize()")
    if not plant.geometry_source_is_registered():
        raise ValueError(
            "add_robot_visuals: the plant has no SceneGraph (build it with "
            "AddMultibodyPlantSceneGraph)"
        )
    style = style or RobotVisualStyle()
    params = robot_model.params
    bodies = robot_model.bodies
    n = params.num_joints
    out = RobotVisuals()

    def register(body, X_BG, shape, name, color):
        return plant.RegisterVisualGeometry(body, X_BG, shape, name, np.asarray(color, float))

    def segment(body, p_start, p_end, radius, name, color):
        """A cylinder from p_start to p_end (body frame); None when too short to draw."""
        from pydrake.math import RigidTransform, RotationMatrix

        p_start, p_end = np.asarray(p_start, float), np.asarray(p_end, float)
        length = float(np.linalg.norm(p_end - p_start))
        if length < MIN_SEGMENT:
            return None
        # Drake's Cylinder is centred on its frame and runs along its z axis.
        R = RotationMatrix.MakeFromOneVector(p_end - p_start, 2)
        X = RigidTransform(R, 0.5 * (p_start + p_end))
        return register(body, X, Cylinder(radius, length), name, color)

    def radius(i):  # i = 1..n
        s = 0.0 if n == 1 else (i - 1) / (n - 1)
        return (1 - s) * style.link_radius_first + s * style.link_radius_last

    from pydrake.math import RigidTransform

    # Base: a box standing on the floor under joint 1, wide enough for link 1's a-offset.
    j1 = params.joints[0]
    width = max(4 * radius(1), 2 * abs(j1.a) + 2 * radius(1))
    height = min(style.base_height, 0.5 * abs(j1.d)) if abs(j1.d) > MIN_SEGMENT \
        else style.base_height
    out.base.append(register(bodies[0], RigidTransform([0.0, 0.0, 0.5 * height]),
                             Box(width, width, height), "base_box", style.base_color))

    for i, (jp, body) in enumerate(zip(params.joints, bodies[1:], strict=True), start=1):
        r = radius(i)
        color = style.arm_colors[(i - 1) % len(style.arm_colors)]
        p_joint = joint_origin_in_link(jp.d, jp.a, jp.alpha)
        p_after_d = np.array([-jp.a, 0.0, 0.0])
        ids = [
            segment(body, p_joint, p_after_d, r, f"link_{i}_d_offset", color),
            segment(body, p_after_d, np.zeros(3), r, f"link_{i}_a_offset", color),
        ]
        out.links.append([g for g in ids if g is not None])
        out.joints.append(register(body, RigidTransform(p_joint),
                                   Sphere(style.joint_sphere_scale * r), f"joint_{i}_sphere",
                                   style.joint_color))

    # Tool on the flange (DH frame n); drawn on the flange body, which exists even when
    # the tool has no mass (and hence no body of its own).
    flange = bodies[n]
    tool = params.tool
    tip = np.asarray(tool.tracked_point, float)
    tool_id = segment(flange, np.zeros(3), tip, style.tool_radius, "tool_body",
                      style.tool_color)
    if tool_id is None:  # tracked point on the flange: a thin disc marks the tool
        tool_id = register(flange, RigidTransform([0.0, 0.0, 0.005]),
                           Cylinder(style.tool_radius, 0.01), "tool_body", style.tool_color)
    out.tool.append(tool_id)
    axis = tip / np.linalg.norm(tip) if np.linalg.norm(tip) > MIN_SEGMENT else np.array([0, 0, 1.])
    for k, led in enumerate(tool.leds, start=1):
        led = np.asarray(led, float)
        if led.shape != (3,):
            raise ValueError(f"tool {tool.name!r}: LED {k} needs 3 coordinates, got {list(led)}")
        out.leds.append(register(flange, RigidTransform(led), Sphere(style.led_radius),
                                 f"led_{k}", style.led_color))
        # A strut from the tool axis out to the LED, so the LEDs do not float in the air.
        foot = axis * float(axis @ led)
        strut = segment(flange, foot, led, style.led_strut_radius, f"led_{k}_strut",
                        style.tool_color)
        if strut is not None:
            out.tool.append(strut)
    return out

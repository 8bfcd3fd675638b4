"""Effects a real robot has and the nominal model lacks: the diagnosis catalog's knobs.

Part of a robot parameter file (`RobotParams.effects`), so a lab twin's hidden robot and
a diagnosed, extended model are files that every cornerlab diagram accepts. The other
catalog entries are plain parameter changes of RobotParams itself: `joint_offset`
(JointParams.zero_offset), `link_length` (JointParams.d / .a), `payload` (ToolParams
mass and centre of mass) and `friction` (RobotParams.friction).
"""

import dataclasses as dc


@dc.dataclass
class TransmissionParams:
    """An elastic gear with backlash between motor and link of one joint.

    The encoder sees the motor; the link follows through a spring and damper whose
    dead zone is the backlash. stiffness 0 with backlash > 0 means a stiff gear (the
    drivetrain's default stiffness) with only the dead zone; stiffest means a dead zone
    on a gear as stiff as the simulation's step allows (systems/drivetrain.py): a gap in
    a joint otherwise rigid, with as little elastic deflection as can be simulated.
    """

    joint: int = 1  # 1-based
    stiffness: float = 0.0  # N m/rad, joint side
    damping: float = 0.0  # N m s/rad, joint side
    backlash: float = 0.0  # rad, total width of the dead zone
    stiffest: bool = False  # the stiffest gear the step allows (stiffness must be 0)
    # A stiffest gear's share of its joint's omega-h limit (0: the drivetrain's
    # STIFFEST_MARGIN); capped at STIFFEST_GEAR_CAP either way.
    stiffest_margin: float = 0.0


@dc.dataclass
class StaticTorqueParams:
    """A configuration-dependent torque on one joint, e.g. a spring balancer:
    tau = sin_amplitude sin(q) + cos_amplitude cos(q) + offset (joint side, N m)."""

    joint: int = 2
    sin_amplitude: float = 0.0
    cos_amplitude: float = 0.0
    offset: float = 0.0


@dc.dataclass
class RobotEffects:
    transmissions: list[TransmissionParams] = dc.field(default_factory=list)
    static_torques: list[StaticTorqueParams] = dc.field(default_factory=list)
    # The drive's integral gain that stays when Ki = 0 (Table 2.1 units, one per joint);
    # empty: the axis computer's configured default.
    hidden_ki: list[float] = dc.field(default_factory=list)
    # Extra dead time in the drive's reference path, axis-computer samples (a fraction
    # is realized by linear interpolation, systems/axis_computer.py).
    extra_delay_samples: float = 0.0
    # Dead time of the motor encoders' readings, s (field bus, measurement filter): the
    # axis computer closes its loops on, and logs, the motor position of `encoder_delay`
    # ago; a fraction of a plant step by linear interpolation (systems/encoder_delay.py).
    encoder_delay: float = 0.0
    # The drives' torque constants relative to the belief's: the torque a joint receives
    # is k x the axis computer's command (one per joint; empty: 1).
    torque_constants: list[float] = dc.field(default_factory=list)
    # Lost motion per joint (rad, total play; empty: none): the link trails its motor by
    # half of it in the direction of motion (systems/link_play.py).
    lost_motion: list[float] = dc.field(default_factory=list)
    # The camera's registration error: p_reported = R(rpy) p_true + translation.
    camera_translation: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    camera_rpy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])

    def is_nominal(self) -> bool:
        return (not self.transmissions and not self.static_torques and not self.hidden_ki
                and self.extra_delay_samples == 0 and self.encoder_delay == 0
                and not any(self.camera_translation)
                and all(k == 1.0 for k in self.torque_constants)
                and not any(self.lost_motion)
                and not any(self.camera_rpy))

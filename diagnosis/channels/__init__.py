"""Residual channels: where the belief can predict the data from the data themselves,
with no closed-loop simulation. One module per channel, plus the whitening:

  controller  the drive's law recomputed from the logs must give the logged torque;
  dynamics    the applied torque must balance the belief's inverse dynamics + friction;
  camera      the camera must see the belief's forward kinematics of the encoders;
  link        link minus motor encoder, where link encoders exist;
  encoder     the one channel that replays: the measured encoders minus the replay of the
              model verified so far, with the replay's sensitivities as signatures (the
              closed loop as a sensor; diagnose._encoder_stage);
  whitening   per joint/axis noise levels, Channel and Candidate.

Which effects are fitted in a channel, and how, is the catalog's (diagnosis/catalog.py).
"""

from cornerlab.diagnosis.channels.camera import (
    apply_registration,
    build_camera_channel,
    camera_residual,
    tool_jacobian,
    tool_points,
)
from cornerlab.diagnosis.channels.controller import (
    build_controller_channel,
    controller_residual,
    drive_law_parts,
)
from cornerlab.diagnosis.channels.dynamics import (
    applied_torque,
    build_dynamics_channel,
    dynamics_residual,
    gear_torque,
    rigid_body_torques,
)
from cornerlab.diagnosis.channels.link import build_link_channel, link_joints_of, link_residual
from cornerlab.diagnosis.channels.whitening import Candidate, Channel, robust_sigma

__all__ = [
    "Candidate", "Channel", "apply_registration", "applied_torque", "build_camera_channel",
    "build_controller_channel", "build_dynamics_channel", "build_link_channel",
    "camera_residual", "controller_residual", "drive_law_parts", "dynamics_residual",
    "gear_torque", "link_joints_of", "link_residual", "rigid_body_torques", "robust_sigma",
    "tool_jacobian", "tool_points",
]

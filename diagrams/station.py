r"""The robot station: one Diagram with exported ports (as manipulation's MakeHardwareStation).

Two models, never confused (architecture guide sec 1):
  * `robot`  - what the simulated machine really is: the MultibodyPlant and the
               effects the controllers don't know (friction, backlash, ...), each adding
               a generalized force on the plant;
  * `belief` - the controllers' model: it made the references and the feedforward a
               reference source plays, and it is what the planners and the orbital
               controller use. The station itself only needs the robot.

The station holds what the lab's cell holds: the plant with its effects, the drivetrain
(elastic gears, when the robot has them), the ABB axis computer and the camera. What
ExtCtrl sends and reads is exported; reference sources, feedforward terms and loggers
are wired around the station in an outer builder (diagrams/experiment.py):

    inputs   q_ref, qd_ref, tau_ff [, kp, kv, ki]    (unconnected gains: the config's)
    outputs  encoder_position, velocity_estimate, torque, axis_log,
             robot_state, camera_measurement

    q_ref, qd_ref, tau_ff -> axis_computer -> [drivetrain ->] plant -> camera
                                  ^--- motor_position ---/
"""

import copy
import dataclasses as dc

import numpy as np

from cornerlab.systems.axis_computer import ABB_SAMPLE_PERIOD, AxisComputerConfig
from cornerlab.systems.camera import CameraConfig

INPUTS = ("q_ref", "qd_ref", "tau_ff", "kp", "kv", "ki")  # the axis computer's, exported
OUTPUTS = ("encoder_position", "velocity_estimate", "torque", "axis_log", "robot_state",
           "camera_measurement")


def _default_camera_config():
    # Sampled with the axis computer: the plant's state exists only at its steps, so a
    # camera between steps would see a held (up to 1 ms old) state, ~0.3 mm at 0.3 m/s.
    return CameraConfig(sample_period=ABB_SAMPLE_PERIOD)


@dc.dataclass
class StationConfig:
    # The robot is stepped 4 times per axis-computer sample (1.008 ms).
    plant_time_step: float = ABB_SAMPLE_PERIOD / 4
    axis: AxisComputerConfig = dc.field(default_factory=AxisComputerConfig)
    camera: CameraConfig = dc.field(default_factory=_default_camera_config)
    log_plant_state: bool = True


@dc.dataclass
class Station:
    """The station Diagram and its named parts (to reach their contexts)."""

    diagram: object  # Diagram with the exported INPUTS / OUTPUTS
    plant: object
    robot: object  # RobotModel of the true robot
    axis_computer: object
    camera: object
    config: StationConfig  # as given; the drive and camera the robot's file changes are
    axis_config: AxisComputerConfig  # ... these two, as the station runs them
    camera_config: CameraConfig
    robot_params: object  # the robot's full parameters (with its effects)
    drivetrain: object | None = None  # elastic gears, when the robot has transmissions
    encoder_delay: object | None = None  # the encoders' dead time, when the robot has one


def resolved_configs(robot_params, config: StationConfig):
    """(axis, camera) configs as the station runs them: the drive and the camera are the
    robot's too, so a model file's drive effects (hidden integrator, extra dead time) and
    camera registration override the study's config. Deep copies: the running systems
    never read the caller's lists."""
    effects = robot_params.effects
    axis = copy.deepcopy(config.axis)
    if effects.hidden_ki:
        axis.hidden_ki = list(effects.hidden_ki)
    if effects.extra_delay_samples:
        extra = float(effects.extra_delay_samples)
        axis.reference_delay_samples += int(extra) if extra == int(extra) else extra
    camera = copy.deepcopy(config.camera)
    if any(effects.camera_translation) or any(effects.camera_rpy):
        camera.registration_translation = list(effects.camera_translation)
        camera.registration_rpy = list(effects.camera_rpy)
    return axis, camera


def build_station(robot_params, config: StationConfig | None = None, name="station", *,
                  encoder_chain=None, actuation_chain=None) -> Station:
    """The station Diagram of `robot_params` (the robot's friction, static torques and
    transmissions included), with the exported ports of the module docstring.

    The robot's own sensor and actuator truths, when given: encoder_chain(builder, port)
    -> port sits between the motor shaft position and the axis computer's motor_position
    input (what the encoders really report: quantization, eccentricity, lost motion,
    delay; truths/sensors.py); actuation_chain(builder, port) -> port sits between the
    axis computer's torque command and the torque the joints receive.
    """
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Adder, Demultiplexer

    from cornerlab.models.robot_plant import add_robot
    from cornerlab.systems.axis_computer import make_axis_computer
    from cornerlab.systems.camera import Camera

    config = config or StationConfig()
    effects_params = robot_params.effects
    axis_config, camera_config = resolved_configs(robot_params, config)
    steps_per_frame = camera_config.sample_period / config.plant_time_step
    if abs(steps_per_frame - round(steps_per_frame)) > 1e-6 or round(steps_per_frame) < 1:
        raise ValueError(
            f"camera sample_period {camera_config.sample_period} s is not a whole number of "
            f"plant steps ({config.plant_time_step} s): between steps the camera would see a "
            "held state. Use a multiple of the plant step (e.g. the axis period 0.004032).")

    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", MultibodyPlant(config.plant_time_step))
    transmissions = list(effects_params.transmissions)
    if transmissions:
        from cornerlab.systems.drivetrain import link_side_params

        # The motor inertia of a joint with a transmission lives in the drivetrain.
        robot = add_robot(plant, link_side_params(robot_params, transmissions))
    else:
        robot = add_robot(plant, robot_params)
    plant.Finalize()
    n = robot.nq

    gear = [j.gear_ratio for j in robot_params.joints]
    tau_max = [j.torque_limit for j in robot_params.joints]
    axis = builder.AddNamedSystem("axis_computer", make_axis_computer(axis_config, gear, tau_max))
    for port in INPUTS:
        builder.ExportInput(axis.GetInputPort(port), port)

    forces = []
    drivetrain = None

    encoder_delay = None

    def encode(port):
        nonlocal encoder_delay
        port = port if encoder_chain is None else encoder_chain(builder, port)
        if effects_params.encoder_delay:
            # The encoders' dead time, stepped with the plant (systems/encoder_delay.py).
            from cornerlab.systems.encoder_delay import make_encoder_delay

            encoder_delay = builder.AddSystem(make_encoder_delay(
                n, effects_params.encoder_delay, config.plant_time_step))
            builder.Connect(port, encoder_delay.get_input_port())
            port = encoder_delay.get_output_port()
        return port

    def actuate(port):
        port = port if actuation_chain is None else actuation_chain(builder, port)
        if robot_params.effects.torque_constants:
            # The drives' torque constants: each joint receives k x the command.
            from pydrake.systems.primitives import Gain

            k = np.asarray(robot_params.effects.torque_constants, float)
            if k.shape != (n,) or not np.all(np.isfinite(k)) or np.any(k <= 0):
                raise ValueError(f"effects.torque_constants must be {n} numbers > 0, got "
                                 f"{robot_params.effects.torque_constants}")
            gain = builder.AddNamedSystem("torque_constants", Gain(k))
            builder.Connect(port, gain.get_input_port())
            port = gain.get_output_port()
        return port

    if transmissions:
        from cornerlab.systems.drivetrain import connect_drivetrain, make_drivetrain

        # Elastic gears with backlash: the encoder sees the motor, the link follows.
        drivetrain = builder.AddNamedSystem("drivetrain", make_drivetrain(
            robot_params, transmissions, config.plant_time_step))
        builder.Connect(actuate(axis.torque), drivetrain.GetInputPort("torque_command"))
        builder.Connect(encode(drivetrain.GetOutputPort("motor_position")), axis.motor_position)
        forces.append(connect_drivetrain(builder, plant, drivetrain))
    else:
        # The motor encoders see the motor shaft; on a rigid joint that is q.
        split = builder.AddNamedSystem("state_split", Demultiplexer([n, n]))
        builder.Connect(plant.get_state_output_port(), split.get_input_port())
        builder.Connect(encode(split.get_output_port(0)), axis.motor_position)
        builder.Connect(actuate(axis.torque), plant.get_actuation_input_port())

    if axis_config.link_position_feedback:
        # Dual-loop drives: the link encoders see the links, which sit at the plant's
        # joint coordinate plus the motor encoder's zero error (JointParams.zero_offset).
        from pydrake.systems.primitives import ConstantVectorSource

        link_split = builder.AddNamedSystem("link_encoders", Demultiplexer([n, n]))
        builder.Connect(plant.get_state_output_port(), link_split.get_input_port())
        offsets = builder.AddNamedSystem("link_encoder_offsets", ConstantVectorSource(
            np.array([j.zero_offset for j in robot_params.joints], float)))
        link_sum = builder.AddNamedSystem("link_position", Adder(2, n))
        builder.Connect(link_split.get_output_port(0), link_sum.get_input_port(0))
        builder.Connect(offsets.get_output_port(), link_sum.get_input_port(1))
        builder.Connect(link_sum.get_output_port(), axis.GetInputPort("link_position"))

    if robot_params.friction:
        # The robot's own friction is part of the robot, not an option of the study.
        from cornerlab.systems.robot_friction import friction_effect

        forces.insert(0, friction_effect(builder, plant, robot))
    if effects_params.static_torques:
        from cornerlab.systems.static_torque import static_torque_effect

        forces.append(static_torque_effect(effects_params.static_torques)(builder, plant, robot))
    if len(forces) == 1:
        builder.Connect(forces[0], plant.get_applied_generalized_force_input_port())
    elif forces:
        total = builder.AddNamedSystem("robot_effects", Adder(len(forces), plant.num_velocities()))
        for i, port in enumerate(forces):
            builder.Connect(port, total.get_input_port(i))
        builder.Connect(total.get_output_port(), plant.get_applied_generalized_force_input_port())

    camera = builder.AddNamedSystem("camera", Camera(plant, robot.tool_frame, camera_config))
    seen_state = plant.get_state_output_port()
    if any(effects_params.lost_motion):
        # The camera sees the links, which trail their motors through the play.
        from cornerlab.systems.link_play import LinkPlay

        widths = list(effects_params.lost_motion) + [0.0] * (
            plant.num_positions() - len(effects_params.lost_motion))
        play = builder.AddSystem(LinkPlay(widths, config.plant_time_step))
        builder.Connect(seen_state, play.motor_state)
        seen_state = play.link_state
    builder.Connect(seen_state, camera.GetInputPort("robot_state"))

    builder.ExportOutput(axis.encoder_position, "encoder_position")
    builder.ExportOutput(axis.velocity_estimate, "velocity_estimate")
    builder.ExportOutput(axis.torque, "torque")
    builder.ExportOutput(axis.log, "axis_log")
    builder.ExportOutput(plant.get_state_output_port(), "robot_state")
    builder.ExportOutput(camera.GetOutputPort("measurement"), "camera_measurement")
    diagram = builder.Build()
    diagram.set_name(name)
    return Station(diagram=diagram, plant=plant, robot=robot, axis_computer=axis, camera=camera,
                   config=config, axis_config=axis_config, camera_config=camera_config,
                   robot_params=robot_params, drivetrain=drivetrain,
                   encoder_delay=encoder_delay)


def initial_robot_state(station: Station, context, q0, tau_ff0):
    """Robot at rest at q0, axis computer settled there (ExtCtrl's switch to "obtain").

    `context` is the root context of a diagram holding the station. q0 is what the
    encoders the position loops close on read: the motor encoders, or the link encoders
    for the joints of the axis computer's link_position_feedback. With elastic gears the
    encoders see the motors: the links then hang behind them by the deflection that
    carries the resting torque (or, on a link-encoder joint, the motor stands ahead of
    the link by it).
    """
    q0 = np.asarray(q0, float)
    n = len(q0)
    preload = np.zeros(n)
    if station.drivetrain is not None:
        from cornerlab.systems.drivetrain import preload_deflection

        for tr in station.drivetrain.resolved:
            j = tr.joint - 1
            preload[j] = preload_deflection(tau_ff0[j], tr.stiffness, tr.backlash)
    on_link = np.zeros(n, bool)
    on_link[[j - 1 for j in station.axis_config.link_position_feedback]] = True
    zero_offset = np.array([jp.zero_offset for jp in station.robot_params.joints], float)
    q_link = np.where(on_link, q0 - zero_offset, q0 - preload)
    motor = q_link + preload
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    station.plant.SetPositions(plant_context, q_link)
    station.plant.SetVelocities(plant_context, np.zeros(n))
    axis_context = station.axis_computer.GetMyMutableContextFromRoot(context)
    station.axis_computer.initialize(axis_context, motor, tau_ff0, q_ref0=q0)
    if station.drivetrain is not None:
        dt_context = station.drivetrain.GetMyMutableContextFromRoot(context)
        station.drivetrain.initialize(dt_context, q_link, tau_ff0)
    if station.encoder_delay is not None:
        from cornerlab.systems.encoder_delay import set_history

        set_history(station.encoder_delay,
                    station.encoder_delay.GetMyMutableContextFromRoot(context), motor)

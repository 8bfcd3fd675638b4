"""One experiment runner: plan -> station -> initial state -> simulate -> run.

Every simulated experiment of cornerlab (the squares, the friction identification and
validation, the lab twin, the diagnosis' replay, the benchmarks and examples) goes
through here:

    reference = plan(...)                                  # the study's planner
    result = run_reference(robot, reference, station_config, ...)   # a played table
    run = make_run(robot, config, result, controller, experiment)   # the run format

or, for a reference source that reads the drive (the orbital controller),
`run_experiment(robot, source, station_config, duration, q0, tau_ff0, ...)`.

The experiment diagram is the outer builder around the station (diagrams/station.py):
the reference source, the feedforward terms (summed into the station's tau_ff) and one
VectorLogSink per signal group, all at the axis computer's sample period:

    reference --q_ref, qd_ref, [kp, kv, ki]----------------------> station
        \\--tau_ff--> feedforward_sum <--torque-- friction_compensator
                                    \\-----------------------------> station.tau_ff
    station.encoder_position, velocity_estimate --> reference (when it reads them)
    station.axis_log, camera_measurement, robot_state; reference ports --> loggers

Wiring is by port name: an input of the reference source or of a feedforward system
named like a station output (encoder_position, velocity_estimate) reads that output; a
feedforward input named like a reference output (qd_ref) reads the reference.
"""

import dataclasses as dc

import numpy as np

from cornerlab.diagrams.simulate import SafetyLimits, SimulationResult, add_safety_monitor, simulate
from cornerlab.diagrams.station import OUTPUTS, Station, StationConfig, build_station

REFERENCE_TO_STATION = ("q_ref", "qd_ref", "kp", "kv", "ki")  # tau_ff goes through the sum


@dc.dataclass
class Loggers:
    """The experiment's VectorLogSinks, one per signal group."""

    axis: object  # the axis computer's log (what it received, measured and commanded)
    camera: object  # the camera's measurement
    true_state: object | None  # the plant's state (sim only), when config.log_plant_state
    reference_source: object | None  # its `reference_log_ports`, stacked
    reference_ports: dict  # port name -> its rows in the reference logger


@dc.dataclass
class Experiment:
    diagram: object  # the root Diagram
    station: Station
    reference_source: object  # the system playing or computing q_ref, qd_ref, tau_ff
    feedforward: list  # the feedforward systems added to the reference's tau_ff
    loggers: Loggers
    safety_monitor: object = None  # simulate.SafetyMonitor (the safety stops)


def load_models(config):
    """(robot, belief) RobotParams from a study config's robot_model / belief_model
    (belief "" = the robot's nominal file)."""
    from cornerlab.models.robot_params import load_robot

    robot = load_robot(config.robot_model)
    belief = load_robot(getattr(config, "belief_model", "") or config.robot_model)
    return robot, belief


def player(period, q_ref, qd_ref, tau_ff, gains=None, name="reference"):
    """A reference source that plays sampled tables (one row per sample); `gains`
    (kp/kv/ki tables, optional) are played into the axis computer too."""
    from cornerlab.systems.reference_player import make_reference_player

    return make_reference_player(period, q_ref, qd_ref, tau_ff, name=name, gains=gains or None)


def friction_compensator(friction_map, axis_period, n, c=None, name="friction_compensator"):
    """The friction compensator of eqs 4.15-4.16 as a feedforward system (inputs qd_ref,
    velocity_estimate; output torque), at the axis computer's period."""
    from cornerlab.systems.friction_compensator import (
        DEFAULT_BELL_WIDTH,
        make_friction_compensator,
    )

    system = make_friction_compensator(friction_map, n, axis_period,
                                       DEFAULT_BELL_WIDTH if c is None else c)
    system.set_name(name)
    return system


def build_experiment(robot_params, reference_source, config: StationConfig | None = None, *,
                     feedforward=(), reference_log_ports=(), name="experiment",
                     encoder_chain=None, actuation_chain=None,
                     safety_check_every=1) -> Experiment:
    """The station of `robot_params` driven by `reference_source` (a System with outputs
    q_ref, qd_ref, tau_ff and optionally kp, kv, ki), plus the `feedforward` systems and
    the loggers (module docstring). `reference_log_ports`: reference outputs logged
    together (e.g. the orbital controller's phase and scheduled gains). encoder_chain,
    actuation_chain: the robot's sensor and actuator truths (station.build_station).
    safety_check_every: the safety monitor checks every this many axis samples (1: ExtCtrl's
    guard at every sample; a replay's runaway guard needs fewer)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Adder, LogVectorOutput, Multiplexer

    config = config or StationConfig()
    station = build_station(robot_params, config, name="station",
                            encoder_chain=encoder_chain, actuation_chain=actuation_chain)
    builder = DiagramBuilder()
    st = builder.AddSystem(station.diagram)
    source = builder.AddSystem(reference_source)
    n = station.robot.nq

    def station_output(port_name):
        if port_name not in OUTPUTS:
            return None
        return st.GetOutputPort(port_name)

    for i in range(source.num_input_ports()):
        port = source.get_input_port(i)
        if station_output(port.get_name()) is None:
            raise ValueError(f"reference source {source.get_name()!r}: input "
                             f"{port.get_name()!r} is not a station output ({', '.join(OUTPUTS)})")
        builder.Connect(station_output(port.get_name()), port)
    for port in REFERENCE_TO_STATION:
        if source.HasOutputPort(port):
            builder.Connect(source.GetOutputPort(port), st.GetInputPort(port))

    feedforward = [builder.AddSystem(system) for system in feedforward]
    for system in feedforward:
        for i in range(system.num_input_ports()):
            port = system.get_input_port(i)
            if source.HasOutputPort(port.get_name()):
                builder.Connect(source.GetOutputPort(port.get_name()), port)
            elif station_output(port.get_name()) is not None:
                builder.Connect(station_output(port.get_name()), port)
            else:
                raise ValueError(f"feedforward {system.get_name()!r}: input "
                                 f"{port.get_name()!r} is neither a reference nor a station "
                                 "output")
    if feedforward:
        ff_sum = builder.AddNamedSystem("feedforward_sum", Adder(1 + len(feedforward), n))
        builder.Connect(source.GetOutputPort("tau_ff"), ff_sum.get_input_port(0))
        for i, system in enumerate(feedforward, start=1):
            builder.Connect(system.GetOutputPort("torque"), ff_sum.get_input_port(i))
        builder.Connect(ff_sum.get_output_port(), st.GetInputPort("tau_ff"))
    else:
        builder.Connect(source.GetOutputPort("tau_ff"), st.GetInputPort("tau_ff"))

    T = station.axis_config.period
    axis_logger = LogVectorOutput(st.GetOutputPort("axis_log"), builder, T)
    axis_logger.set_name("axis_log")
    camera_logger = LogVectorOutput(st.GetOutputPort("camera_measurement"), builder,
                                    station.camera_config.sample_period)
    camera_logger.set_name("camera_log")
    state_logger = None
    if config.log_plant_state:
        state_logger = LogVectorOutput(st.GetOutputPort("robot_state"), builder, T)
        state_logger.set_name("true_state_log")
    reference_logger, rows = None, {}
    if reference_log_ports:
        sizes = [source.GetOutputPort(p).size() for p in reference_log_ports]
        offsets = np.r_[0, np.cumsum(sizes)]
        rows = {p: slice(int(offsets[i]), int(offsets[i + 1]))
                for i, p in enumerate(reference_log_ports)}
        stack = builder.AddNamedSystem(f"{source.get_name()}_signals", Multiplexer(sizes))
        for i, p in enumerate(reference_log_ports):
            builder.Connect(source.GetOutputPort(p), stack.get_input_port(i))
        reference_logger = LogVectorOutput(stack.get_output_port(), builder, T)
        reference_logger.set_name(f"{source.get_name()}_log")
    safety_monitor = add_safety_monitor(builder, station, st, safety_check_every)
    diagram = builder.Build()
    diagram.set_name(name)
    loggers = Loggers(axis=axis_logger, camera=camera_logger, true_state=state_logger,
                      reference_source=reference_logger, reference_ports=rows)
    return Experiment(diagram=diagram, station=station, reference_source=source,
                      feedforward=feedforward, loggers=loggers,
                      safety_monitor=safety_monitor)


def run_experiment(robot_params, reference_source, config: StationConfig | None, duration,
                   q0, tau_ff0, *, feedforward=(), reference_log_ports=(),
                   safety: SafetyLimits | None = None, progress=False,
                   description="simulating", name="experiment",
                   **station_options) -> SimulationResult:
    """Build the experiment (`build_experiment`; station_options: its encoder_chain,
    actuation_chain), start the robot at rest at q0 with the drive settled on tau_ff0,
    and simulate `duration` s with the safety stops."""
    experiment = build_experiment(robot_params, reference_source, config,
                                  feedforward=feedforward,
                                  reference_log_ports=reference_log_ports, name=name,
                                  **station_options)
    return simulate(experiment, duration, q0, tau_ff0, safety=safety, progress=progress,
                    description=description)


def run_reference(robot_params, reference, config: StationConfig | None = None, *,
                  gains=None, feedforward=(), duration=None, safety=None, progress=False,
                  description="simulating", name="experiment",
                  **station_options) -> SimulationResult:
    """Play a planned JointReference (q, qd, tau_ff) through the station of
    `robot_params`, from rest at its first sample, for its duration (`run_experiment`)."""
    source = player(reference.period, reference.q, reference.qd, reference.tau_ff, gains)
    return run_experiment(robot_params, source, config,
                          reference.duration if duration is None else duration,
                          reference.q[0], reference.tau_ff[0], feedforward=feedforward,
                          safety=safety, progress=progress, description=description, name=name,
                          **station_options)


# -- the run format --------------------------------------------------------------------
def run_meta(robot, config, controller, experiment, complete, stop_reason, notes=""):
    """RunMeta from a study config (its robot_model and station fields)."""
    from cornerlab.runs.run_format import RunMeta
    from cornerlab.systems.camera import latency_in_samples

    ax = config.station.axis
    cam = config.station.camera
    return RunMeta(
        robot=robot.name, robot_model=config.robot_model, period=ax.period,
        experiment=experiment, controller=controller, num_joints=robot.num_joints,
        gains={"kp": list(ax.kp), "kv": list(ax.kv), "ki": list(ax.ki)},
        gain_units="Table 2.1 units: kp 1/s; kv, ki act on motor-side velocity error "
                   "(joint-side gain = gear_ratio * value), see systems/axis_computer.py",
        tool_offset=list(robot.tool.tracked_point), camera_period=cam.sample_period,
        # The simulated camera is sampled by the simulator's clock, and its latency is
        # realised in whole samples.
        camera_latency=latency_in_samples(cam) * cam.sample_period, camera_clock="shared",
        complete=complete, stop_reason=stop_reason, notes=notes)


def make_run(robot, config, result: SimulationResult, controller, experiment, notes=""):
    """The simulation's logs as a run (runs/run_format.py): the axis columns, the true
    state (q_true_i, v_true_i) and, when the reference source scheduled the gains (its
    kp/kv/ki were logged), the gains the axis computer used at each sample as columns."""
    from cornerlab.runs.run_format import Run

    axis = dict(result.axis)
    k = len(axis["t"])
    if result.true_state is not None:
        for key, values in result.true_state.items():
            if key != "t":
                axis[key] = values[-k:] if len(values) >= k else np.pad(
                    values, (0, k - len(values)), constant_values=np.nan)
    meta = run_meta(robot, config, controller, experiment, result.complete, result.stop_reason,
                    notes)
    scheduled = {g: result.reference_log[g] for g in ("kp", "kv", "ki")
                 if g in result.reference_log}
    if scheduled:
        for gain, data in held_by_axis_computer(axis["t"], scheduled,
                                                config.station.axis.period).items():
            for i in range(data.shape[0]):
                axis[f"{gain}_{i + 1}"] = data[i]
        meta.gains = {}
        meta.gain_units = ("per-sample columns, Table 2.1 units (kp 1/s; kv, ki act on the "
                           "motor-side velocity error: joint-side gain = gear_ratio * value); "
                           "joints 1-3 scheduled by eq 6.3, kv = M_ii(q) Kd / N")
    return Run(meta=meta, axis=axis, camera=dict(result.camera))


def held_by_axis_computer(t, logs: dict, period) -> dict:
    """Reference-source logs {port: (times, data)} at the axis rows t: row k of the axis
    log holds what the axis computer received at t_k, the source's output of t_{k-1}."""
    out = {}
    for port, (times, data) in logs.items():
        idx = np.clip(np.searchsorted(times, np.asarray(t) - 0.5 * period) - 1, 0,
                      len(times) - 1)
        out[port] = data[:, idx].copy()
    return out


class SimulationStopped(RuntimeError):
    """The safety monitor stopped the run; the partial run was written, marked incomplete."""

    def __init__(self, reason, run_dir):
        super().__init__(f"{reason}; the partial run is in {run_dir} (complete: false)")
        self.reason = reason
        self.run_dir = run_dir

"""The 10 cm square with the orbital controller (thesis secs 6.2, 7.1.1).

The station of diagrams/station.py with the orbital controller as its reference
source: it reads the axis computer's encoder_position and velocity_estimate (what
ExtCtrl reads) and sends posRef, velRef, trqFfw and the scheduled gains. The robot
starts at rest at phi(0) of side 1; the run lasts the start move, the nominal time of
the four sides (planning/orbital_motion.side_duration) and a settle time, plus a
margin for the robot's lag (`nominal_duration`); a motion that has not reached the last
corner by then is reported incomplete. Metrics, plots and report.json are those of the ABB square
(diagrams/square.py), so both controllers report the same keys.
"""

from __future__ import annotations

import numpy as np

from cornerlab.planning.abb_movel import JointReference
from cornerlab.planning.orbital_motion import side_duration

SETTLE_TIME = 0.5  # s after the nominal end of the last side
# The robot lags the nominal motion: a little along each side (delays, friction) and at
# each corner, where a motion starting almost at rest is slow to get going. Time after
# the last corner is idle (side -1, outside the metrics), so the margin is generous.
DURATION_MARGIN = 1.5
CORNER_MARGIN = 1.0  # s per side


def default_generator_path():
    from cornerlab.models.robot_params import MODELS_DIR

    return MODELS_DIR / "orbital_generator.yaml"


def load_generators(square, generator_file=""):
    """The per-side generators: from the file, else models/orbital_generator.yaml (the
    optimized generator shipped with cornerlab), else the optimizer's initial guess."""
    from pathlib import Path

    from cornerlab.planning.orbital_motion import (
        PolynomialGenerator,
        bell_alphas,
        load_generator_file,
    )

    path = Path(generator_file) if generator_file else default_generator_path()
    if generator_file or path.is_file():
        data = load_generator_file(path)
        if len(data.sides) != len(square.directions):
            raise ValueError(f"motion generator file {path}: {len(data.sides)} sides for a "
                             f"square of {len(square.directions)}")
        return data.generators(), str(path)
    g = PolynomialGenerator(bell_alphas(side_length=square.side), square.side)
    return [g] * len(square.directions), "initial guess (bell, 0.05 m/s)"


def nominal_duration(generators, config) -> float:
    orbital = config.orbital
    sides = sum(side_duration(g, 0.0, g.side_length - orbital.end_tolerance,
                              orbital.end_tolerance) for g in generators)
    return (orbital.start_move_duration + DURATION_MARGIN * sides
            + CORNER_MARGIN * len(generators) + SETTLE_TIME)


def build_orbital_station(robot, belief, generators, config, feedforward_terms=(),
                          name="square_orbital"):
    """(station, controller, loggers): the station with the orbital controller wired in."""
    from pydrake.systems.primitives import LogVectorOutput

    from cornerlab.diagrams.station import build_station
    from cornerlab.systems.orbital_controller import make_orbital_controller

    axis_config = config.station.axis
    holder = {}

    def factory(builder):
        holder["controller"] = builder.AddNamedSystem(
            "orbital_controller",
            make_orbital_controller(belief, config.square, generators, axis_config,
                                    config.orbital))
        return holder["controller"]

    def connect(builder, controller, axis):
        builder.Connect(axis.encoder_position, controller.encoder_position)
        builder.Connect(axis.velocity_estimate, controller.velocity_estimate)
        T = axis_config.period
        holder["loggers"] = {port: LogVectorOutput(controller.GetOutputPort(port), builder, T)
                             for port in ("phase", "kp", "kv", "ki")}
        for port, logger in holder["loggers"].items():
            logger.set_name(f"orbital_{port}_log")

    station = build_station(robot, factory, config.station, feedforward_terms=feedforward_terms,
                            name=name, connect_reference=connect)
    return station, holder["controller"], holder["loggers"]


def simulate_orbital_square(config, generators, progress=True, feedforward_terms=(),
                            description="square (orbital)"):
    """Simulate; returns (robot, belief, reference, station, result, extras)."""
    from cornerlab.diagrams.simulate import simulate_station
    from cornerlab.diagrams.square import load_models
    from cornerlab.diagrams.station import initial_robot_state
    from cornerlab.kinematics.wrist3dof import inverse_3dof

    robot, belief = load_models(config)
    station, controller, loggers = build_orbital_station(robot, belief, generators, config,
                                                        feedforward_terms)
    q0 = np.r_[inverse_3dof(belief, config.square.start), config.square.wrist_angles]

    root = {}

    def setup(st, context):
        from cornerlab.kinematics.dynamics import RobotDynamics
        from cornerlab.models.robot_plant import make_robot_plant

        # Keeping the root context keeps the simulator (and the loggers' data) alive.
        root["context"] = context
        tau0 = RobotDynamics(make_robot_plant(belief)).gravity(q0)
        initial_robot_state(st, context, q0, tau0)
        controller.initialize(controller.GetMyMutableContextFromRoot(context), q0, tau0)

    duration = nominal_duration(generators, config)
    result = simulate_station(station, setup, duration, safety=config.safety,
                              progress=progress, description=description)
    logs = {}
    for port, logger in loggers.items():
        log = logger.FindLog(root["context"])
        times, data = log.sample_times(), log.data()
        keep = np.r_[np.diff(times) > 0, True]  # last record of each sample time
        logs[port] = (times[keep].copy(), data[:, keep].copy())
    reference = orbital_reference(config, result, logs.get("phase"))
    gains = {port: logs[port] for port in ("kp", "kv", "ki")}
    return robot, belief, reference, station, result, {"gains": gains, "phase": logs["phase"],
                                                       "duration": duration}


def orbital_reference(config, result, phase) -> JointReference:
    """The references the axis computer received, with the side from the controller's phase
    log (side -1 during the start move and after the last corner), as a JointReference
    so diagrams/square.square_metrics applies unchanged."""
    axis = result.axis
    t = axis["t"]
    n = 6
    q = np.column_stack([axis[f"q_ref_{i + 1}"] for i in range(n)])
    qd = np.column_stack([axis[f"qd_ref_{i + 1}"] for i in range(n)])
    side = np.full(len(t), -1)
    s = np.zeros(len(t))
    if phase is not None:
        pt, pdata = phase
        # Row k of the axis log holds what the axis computer received at t_k: the
        # controller's output of the previous sample.
        idx = np.clip(np.searchsorted(pt, t - 0.5 * config.station.axis.period) - 1, 0,
                      len(pt) - 1)
        side = pdata[1, idx].round().astype(int)
        s = pdata[3, idx]
    return JointReference(period=config.station.axis.period, t=t, q=q, qd=qd,
                          qdd=np.zeros_like(q), side=side, s=s)


def nominal_tool_orbit(belief, square, points_per_side: int = 401) -> np.ndarray:
    """The nominal tool-point path: belief FK of [phi(theta), wrist angles] along each side.

    The logged references crowd at the corners (the motion is slow there), which would make
    the camera metric's polyline needlessly long; this is the same path, evenly sampled.
    """
    from cornerlab.kinematics.forward import forward_points
    from cornerlab.kinematics.wrist3dof import LinePath

    points = []
    theta = np.linspace(0.0, square.side, points_per_side)
    for p0, u in square.sides():
        q3 = LinePath(belief, p0, u).phi(theta)
        for q in q3:
            points.append(forward_points(belief, np.r_[q, square.wrist_angles])["tool"])
    return np.array(points)


def make_orbital_run(robot, config, result, extras, generator_source):
    """The run folder contents: the ABB square's run with the scheduled gains as columns."""
    from cornerlab.diagrams.square import make_run

    o = config.orbital
    notes = (f"orbital inverse-dynamics controller (thesis eq 6.3), generator: "
             f"{generator_source}; Kp,ac = {list(o.kp_ac)} 1/s, Kd = {list(o.kd)} 1/s, "
             f"lookahead {extras['lookahead_samples']} samples")
    run = make_run(robot, config, result, "orbital", "square", notes=notes)
    t = run.axis["t"]
    for port, log in extras["gains"].items():
        times, data = log
        # The gains the axis computer used at t_k are the controller's outputs of t_{k-1}.
        idx = np.clip(np.searchsorted(times, t - 0.5 * config.station.axis.period) - 1, 0,
                      len(times) - 1)
        for i in range(data.shape[0]):
            run.axis[f"{port}_{i + 1}"] = data[i, idx].copy()
    run.meta.gains = {}
    run.meta.gain_units = ("per-sample columns, Table 2.1 units (kp 1/s; kv, ki act on the "
                           "motor-side velocity error: joint-side gain = gear_ratio * value); "
                           "joints 1-3 scheduled by eq 6.3, kv = M_ii(q) Kd / N")
    return run


def friction_terms(config):
    """The friction feedforward of the thesis' Control block (sec 6.2): the identified map
    of ``config.friction_feedforward`` through the bell-curve compensator, added to the
    orbital controller's trqFfw by the station; none when that field is ""."""
    if not config.friction_feedforward:
        return ()
    from cornerlab.identification.friction_map import load_friction_map
    from cornerlab.systems.friction_compensator import friction_feedforward_term

    return (friction_feedforward_term(load_friction_map(config.friction_feedforward)),)


def run_orbital_square(config, out_dir, progress=True, overwrite=False, generators=None,
                       generator_source=None, feedforward_terms=None):
    """``cornerlab square --controller orbital``: same outputs and report keys as the ABB
    square (diagrams/square.run_square). ``feedforward_terms`` default: `friction_terms`."""
    import json
    from pathlib import Path

    from cornerlab.diagrams.square import (
        SimulationStopped,
        SquareOutcome,
        report_dict,
        square_metrics,
        write_square_plots,
    )
    from cornerlab.runs.atomic import write_text_atomic
    from cornerlab.runs.run_format import write_run

    out_dir = Path(out_dir)
    if generators is None:
        generators, generator_source = load_generators(config.square, config.generator_file)
    if feedforward_terms is None:
        feedforward_terms = friction_terms(config)
    robot, belief, reference, station, result, extras = simulate_orbital_square(
        config, generators, progress, feedforward_terms)
    controller = station.reference
    extras["lookahead_samples"] = controller.lookahead_samples
    run = make_orbital_run(robot, config, result, extras, generator_source)
    write_run(run, out_dir / "run", overwrite=overwrite)
    metrics = square_metrics(belief, config.square, reference, result.axis, result.camera,
                             orbit=nominal_tool_orbit(belief, config.square))
    report = report_dict("orbital", metrics, result)
    report["plots"] = [p.name for p in write_square_plots(out_dir, config.square, metrics,
                                                          "orbital")]
    # Same keys as the ABB square: a motion that did not reach the last corner in the
    # simulated time is reported as incomplete.
    if result.complete and not np.any(extras["phase"][1][0] == 2.0):
        report["complete"] = False
        report["stop_reason"] = (f"the motion did not reach the last corner within "
                                 f"{extras['duration']:.1f} s (see run/axis.csv)")
    write_text_atomic(out_dir / "report.json", json.dumps(report, indent=2) + "\n")
    if not result.complete:
        raise SimulationStopped(result.stop_reason, out_dir / "run")
    return SquareOutcome(report=report, run=run, reference=reference, station=station)

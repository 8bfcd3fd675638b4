"""The 10 cm square experiment (thesis ch. 7): plan, simulate, measure, report.

`run_square(config, out_dir)` writes out_dir/run/ (the measured-run format),
the plots, and out_dir/report.json with the path errors at the encoders (through the
belief's forward kinematics, as ExtCtrl sees them) and at the camera.
"""

import dataclasses as dc
import json
from pathlib import Path

import numpy as np

from cornerlab.diagrams.simulate import SafetyLimits
from cornerlab.diagrams.station import StationConfig
from cornerlab.planning.abb_movel import MoveLConfig
from cornerlab.planning.square import SquareConfig
from cornerlab.systems.orbital_controller import OrbitalControllerConfig


@dc.dataclass
class SquareStudyConfig:
    robot_model: str = "irb1600"  # the robot: a file in models/ or a path
    belief_model: str = ""  # the controllers' model; "" = the robot's nominal file
    controller: str = "abb"  # or "orbital" (diagrams/square_orbital.py)
    square: SquareConfig = dc.field(default_factory=SquareConfig)
    movel: MoveLConfig = dc.field(default_factory=MoveLConfig)
    station: StationConfig = dc.field(default_factory=StationConfig)
    safety: SafetyLimits = dc.field(default_factory=SafetyLimits)
    # The friction map in ABB's feedforward: "encoder", "camera", a map file, or "" (none).
    friction_feedforward: str = "encoder"
    orbital: OrbitalControllerConfig = dc.field(default_factory=OrbitalControllerConfig)
    # The orbital controller's generator YAML; "" = models/orbital_generator.yaml.
    generator_file: str = ""


@dc.dataclass
class SquareOutcome:
    report: dict
    run: object  # runs.run_format.Run
    reference: object  # JointReference
    station: object


def load_models(config):
    from cornerlab.models.robot_params import load_robot

    robot = load_robot(config.robot_model)
    belief = load_robot(config.belief_model or config.robot_model)
    return robot, belief


def plan_abb_reference(belief, config: SquareStudyConfig):
    from cornerlab.kinematics.dynamics import RobotDynamics
    from cornerlab.models.robot_plant import make_robot_plant
    from cornerlab.planning.abb_movel import model_feedforward, plan_square_movel

    reference = plan_square_movel(belief, config.square, config.movel, config.station.axis.period)
    friction = None
    if config.friction_feedforward:
        from cornerlab.identification.friction_map import load_friction_map, map_friction_model

        # ABB's main computer models friction too: the identified map, on planned speeds.
        friction = map_friction_model(load_friction_map(config.friction_feedforward),
                                      belief.num_joints)
    reference.tau_ff = model_feedforward(RobotDynamics(make_robot_plant(belief)), reference,
                                         friction)
    return reference


def build_square_station(robot, reference, config: SquareStudyConfig):
    from cornerlab.diagrams.station import build_station, player_factory

    factory = player_factory(reference.period, reference.q, reference.qd, reference.tau_ff)
    return build_station(robot, factory, config.station, name="square_abb")


def build_abb_square(config: SquareStudyConfig):
    """(robot, belief, reference, station): the ABB square ready to simulate."""
    robot, belief = load_models(config)
    reference = plan_abb_reference(belief, config)
    return robot, belief, reference, build_square_station(robot, reference, config)


def simulate_square(config: SquareStudyConfig, progress=True):
    from cornerlab.diagrams.simulate import simulate_station
    from cornerlab.diagrams.station import initial_robot_state

    robot, belief, reference, station = build_abb_square(config)

    def setup(st, context):
        initial_robot_state(st, context, reference.q[0], reference.tau_ff[0])

    result = simulate_station(station, setup, reference.duration, safety=config.safety,
                              progress=progress, description="square (abb)")
    return robot, belief, reference, station, result


def tool_orbit(belief, reference) -> np.ndarray:
    """The nominal tool-point path: belief FK of the nominal joint path (dense)."""
    from cornerlab.kinematics.forward import forward_points

    moving = reference.side >= 0
    return np.array([forward_points(belief, q)["tool"] for q in reference.q[moving]])


def square_metrics(belief, square: SquareConfig, reference, axis: dict, camera: dict,
                   orbit=None) -> dict:
    """Encoder (wrist centre via belief FK) and camera (tool point) path errors.

    ``orbit``: the nominal tool path as polyline vertices; default: the belief FK of the
    reference's moving samples (`tool_orbit`).
    """
    from cornerlab.kinematics.forward import forward_points
    from cornerlab.planning.square import closest_on_polyline, path_error_summary

    n = belief.num_joints
    q_enc = np.column_stack([axis[f"q_{i + 1}"] for i in range(n)])
    k = min(len(q_enc), len(reference.side))
    side = reference.side[:k]
    wrist = np.array([forward_points(belief, q)["wrist_center"] for q in q_enc[:k]])
    enc_err, enc_foot = closest_on_polyline(wrist, square.corners())
    orbit = tool_orbit(belief, reference) if orbit is None else np.asarray(orbit, float)
    cam_xyz = np.column_stack([camera["x"], camera["y"], camera["z"]])
    cam_err = np.full(len(cam_xyz), np.nan)
    cam_foot = np.full(cam_xyz.shape, np.nan)
    seen = np.all(np.isfinite(cam_xyz), axis=1)
    if seen.any():
        cam_err[seen], cam_foot[seen] = closest_on_polyline(cam_xyz[seen], orbit)
    # Side of each camera sample: the side the reference was on at that time.
    idx = np.clip(np.searchsorted(reference.t, camera["t"]), 0, k - 1)
    cam_side = side[idx]
    num_sides = len(square.directions)
    return {
        "encoder": path_error_summary(enc_err, side, num_sides),
        "camera": path_error_summary(cam_err, cam_side, num_sides),
        "series": {"encoder_error": enc_err, "encoder_point": wrist, "encoder_foot": enc_foot,
                   "encoder_side": side, "camera_error": cam_err, "camera_point": cam_xyz,
                   "camera_foot": cam_foot, "camera_side": cam_side},
    }


def run_meta(robot, config, controller, experiment, complete, stop_reason, notes=""):
    from cornerlab.runs.run_format import RunMeta

    ax = config.station.axis
    cam = config.station.camera
    return RunMeta(
        robot=robot.name, robot_model=config.robot_model, period=ax.period,
        experiment=experiment, controller=controller, num_joints=robot.num_joints,
        gains={"kp": list(ax.kp), "kv": list(ax.kv), "ki": list(ax.ki)},
        gain_units="Table 2.1 units: kp 1/s; kv, ki act on motor-side velocity error "
                   "(joint-side gain = gear_ratio * value), see systems/axis_computer.py",
        tool_offset=list(robot.tool.tracked_point), camera_period=cam.sample_period,
        camera_latency=cam.latency, complete=complete, stop_reason=stop_reason, notes=notes)


def make_run(robot, config, result, controller, experiment, notes=""):
    from cornerlab.runs.run_format import Run

    axis = dict(result.axis)
    if result.true_state is not None:
        k = len(axis["t"])
        for key, values in result.true_state.items():
            if key != "t":
                axis[key] = values[-k:] if len(values) >= k else np.pad(
                    values, (0, k - len(values)), constant_values=np.nan)
    meta = run_meta(robot, config, controller, experiment, result.complete, result.stop_reason,
                    notes)
    return Run(meta=meta, axis=axis, camera=dict(result.camera))


def write_square_plots(out_dir: Path, square: SquareConfig, metrics: dict, controller: str):
    from cornerlab.plots.square_plots import plot_error_along_path, plot_xy_magnified

    s = metrics["series"]
    files = []
    for channel, label in (("encoder", "encoder"), ("camera", "camera")):
        err, side, point, foot = (s[f"{channel}_error"], s[f"{channel}_side"],
                                  s[f"{channel}_point"], s[f"{channel}_foot"])
        ok = np.isfinite(err) & (side >= 0)
        if not ok.any():
            continue
        steps = np.r_[0.0, np.linalg.norm(np.diff(foot[ok], axis=0), axis=1)]
        progress = np.cumsum(np.where(steps < 0.02, steps, 0.0))
        files.append(plot_error_along_path(
            progress, err[ok], side[ok], label, out_dir / f"{channel}_error_along_path.png",
            f"{controller}: {label} path error (distance to the nominal path)"))
        magnification = 0.02 / max(float(np.nanmax(err[ok])), 1e-9)
        magnification = float(10 ** np.floor(np.log10(magnification)))
        files.append(plot_xy_magnified(
            square.corners() if channel == "encoder" else foot[ok], point[ok], point[ok] - foot[ok],
            magnification, label, out_dir / f"{channel}_xy_path.png",
            f"{controller}: {label} path, error magnified"))
    return files


def report_dict(controller, metrics, result) -> dict:
    enc, cam = metrics["encoder"], metrics["camera"]
    return {
        "controller": controller,
        "encoder_max_path_error_m": enc["overall"]["max_m"],
        "encoder_rms_path_error_m": enc["overall"]["rms_m"],
        "camera_max_path_error_m": cam["overall"]["max_m"],
        "camera_rms_path_error_m": cam["overall"]["rms_m"],
        "per_side": [
            {"side": k + 1,
             "encoder_max_path_error_m": e["max_m"], "encoder_rms_path_error_m": e["rms_m"],
             "camera_max_path_error_m": c["max_m"], "camera_rms_path_error_m": c["rms_m"]}
            for k, (e, c) in enumerate(zip(enc["per_side"], cam["per_side"], strict=True))
        ],
        "complete": result.complete,
        "stop_reason": result.stop_reason,
        "sim_seconds": result.sim_seconds,
        "wall_seconds": result.wall_seconds,
    }


def run_square(config: SquareStudyConfig, out_dir, progress=True, overwrite=False,
               controller=None, generator_file=None) -> SquareOutcome:
    """The whole experiment; writes out_dir/run, plots and report.json.

    ``controller`` / ``generator_file`` override the config's fields when given.
    """
    from cornerlab.runs.atomic import write_text_atomic
    from cornerlab.runs.run_format import write_run

    out_dir = Path(out_dir)
    if controller is not None or generator_file is not None:
        config = dc.replace(config, controller=controller or config.controller,
                            generator_file=(config.generator_file if generator_file is None
                                            else str(generator_file)))
    if config.controller == "orbital":
        from cornerlab.diagrams.square_orbital import run_orbital_square

        return run_orbital_square(config, out_dir, progress=progress, overwrite=overwrite)
    if config.controller != "abb":
        raise ValueError(f"square: controller {config.controller!r} is not available "
                         "(known: abb, orbital)")
    robot, belief, reference, station, result = simulate_square(config, progress)
    run = make_run(robot, config, result, "abb", "square",
                   notes="RAPID MoveL fine along a 10 cm square (thesis sec 7.1)")
    write_run(run, out_dir / "run", overwrite=overwrite)
    metrics = square_metrics(belief, config.square, reference, result.axis, result.camera)
    report = report_dict("abb", metrics, result)
    report["plots"] = [p.name for p in write_square_plots(out_dir, config.square, metrics, "abb")]
    write_text_atomic(out_dir / "report.json", json.dumps(report, indent=2) + "\n")
    if not result.complete:
        raise SimulationStopped(result.stop_reason, out_dir / "run")
    return SquareOutcome(report=report, run=run, reference=reference, station=station)


class SimulationStopped(RuntimeError):
    """The safety monitor stopped the run; the partial run was written, marked incomplete."""

    def __init__(self, reason, run_dir):
        super().__init__(f"{reason}; the partial run is in {run_dir} (complete: false)")
        self.reason = reason
        self.run_dir = run_dir

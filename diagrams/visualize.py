r"""`cornerlab show`: a Meshcat view of the robot, and a playback of a run's encoder positions.

Block diagram (rendered by `cornerlab render robot_view`):

    plant (positions set by hand) -> scene_graph -> meshcat_visualizer

There is no simulation here: a playback sets the plant's positions in the diagram context
sample by sample and force-publishes, while the visualizer records a Meshcat animation.
Drake's Meshcat serves from this process and needs no network beyond localhost; its
StaticHtml() is a standalone page (the meshcat viewer script embedded) that plays the
animation offline.
"""

from __future__ import annotations

import dataclasses as dc
import math
import time
from pathlib import Path

import numpy as np

from cornerlab.runs.atomic import write_text_atomic

# The 10 cm square's start configuration: wrist centre at (0.45, 0, 0.13) m
# (kinematics/wrist3dof.py), the tool pointing forward along +x.
SQUARE_START_Q = (0.0, 1.0592, 0.7031, 0.0, -1.9, 0.0)  # rad
ANIMATION_FPS = 30.0  # frames per second of the animation of a long run
FULL_RATE_MAX_SAMPLES = 3000  # runs up to this long are animated sample by sample
DEFAULT_MODEL = "irb1600"


@dc.dataclass
class ViewDiagram:
    diagram: object
    plant: object  # finalized MultibodyPlant_[float] with visual geometry
    scene_graph: object
    robot: object  # RobotModel
    visuals: object  # RobotVisuals: the GeometryIds drawn
    visualizer: object  # MeshcatVisualizer
    meshcat: object
    publish_period: float  # s, the visualizer's; 1 / frame rate of its recordings


def make_meshcat(port: int | None = 0):
    """A Meshcat server on localhost only; port 0 = any free port (tests, HTML export),
    None = Drake's default search from 7000 (a stable address for a browser tab)."""
    from pydrake.geometry import Meshcat, MeshcatParams

    params = MeshcatParams(host="localhost")
    if port is not None:
        params.port = port
    return Meshcat(params)


def build_view_diagram(params, meshcat=None, publish_period: float = 1.0 / ANIMATION_FPS,
                       name: str = "robot_view") -> ViewDiagram:
    """Plant + SceneGraph with the robot's visual geometry, drawn by a MeshcatVisualizer.

    ``publish_period`` is also the frame period of an animation recorded with
    ``visualizer.StartRecording()``. ``meshcat`` defaults to a new localhost server on an
    ephemeral port; it lives as long as the diagram (the visualizer keeps it alive).
    """
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from cornerlab.models.robot_plant import add_robot
    from cornerlab.models.robot_visuals import add_robot_visuals

    if not publish_period > 0:
        raise ValueError(f"build_view_diagram: publish_period must be > 0 s, got {publish_period}")
    meshcat = meshcat if meshcat is not None else make_meshcat(port=0)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    robot = add_robot(plant, params)
    visuals = add_robot_visuals(plant, robot)
    plant.Finalize()
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=publish_period)
    )
    visualizer.set_name("meshcat_visualizer")
    diagram = builder.Build()
    diagram.set_name(name)
    return ViewDiagram(diagram, plant, scene_graph, robot, visuals, visualizer, meshcat,
                       publish_period)


def animation_frames(t: np.ndarray, fps: float) -> np.ndarray:
    """Index of the sample shown in each animation frame k (at t[0] + k/fps): the last
    sample at or before that time (a zero-order hold, no interpolated positions)."""
    t = np.asarray(t, float)
    frame_times = t[0] + np.arange(int(math.floor((t[-1] - t[0]) * fps + 1e-9)) + 1) / fps
    # A sample within a millionth of a frame of the frame time counts as at it (rounding).
    at_or_before = np.searchsorted(t, frame_times + 1e-6 / fps, side="right") - 1
    return np.clip(at_or_before, 0, t.size - 1)


def playback_rate(t: np.ndarray) -> float:
    """Frames per second of a run's animation: one frame per sample for short runs,
    ANIMATION_FPS for runs longer than FULL_RATE_MAX_SAMPLES (file size, smooth enough)."""
    if t.size < 2 or t.size > FULL_RATE_MAX_SAMPLES:
        return ANIMATION_FPS
    return 1.0 / float(np.median(np.diff(t)))


def record_playback(view: ViewDiagram, t: np.ndarray, q: np.ndarray) -> int:
    """Record q(t) (N x nq, rad) as the visualizer's Meshcat animation and publish it.

    The frame rate is 1/publish_period of ``view.visualizer``. Returns the number of frames.
    """
    # MeshcatVisualizer records at 1 / publish_period (Drake's StartRecording docs).
    fps = 1.0 / view.publish_period
    frames = animation_frames(t, fps)
    context = view.diagram.CreateDefaultContext()
    plant_context = view.plant.GetMyMutableContextFromRoot(context)
    view.visualizer.StartRecording(set_transforms_while_recording=False)
    for k, i in enumerate(frames):
        # Mid-frame time: the animation maps time to frame with floor(time * fps), and
        # k / fps * fps can round to just below k.
        context.SetTime((k + 0.5) / fps)
        view.plant.SetPositions(plant_context, view.robot.instance, q[i])
        view.diagram.ForcedPublish(context)
    view.visualizer.StopRecording()
    view.visualizer.PublishRecording()
    return len(frames)


def show(run_dir=None, html=None, model=None, seconds: float = 0.0, *, port: int | None = None):
    """`cornerlab show`.

    No run: the robot at the square's start configuration SQUARE_START_Q. With ``run_dir``:
    an animation of its encoder positions q_1..q_n against t (a playback, no simulation).
    With ``html``: the scene (and animation) is written as a standalone HTML file, atomically,
    and its Path returned; nothing keeps serving. Without ``html``: the live Meshcat URL is
    printed and served for ``seconds`` (0: until Ctrl-C); returns None.
    ``model``: robot parameter file (path or name in models/), default the nominal IRB 1600.
    ``port``: Meshcat port for the live view (None: Drake's default, 7000 up; 0: any free).
    """
    from cornerlab.models.robot_params import load_robot

    if not (math.isfinite(seconds) and seconds >= 0):
        raise ValueError(f"show: seconds must be >= 0 (0 = until Ctrl-C), got {seconds}")
    params = load_robot(model or DEFAULT_MODEL)
    playback = _read_playback(Path(run_dir), params.num_joints) if run_dir is not None else None
    fps = playback_rate(playback[0]) if playback is not None else ANIMATION_FPS
    # An HTML export needs no well-known port: nobody connects to this server.
    meshcat = make_meshcat(port=0 if html is not None else port)
    view = build_view_diagram(params, meshcat, publish_period=1.0 / fps)

    if playback is None:
        _publish_pose(view, _start_configuration(params))
        what = f"{params.name} at the square's start configuration"
    else:
        t, q = playback
        frames = record_playback(view, t, q)
        what = (f"{params.name} playing {Path(run_dir)} ({t[-1] - t[0]:.3f} s of encoder "
                f"positions, {frames} frames at {fps:.4g} fps)")

    if html is not None:
        html = Path(html)
        write_text_atomic(html, meshcat.StaticHtml())
        print(f"wrote {html}: {what}")
        return html

    _serve(meshcat, seconds, what)
    return None


def _start_configuration(params) -> np.ndarray:
    if params.num_joints == len(SQUARE_START_Q):
        return np.array(SQUARE_START_Q)
    # A robot with another joint count: its zero configuration, moved inside the limits.
    return np.array([np.clip(0.0, *j.position_limits) for j in params.joints])


def _publish_pose(view: ViewDiagram, q: np.ndarray) -> None:
    context = view.diagram.CreateDefaultContext()
    view.plant.SetPositions(view.plant.GetMyMutableContextFromRoot(context), view.robot.instance,
                            q)
    view.diagram.ForcedPublish(context)


def _read_playback(run_dir: Path, num_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """(t, q) of a run folder, checked for what a playback needs.

    Read without the full contract check: a run missing, say, its torque columns (a salvaged
    folder) can still be watched; t and q_1..q_n are checked here.
    """
    from cornerlab.runs.run_format import read_run

    run = read_run(run_dir, validate=False)
    axis_csv = run_dir / "axis.csv"
    if run.num_joints != num_joints:
        raise ValueError(f"{run_dir / 'run.yaml'}: num_joints = {run.num_joints}, but the robot "
                         f"model has {num_joints} joints")
    try:
        q = run.matrix("q")
    except ValueError as e:
        raise ValueError(f"{axis_csv}: {e}; nothing to animate") from None
    if q is None:
        cols = ", ".join(f"q_{j}" for j in range(1, num_joints + 1))
        raise ValueError(f"{axis_csv}: no encoder position columns ({cols}); nothing to animate")
    if "t" not in run.axis:
        raise ValueError(f"{axis_csv}: no time column t; nothing to animate")
    t = run.t
    if t.size == 0:
        raise ValueError(f"{axis_csv}: no samples; nothing to animate")
    for name, values in (("t", t), *((f"q_{j + 1}", q[:, j]) for j in range(num_joints))):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ValueError(f"{axis_csv} column {name} row {bad[0] + 1}: "
                             f"{values[bad[0]]} is not finite")
    steps = np.flatnonzero(~(np.diff(t) > 0))
    if steps.size:
        k = steps[0] + 1
        raise ValueError(f"{axis_csv} column t row {k + 1}: t = {t[k]!r} is not after row {k}")
    return t, q


def _serve(meshcat, seconds: float, what: str) -> None:
    until = f"for {seconds:g} s" if seconds > 0 else "until Ctrl-C"
    print(f"Meshcat: {meshcat.web_url()}  ({what}; serving {until})", flush=True)
    deadline = time.monotonic() + seconds if seconds > 0 else math.inf
    try:
        while (left := deadline - time.monotonic()) > 0:
            time.sleep(min(0.2, left))
    except KeyboardInterrupt:
        print("stopped")

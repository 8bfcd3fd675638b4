"""`cornerlab show`: the robot's visual geometry and the HTML playback of a run.

Meshcat runs on localhost on ephemeral ports only; every test that starts one checks that
no listening socket of this process outlives it.
"""

import base64
import gc
import os
import re
import struct

import numpy as np
import pytest

from cornerlab.diagrams.visualize import (
    ANIMATION_FPS,
    FULL_RATE_MAX_SAMPLES,
    SQUARE_START_Q,
    animation_frames,
    playback_rate,
    show,
)
from cornerlab.models.robot_params import default_robot
from cornerlab.models.robot_plant import add_robot, dh_transform
from cornerlab.models.robot_visuals import add_robot_visuals
from cornerlab.runs.run_format import Run, RunMeta, axis_from_matrices, write_run

PERIOD = 0.004032  # s


@pytest.fixture(scope="module")
def params():
    return default_robot()


def _plant_with_visuals(params):
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    robot = add_robot(plant, params)
    visuals = add_robot_visuals(plant, robot)
    plant.Finalize()
    return builder.Build(), plant, scene_graph, robot, visuals


def _listening_ports() -> set[int]:
    """TCP ports this process listens on (Linux /proc)."""
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        with open(table) as f:
            for row in f.read().splitlines()[1:]:
                cols = row.split()
                if cols[3] == "0A" and cols[9] in inodes:  # 0A = LISTEN
                    ports.add(int(cols[1].rsplit(":", 1)[1], 16))
    return ports


def _synthetic_run(params, n_samples=50):
    """A short motion from the square's start: joint 1 sweeps 0.5 rad, joint 3 dips."""
    t = np.arange(n_samples) * PERIOD
    s = np.linspace(0.0, 1.0, n_samples)
    q = np.tile(SQUARE_START_Q, (n_samples, 1))
    q[:, 0] += 0.5 * s
    q[:, 2] -= 0.2 * np.sin(np.pi * s)
    zeros = np.zeros_like(q)
    axis = axis_from_matrices(t, {"q_ref": q, "qd_ref": zeros, "tau_ff": zeros, "q": q,
                                  "tau": zeros})
    meta = RunMeta(robot=params.name, period=PERIOD, num_joints=6,
                   gains={"kp": [1.0] * 6, "kv": [1.0] * 6, "ki": [0.0] * 6})
    return Run(meta, axis), t, q


def _msgpack(data: bytes, i: int = 0):
    """Decode one MessagePack value at data[i] -> (value, next index). Just the types Drake's
    Meshcat writes (maps, arrays, str, bin, float64, ints, bool, nil)."""
    b = data[i]
    if b <= 0x7F:
        return b, i + 1
    if 0x80 <= b <= 0x8F or b in (0xDE, 0xDF):
        n, i = (b & 0x0F, i + 1) if b <= 0x8F else _count(data, i, b == 0xDF)
        out = {}
        for _ in range(n):
            k, i = _msgpack(data, i)
            out[k], i = _msgpack(data, i)
        return out, i
    if 0x90 <= b <= 0x9F or b in (0xDC, 0xDD):
        n, i = (b & 0x0F, i + 1) if b <= 0x9F else _count(data, i, b == 0xDD)
        out = []
        for _ in range(n):
            v, i = _msgpack(data, i)
            out.append(v)
        return out, i
    if 0xA0 <= b <= 0xBF or b in (0xD9, 0xDA, 0xDB, 0xC4, 0xC5, 0xC6):
        if b <= 0xBF:
            n, i = b & 0x1F, i + 1
        else:
            size = {0xD9: 1, 0xDA: 2, 0xDB: 4, 0xC4: 1, 0xC5: 2, 0xC6: 4}[b]
            n, i = int.from_bytes(data[i + 1:i + 1 + size], "big"), i + 1 + size
        raw = data[i:i + n]
        return (raw.decode() if b < 0xC4 or b > 0xC6 else raw), i + n
    if b == 0xCB:
        return struct.unpack(">d", data[i + 1:i + 9])[0], i + 9
    if b == 0xCA:
        return struct.unpack(">f", data[i + 1:i + 5])[0], i + 5
    if b in (0xCC, 0xCD, 0xCE, 0xCF):
        size = {0xCC: 1, 0xCD: 2, 0xCE: 4, 0xCF: 8}[b]
        return int.from_bytes(data[i + 1:i + 1 + size], "big"), i + 1 + size
    if b >= 0xE0:
        return b - 0x100, i + 1
    if b in (0xC0, 0xC2, 0xC3):
        return {0xC0: None, 0xC2: False, 0xC3: True}[b], i + 1
    raise ValueError(f"msgpack type 0x{b:02x} at byte {i} not handled by this test decoder")


def _count(data, i, wide):
    size = 4 if wide else 2
    return int.from_bytes(data[i + 1:i + 1 + size], "big"), i + 1 + size


def _html_commands(html_text: str) -> list[bytes]:
    """The Meshcat commands StaticHtml embeds, as base64 msgpack data URLs."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html_text)
    return [base64.b64decode(b) for b in blobs]


def _html_animation(html_text: str) -> dict:
    """The set_animation command embedded in Meshcat's StaticHtml, decoded."""
    animations = [c for c in _html_commands(html_text) if b"set_animation" in c]
    assert len(animations) == 1, f"expected one set_animation command, found {len(animations)}"
    return _msgpack(animations[0])[0]


def test_every_link_has_visual_geometry_and_none_collides(params):
    from pydrake.geometry import Role

    _, plant, scene_graph, robot, visuals = _plant_with_visuals(params)
    inspector = scene_graph.model_inspector()
    n_leds = len(params.tool.leds)
    assert n_leds == 3
    bodies = robot.bodies  # base + 6 links
    n_illustration = inspector.NumGeometriesWithRole(Role.kIllustration)
    assert n_illustration >= len(bodies) + 1 + n_leds, n_illustration
    for body in bodies:
        assert plant.GetVisualGeometriesForBody(body), f"body {body.name()} has no visuals"
    assert inspector.NumGeometriesWithRole(Role.kProximity) == 0
    assert len(visuals.leds) == n_leds and len(visuals.joints) == robot.nq


def test_visual_geometry_sits_on_the_dh_frames(params):
    """Joint spheres at the DH frame origins and LEDs at their flange positions, checked
    against an independent numpy product of thesis eq 3.3 (tolerance 1e-12 m); offset
    cylinders as long as |d_i| and |a_i| (1e-15 m)."""
    diagram, plant, scene_graph, robot, visuals = _plant_with_visuals(params)
    q = np.array([0.3, 0.9, -0.4, 0.7, -1.2, 0.5])
    context = diagram.CreateDefaultContext()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q)
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))

    T = np.eye(4)
    for i, jp in enumerate(params.joints):
        # The sphere of joint i+1 sits at the origin of DH frame i.
        p_sphere = query.GetPoseInWorld(visuals.joints[i]).translation()
        assert np.allclose(p_sphere, T[:3, 3], atol=1e-12), (i + 1, p_sphere, T[:3, 3])
        theta = jp.sign * q[i] + jp.theta_offset + jp.zero_offset
        T = T @ dh_transform(theta, jp.d, jp.a, jp.alpha)
    for led, gid in zip(params.tool.leds, visuals.leds, strict=True):
        expected = (T @ np.r_[led, 1.0])[:3]
        assert np.allclose(query.GetPoseInWorld(gid).translation(), expected, atol=1e-12)

    inspector = scene_graph.model_inspector()
    for jp, ids in zip(params.joints, visuals.links, strict=True):
        lengths = sorted(inspector.GetShape(g).length() for g in ids)
        expected = sorted(v for v in (abs(jp.d), abs(jp.a)) if v > 1e-3)
        assert np.allclose(lengths, expected, atol=1e-15), (jp.name, lengths, expected)


def test_long_runs_are_subsampled_to_the_animation_rate():
    """Frame k shows the last sample at or before t0 + k/fps (exact, integer indices)."""
    t = 1.5 + np.arange(20000) * PERIOD  # 80.6 s, more than FULL_RATE_MAX_SAMPLES
    fps = playback_rate(t)
    assert fps == ANIMATION_FPS
    frames = animation_frames(t, fps)
    k = np.arange(frames.size)
    assert frames.size == int(np.floor((t[-1] - t[0]) * fps)) + 1
    assert np.all(t[frames] <= t[0] + k / fps + 1e-9)
    nxt = np.minimum(frames + 1, t.size - 1)
    assert np.all((t[nxt] > t[0] + k / fps) | (frames == t.size - 1))
    # A short run keeps every sample: one frame per sample.
    short = t[:50]
    assert np.array_equal(animation_frames(short, playback_rate(short)), np.arange(50))


def test_html_animation_of_a_run(params, tmp_path):
    run, t, q = _synthetic_run(params)
    run_dir = tmp_path / "run"
    write_run(run, run_dir)
    before = {p.name: p.read_bytes() for p in run_dir.iterdir()}
    ports_before = _listening_ports()

    out = show(run_dir=run_dir, html=tmp_path / "anim.html")
    gc.collect()

    assert out == tmp_path / "anim.html" and out.is_file()
    text = out.read_text(encoding="utf-8")
    assert len(text) > 10_000 and "<html" in text and "MeshCat" in text
    assert {p.name: p.read_bytes() for p in run_dir.iterdir()} == before, "input run changed"
    assert _listening_ports() == ports_before, "a Meshcat server outlived show()"

    # One frame per sample: the animation runs at 1/PERIOD fps, frame k shows sample k.
    _check_link_1_track(_html_animation(text), params, q, 1 / PERIOD)


def test_html_animation_of_a_long_run_is_subsampled(params, tmp_path):
    n = FULL_RATE_MAX_SAMPLES + 1000  # 16.1 s at 4.032 ms
    run, t, q = _synthetic_run(params, n_samples=n)
    write_run(run, tmp_path / "run")
    out = show(run_dir=tmp_path / "run", html=tmp_path / "anim.html")
    gc.collect()
    # Frame k (at k/30 s) shows the last sample at or before it: floor(k / (30 * PERIOD)).
    n_frames = int(np.floor(t[-1] * ANIMATION_FPS + 1e-9)) + 1
    shown = np.floor(np.arange(n_frames) / (ANIMATION_FPS * PERIOD) + 1e-9).astype(int)
    _check_link_1_track(_html_animation(out.read_text(encoding="utf-8")), params, q[shown],
                        ANIMATION_FPS)


def _check_link_1_track(animation, params, q, fps):
    """Frame k of link 1's tracks shows q[k] (one row per frame), at ``fps``.

    Body 1 carries DH frame 1: X_W1 = Rot_z(q_1) Trans_z(d_1) Trans_x(a_1) Rot_x(alpha_1)
    (eq 3.3; joint 1 has sign +1 and no offsets). Its quaternion is the product
    (cos(q/2) + k sin(q/2)) (cos(alpha/2) + i sin(alpha/2)), written by three.js as
    (x, y, z, w); its position is (a cos q, a sin q, d). Tolerance: rounding, 1e-12.
    """
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    assert all(abs(clip["fps"] - fps) < 1e-9 for clip in clips.values())
    link_1 = next(clip for path, clip in clips.items() if path.endswith("/robot/link_1"))
    tracks = {tr["name"]: tr["keys"] for tr in link_1["tracks"]}
    for keys in tracks.values():
        assert [key["time"] for key in keys] == list(range(len(q)))
    j1 = params.joints[0]
    assert j1.sign == 1 and j1.theta_offset == 0 and j1.zero_offset == 0
    ct, st = np.cos(q[:, 0] / 2), np.sin(q[:, 0] / 2)
    ca, sa = np.cos(j1.alpha / 2), np.sin(j1.alpha / 2)
    expected = np.column_stack([ct * sa, st * sa, st * ca, ct * ca])
    values = np.array([key["value"] for key in tracks[".quaternion"]])
    sign = np.sign(np.sum(values * expected, axis=1))[:, None]  # q and -q are one rotation
    assert np.allclose(values * sign, expected, atol=1e-12)
    p_expected = np.column_stack([j1.a * np.cos(q[:, 0]), j1.a * np.sin(q[:, 0]),
                                  np.full(len(q), j1.d)])
    assert np.allclose([key["value"] for key in tracks[".position"]], p_expected, atol=1e-12)


def test_static_html_of_the_start_configuration(tmp_path):
    ports_before = _listening_ports()
    out = show(html=tmp_path / "robot.html")
    gc.collect()
    text = out.read_text(encoding="utf-8")
    assert len(text) > 10_000 and "<html" in text
    commands = b"".join(_html_commands(text))
    assert b"/robot/link_6" in commands and b"/robot/base" in commands, "robot not drawn"
    assert b"set_animation" not in commands, "no run given, yet an animation was written"
    assert _listening_ports() == ports_before


def test_run_without_encoder_columns_is_refused(params, tmp_path):
    run, _, _ = _synthetic_run(params, n_samples=10)
    run.axis = {c: v for c, v in run.axis.items() if not re.fullmatch(r"q_\d+", c)}
    run_dir = tmp_path / "no_q"
    write_run(run, run_dir, validate=False)
    with pytest.raises(ValueError, match=r"no encoder position columns \(q_1") as err:
        show(run_dir=run_dir, html=tmp_path / "never.html")
    assert str(run_dir) in str(err.value)
    assert not (tmp_path / "never.html").exists()

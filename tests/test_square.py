"""The ABB-style square end to end: planner, station, safety stops, the written run."""

import json

import numpy as np
import pytest

from cornerlab.diagrams.experiment import SimulationStopped
from cornerlab.diagrams.square import SquareStudyConfig, run_square
from cornerlab.models.robot_params import default_robot
from cornerlab.planning.abb_movel import plan_square_movel
from cornerlab.planning.square import SquareConfig, distance_to_polyline
from cornerlab.runs.run_format import read_run


def test_distance_to_polyline_closed_form():
    square = SquareConfig()
    c = square.corners()
    # A point 1 mm above the middle of side 1 and one 2 mm outside corner 2 diagonally.
    mid = 0.5 * (c[0] + c[1]) + [0, 0, 1e-3]
    outside = c[2] + np.array([2e-3, 2e-3, 0.0]) / np.sqrt(2)
    np.testing.assert_allclose(distance_to_polyline([mid, outside], c), [1e-3, 2e-3], atol=1e-15)


def _brute_closest(points, vertices):
    """Every point against every segment, written here: the search the k-d tree prunes."""
    p, v = np.atleast_2d(points), np.asarray(vertices, float)
    best, foot = np.full(len(p), np.inf), np.full(p.shape, np.nan)
    for a, b in zip(v[:-1], v[1:], strict=True):
        ab = b - a
        t = np.clip((p - a) @ ab / max(ab @ ab, 1e-300), 0.0, 1.0)
        q = a + t[:, None] * ab
        d = np.linalg.norm(p - q, axis=1)
        closer = d < best  # strict: the first segment of equals, as closest_on_polyline
        best[closer], foot[closer] = d[closer], q[closer]
    return best, foot


@pytest.mark.parametrize("case", ["circle", "square_with_dwell", "far_points", "zigzag"])
def test_closest_on_polyline_equals_every_segment_searched(case, monkeypatch):
    """The k-d tree's pruned search returns the distance and foot of the search over every
    segment (to 1e-15 m: the two evaluate the same formula in other orders), on a dense
    circle (the friction validation's orbit), a square that dwells at its corners (repeated
    vertices, zero-length segments), points far off (where the bound fails and the points
    are searched over every segment) and a zigzag (nearest midpoint != nearest segment)."""
    from cornerlab.planning import square as sq

    rng = np.random.default_rng(7)
    corners = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0], [0, 0, 0]], float)
    dwell = np.vstack([np.vstack([np.repeat(corners[i][None], 60, axis=0),
                                  np.linspace(corners[i], corners[i + 1], 400, endpoint=False)])
                       for i in range(4)] + [corners[:1]])
    th = np.linspace(0.0, 2 * np.pi, 3970)
    circle = np.c_[0.15 * np.cos(th), 0.15 * np.sin(th), np.full(th.shape, 0.5)]
    zigzag = np.c_[np.linspace(0, 1, 300), 0.05 * (np.arange(300) % 2), np.zeros(300)]
    vertices, points = {
        "circle": (circle, circle + rng.normal(0, 1e-3, circle.shape)),
        "square_with_dwell": (dwell, dwell + rng.normal(0, 2e-3, dwell.shape)),
        "far_points": (dwell, rng.uniform(-0.5, 0.6, (300, 3))),
        "zigzag": (zigzag, rng.uniform(-0.1, 1.1, (1500, 3)) * [1, 0.1, 0.1]),
    }[case]
    searched_all = []
    full = sq._closest_on_segments
    monkeypatch.setattr(sq, "_closest_on_segments",
                        lambda p, a, b: searched_all.append(len(p)) or full(p, a, b))
    d, foot = sq.closest_on_polyline(points, vertices)
    want_d, want_foot = _brute_closest(points, vertices)
    np.testing.assert_allclose(d, want_d, rtol=0, atol=1e-15)
    np.testing.assert_allclose(foot, want_foot, rtol=0, atol=1e-15)
    if case == "far_points":
        assert searched_all and 0 < searched_all[0] <= len(points)  # the fallback ran
    if case == "circle":
        assert not searched_all  # every point settled by the bound


def test_movel_respects_velocity_limits_and_stops_at_corners():
    params = default_robot()
    square = SquareConfig()
    ref = plan_square_movel(params, square)
    limits = np.array([j.velocity_limit for j in params.joints])
    assert np.all(np.abs(ref.qd) <= limits), "Table 2.2 velocity limits"
    # "fine": the reference is at rest at every corner (side changes) and at the end.
    change = np.flatnonzero(np.diff(ref.side) != 0)
    for k in change:
        np.testing.assert_allclose(ref.qd[k], 0.0, atol=1e-12)
        np.testing.assert_allclose(ref.qd[k + 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(ref.qd[-1], 0.0, atol=1e-12)
    # The planned wrist centre follows the square edges exactly (3-DOF IK, 1e-12 m).
    from cornerlab.kinematics.forward import forward_points

    wrist = np.array([forward_points(params, q)["wrist_center"] for q in ref.q[::25]])
    assert distance_to_polyline(wrist, square.corners()).max() < 1e-12
    # Near-constant speed: the cruise speed is the programmed one (fig 5.5).
    moving = ref.side >= 0
    speeds = []
    for q, qd in zip(ref.q[moving][::50], ref.qd[moving][::50], strict=True):
        from cornerlab.kinematics.wrist3dof import wrist_center_jacobian

        speeds.append(np.linalg.norm(wrist_center_jacobian(params, q[:3]) @ qd[:3]))
    assert max(speeds) == pytest.approx(0.05, rel=1e-9)


@pytest.fixture(scope="module")
def abb_square(tmp_path_factory):
    out = tmp_path_factory.mktemp("square")
    outcome = run_square(SquareStudyConfig(), out, progress=False)
    return out, outcome


def test_square_errors_and_report(abb_square):
    out, outcome = abb_square
    report = json.loads((out / "report.json").read_text())
    assert report["controller"] == "abb"
    assert report["complete"] is True
    for key in ("encoder_max_path_error_m", "encoder_rms_path_error_m",
                "camera_max_path_error_m", "camera_rms_path_error_m"):
        assert np.isfinite(report[key]) and report[key] > 0
    # Encoder path error well below 1 mm (the thesis measured 56 um for ABB).
    assert report["encoder_max_path_error_m"] < 2e-4
    assert report["encoder_rms_path_error_m"] < report["encoder_max_path_error_m"]
    # The camera adds its 21 um/axis noise: its RMS error cannot be below the noise's
    # RMS distance to a line, sqrt(2)*sigma = 30 um (less 10 % for sampling).
    assert report["camera_rms_path_error_m"] > 0.9 * np.sqrt(2) * 37e-6 / np.sqrt(3)
    assert len(report["per_side"]) == 4
    for name in ("encoder_error_along_path.png", "camera_xy_path.png"):
        assert (out / name).stat().st_size > 10_000


def test_square_run_round_trips_and_lags_three_samples(abb_square):
    out, outcome = abb_square
    run = read_run(out / "run")
    for key, values in outcome.run.axis.items():
        np.testing.assert_array_equal(run.axis[key], values, err_msg=key)
    np.testing.assert_array_equal(run.camera["x"], outcome.run.camera["x"])
    assert run.meta.complete and run.meta.period == pytest.approx(0.004032)
    # The measured position lags the reference by the axis computer's 3 samples
    # (thesis 4.1.2): the shifted error is far smaller than the unshifted one.
    q_ref, q = run.matrix("q_ref"), run.matrix("q")
    lag = {s: np.abs(q_ref[:len(q) - s, 0] - q[s:, 0]).max() for s in range(6)}
    assert min(lag, key=lag.get) == 3, lag


def test_unstable_gains_stop_the_run_and_keep_the_partial_run(tmp_path):
    config = SquareStudyConfig()
    config.station.axis.kv = [kv * 60 for kv in config.station.axis.kv]  # Kv'T/J >> 2
    with pytest.raises(SimulationStopped, match="tracking error .* unstable gains"):
        run_square(config, tmp_path, progress=False)
    run = read_run(tmp_path / "run")
    assert run.meta.complete is False
    assert "safety stop" in run.meta.stop_reason
    assert 0 < run.t[-1] < 1.0, "stopped early, partial run kept"


def test_joint_driven_past_its_limit_stops(tmp_path):
    from cornerlab.diagrams.experiment import make_run, player, run_experiment
    from cornerlab.kinematics.dynamics import RobotDynamics
    from cornerlab.runs.run_format import write_run

    params = default_robot()
    T, steps = 0.004032, 400
    q = np.tile([0.0, 1.0592, 0.7031, 0.0, -1.9, 0.0], (steps, 1))
    q[:, 4] = np.linspace(-1.9, -2.1, steps)  # joint 5 commanded past -2.0071
    qd = np.zeros_like(q)
    qd[:, 4] = -0.2 / (steps * T)
    dyn = RobotDynamics.from_params(params)
    tau = np.array([dyn.gravity(x) for x in q])
    result = run_experiment(params, player(T, q, qd, tau), None, steps * T, q[0], tau[0])
    assert not result.complete
    assert "joint 5" in result.stop_reason and "left its range" in result.stop_reason
    run = make_run(params, SquareStudyConfig(), result, "abb", "limit-test")
    write_run(run, tmp_path / "run")
    assert read_run(tmp_path / "run").meta.complete is False

"""The motor encoders' dead time: the model's compiled shift register (systems/
encoder_delay.py), the station that carries it, and the diagnosis that names it when the
camera shares the axis clock (catalog entry encoder_delay)."""

import numpy as np
import pytest
import yaml

from cornerlab.diagnosis.experiments import ExperimentConfig
from cornerlab.systems.encoder_delay import delay_steps, make_encoder_delay, set_history

H = 0.001008  # s, the station's plant step


def _step_through(system, inputs, history):
    """Outputs y_k for inputs u_k, stepping the discrete system by hand: the output at
    t_k is read before the update at t_k (Drake's order: all updates at t_k see the
    state before them)."""
    context = system.CreateDefaultContext()
    set_history(system, context, history)
    out = []
    for u in inputs:
        system.get_input_port().FixValue(context, u)
        out.append(system.get_output_port().Eval(context).copy())
        update = system.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(update.get_vector().CopyToVector())
    return np.array(out)


@pytest.mark.parametrize("delay", [0.0, 0.4 * H, H, 2.7 * H, 6.0 * H])
def test_a_ramp_comes_out_exactly_delay_seconds_late(delay):
    """Closed form: linear interpolation is exact on a ramp, so once the history is past,
    y(t_k) = a (t_k - delay) on every encoder, to 1e-12 rad."""
    slopes = np.array([0.3, -1.1, 2.0])
    t = H * np.arange(40)
    u = t[:, None] * slopes
    y = _step_through(make_encoder_delay(3, delay, H), u, history=u[0])
    settled = t >= delay + H
    np.testing.assert_allclose(y[settled], (t[settled, None] - delay) * slopes, atol=1e-12)
    # Before the first sample is old enough the encoders read the standing position.
    before = t < np.floor(delay / H + 1e-9) * H
    np.testing.assert_allclose(y[before], np.zeros((before.sum(), 3)), atol=1e-12)


def test_delay_steps_splits_whole_and_fraction_and_refuses_bad_values():
    assert delay_steps(3 * H, H) == (3, 0.0)  # 3.0000000001 steps are 3 steps
    whole, fraction = delay_steps(2.25 * H, H)
    assert whole == 2 and fraction == pytest.approx(0.25)
    for bad in (-1e-3, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="encoder_delay must be a finite number"):
            delay_steps(bad, H)


def _encoder_lag(delay):
    """(lag, max error): the lag that best maps the plant's logged joint-1 angle onto the
    axis computer's logged encoder reading, q_enc(t_k) = q(t_k - lag), on a 0.05 ms grid,
    in the station on the constant-velocity experiment."""
    from cornerlab.diagnosis.experiments import experiment_reference
    from cornerlab.diagrams.experiment import run_reference
    from cornerlab.models.robot_params import load_robot

    robot = load_robot("irb1600")
    robot.effects.encoder_delay = delay
    reference, gains = experiment_reference("constant-velocity", robot,
                                            ExperimentConfig(duration=2.0))
    result = run_reference(robot, reference, gains=gains or None)
    t, q_enc = result.axis["t"], result.axis["q_1"]
    t_true, q_true = result.true_state["t"], result.true_state["q_true_1"]
    inside = (t > 0.5) & (t < t[-1] - 0.5)
    assert np.ptp(q_true[(t_true > 0.5) & (t_true < t[-1] - 0.5)]) > 0.1  # it moves
    lags = np.arange(-2e-3, 8e-3, 5e-5)
    errors = [np.abs(q_enc - np.interp(t - lag, t_true, q_true))[inside].max() for lag in lags]
    best = int(np.argmin(errors))
    return lags[best], errors[best]


def test_station_encoders_lag_the_true_motion_by_the_delay():
    """In the whole station the encoders trail the plant's own joint angle by the
    modelled 3.5 ms more than without it (the logs' own alignment, the same in both runs,
    cancels), within 0.1 ms; at the best lag the reading is the motion to 1e-5 rad (the
    plant's 4.032 ms log interpolated linearly)."""
    delay = 3.5e-3
    lag0, err0 = _encoder_lag(0.0)
    lag, err = _encoder_lag(delay)
    assert abs((lag - lag0) - delay) <= 1e-4, (lag, lag0)
    assert err < 1e-5 and err0 < 1e-5, (err, err0)


def _fractional_delay_run(tmp_path, steps, seed, experiment="constant-velocity"):
    from cornerlab.truths.library import Truth
    from cornerlab.truths.twin import make_truth_run

    return make_truth_run(experiment, Truth("fractional_delay", None, steps), tmp_path / "t",
                          seed=seed, experiment_config=ExperimentConfig(duration=3.0))


def test_fractional_encoder_delay_truth_is_named_with_its_dead_time(tmp_path):
    """The truth library's fractional delay (its own Python LeafSystem: 0.5-6 plant steps,
    drawn here) on a lab-twin run whose camera shares the axis clock: named
    `encoder_delay`, nothing else, dead time within 2 sigma, camera channel better."""
    from cornerlab.diagnosis.diagnose import diagnose

    rng = np.random.default_rng(20261221)
    steps = float(np.exp(rng.uniform(np.log(0.5), np.log(6.0))))
    run = _fractional_delay_run(tmp_path, steps, seed=int(rng.integers(1, 10_000)))
    report = diagnose([run], tmp_path / "d", progress=False, plots=False)
    named = [(c["effect"], c["joint"]) for c in report["causes"]]
    assert named == [("encoder_delay", None)], named
    cause = report["causes"][0]
    got, sigma = cause["parameters"]["encoder_delay"], cause["uncertainty"]["encoder_delay"]
    assert abs(got - steps * H) <= 2 * sigma, (got, steps * H, sigma)
    assert report["gain"]["camera"] > 0.2, report["gain"]


def test_on_the_cameras_own_clock_the_dead_time_is_the_clock_offset(tmp_path):
    """The same dead time with the camera on its own clock: a lead of the tool over the
    encoders is then indistinguishable from the camera's clock offset, so nothing is
    named and the offset takes the dead time (within 0.5 ms)."""
    from cornerlab.diagnosis.diagnose import diagnose

    steps = 3.0
    run = _fractional_delay_run(tmp_path, steps, seed=11)
    meta = yaml.safe_load((run / "run.yaml").read_text())
    assert meta["camera_clock"] == "shared"  # the lab twin's camera is on the axis clock
    meta["camera_clock"] = "own"
    (run / "run.yaml").write_text(yaml.safe_dump(meta))
    report = diagnose([run], tmp_path / "d", progress=False, plots=False)
    assert not [c for c in report["causes"] if c["effect"] == "encoder_delay"], report["causes"]
    (offset,) = report["camera_clock_offset_s"].values()
    # t_true = t_camera - offset: the camera seems to stamp its samples a dead time early.
    assert abs(-offset - steps * H) < 5e-4, offset

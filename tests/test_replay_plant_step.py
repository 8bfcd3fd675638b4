"""The replay's plant step (diagnosis/replay.py): which step, and what it changes.

Three facts: Drake's order of a discrete plant's step and the other discrete systems'
updates (why the replayed link encoders are taken one plant step late), the rule for the
step, and that the KR300's replay at 0.8 ms matches its 0.2 ms replay far below what the
run itself can resolve (its torque log's noise).
"""

import numpy as np
import pytest

from cornerlab.diagnosis.kuka_study import default_data_dir
from cornerlab.diagnosis.replay import plant_steps_per_period


def test_an_update_at_t_reads_the_state_after_the_plants_step_at_t():
    """A periodic discrete update at t_k reads x(t_k + h) from a discrete MultibodyPlant,
    while a LogVectorOutput's record stamped t_k holds x(t_k); the replay's link channel
    relies on this (it interpolates the state log at t + h)."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    from cornerlab.models.robot_params import load_robot
    from cornerlab.models.robot_plant import add_robot

    h, k = 2e-4, 4

    class Sampler(LeafSystem):
        def __init__(self):
            super().__init__()
            self.x = self.DeclareVectorInputPort("x", 12)
            state = self.DeclareDiscreteState(12)
            self.DeclarePeriodicDiscreteUpdateEvent(k * h, 0.0, self._update)
            self.DeclareStateOutputPort("read", state)

        def _update(self, context, discrete_state):
            discrete_state.get_mutable_vector().SetFromVector(self.x.Eval(context))

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(h))
    add_robot(plant, load_robot("kr300"))
    plant.Finalize()
    builder.Connect(builder.AddSystem(ConstantVectorSource(np.zeros(6))).get_output_port(),
                    plant.get_actuation_input_port())
    sampler = builder.AddSystem(Sampler())
    builder.Connect(plant.get_state_output_port(), sampler.x)
    every_step = LogVectorOutput(plant.get_state_output_port(), builder, h)
    read = LogVectorOutput(sampler.get_output_port(), builder, k * h)
    simulator = Simulator(builder.Build())
    plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()),
                       [0.0, -1.2, 1.2, 0.0, 0.5, 0.0])  # falls under gravity: q moves
    simulator.AdvanceTo(40 * h)
    x = every_step.FindLog(simulator.get_context()).data()  # column m: x(m h)
    got = read.FindLog(simulator.get_context()).data()  # column i + 1: the update at i k h
    moved = np.abs(x[1, 5] - x[1, 4])
    assert moved > 1e-8  # one step moves joint 2 measurably: the test can tell them apart
    for i in range(1, 8):
        np.testing.assert_array_equal(got[:, i + 1], x[:, i * k + 1])  # x(t_k + h), exactly
        assert np.abs(got[1, i + 1] - x[1, i * k]) > 0.5 * moved  # not x(t_k)


def test_the_plant_step_is_the_stations_or_the_drives_period():
    from cornerlab.diagrams.station import StationConfig
    from cornerlab.systems.axis_computer import ABB_SAMPLE_PERIOD

    step = StationConfig().plant_time_step
    assert step == ABB_SAMPLE_PERIOD / 4
    assert plant_steps_per_period(ABB_SAMPLE_PERIOD) == 4  # the thesis' 1.008 ms
    assert plant_steps_per_period(0.0008) == 1  # the KR300's drive: 0.8 ms
    assert plant_steps_per_period(0.002) == 2  # 1 ms
    assert plant_steps_per_period(2.5 * step) == 3
    assert plant_steps_per_period(ABB_SAMPLE_PERIOD, max_step=2.016e-3) == 2  # a coarser station
    for period in (1e-4, 8e-4, 2e-3, 4.032e-3, 1.2e-2):
        k = plant_steps_per_period(period)
        assert period / k <= step * (1 + 1e-9)
        assert k == 1 or period / (k - 1) > step  # the fewest such steps


def test_rigid_replay_links_are_its_encoders(monkeypatch):
    """On a model with rigid joints and no encoder error, the replayed link encoders are
    the replayed motor encoders: exactly at a step of one controller period, and within
    the state log's linear interpolation (|a| h (T - h) / 2) at 4 steps per period; a
    link channel one plant step late would be |v| h off."""
    from cornerlab.data import LAB_TWIN_RUN, shipped_path
    from cornerlab.diagnosis import replay as rp
    from cornerlab.diagnosis.drive_settings import drive_settings
    from cornerlab.models.robot_params import load_robot
    from cornerlab.runs.run_format import read_run

    run = read_run(shipped_path(LAB_TWIN_RUN, "run"))
    model = load_robot("irb1600")
    assert not model.effects.transmissions and not model.effects.encoder_delay
    replay = rp.replay_run(run, model)
    assert replay.complete
    offsets = np.array([j.zero_offset for j in model.joints])
    T = run.meta.period
    h = T / plant_steps_per_period(T)
    v = np.gradient(replay.q, replay.t, axis=0)
    a = np.gradient(v, replay.t, axis=0)
    # The motor encoders are quantized (counts per motor turn, through the gear): half a
    # count on top of the interpolation.
    counts = drive_settings(run).axis.encoder_counts_per_rev
    ratios = np.array([j.gear_ratio for j in model.joints])
    half_count = (np.pi / (counts * ratios)).max() if counts else 0.0
    bound = np.abs(a).max() * h * (T - h) / 2 + half_count + 1e-12
    one_step_late = np.abs(v).max() * h
    assert one_step_late > 20 * bound
    assert np.abs(replay.q_link - offsets - replay.q).max() < bound

    # One plant step per period: the state log's record is the encoders' reading itself
    # (up to the encoders' quantization).
    monkeypatch.setattr(rp, "plant_steps_per_period", lambda period, max_step=None: 1)
    coarse = rp.replay_run(run, model)
    np.testing.assert_allclose(coarse.q_link - offsets, coarse.q, atol=half_count + 1e-12,
                               rtol=0)


@pytest.mark.skipif(not (default_data_dir() / "A").exists(),
                    reason=f"KUKA KR300 data not found in {default_data_dir()}")
def test_kr300_replay_at_its_drives_period_matches_four_steps(tmp_path, monkeypatch):
    """Run A replayed through the nominal KR300 at 0.8 ms (the rule) and at 0.2 ms (four
    steps per drive period, before 2026-12-22): encoders and links within 2e-5 rad (the
    run's encoder residuals are 2e-3 to 5e-2 rad), torques within 10 % of the torque log's
    noise per joint, in RMS (measured: 0.2-2.2 N m against 5-121 N m)."""
    from cornerlab.diagnosis import replay as rp
    from cornerlab.diagnosis.channels.whitening import robust_sigma
    from cornerlab.diagnosis.diagnose import load_belief
    from cornerlab.diagnosis.kuka_study import find_runs
    from cornerlab.importers.kuka_kr300 import import_kuka_run
    from cornerlab.runs.run_format import read_run

    run = read_run(import_kuka_run(find_runs()["A"], tmp_path / "A"))
    belief = load_belief([run], None)
    assert rp.plant_steps_per_period(0.0008) == 1
    rule = rp.replay_run(run, belief)
    monkeypatch.setattr(rp, "plant_steps_per_period", lambda period, max_step=None: 4)
    fine = rp.replay_run(run, belief)
    assert rule.complete and fine.complete
    assert np.abs(rule.q - fine.q).max() < 2e-5
    assert np.abs(rule.q_link - fine.q_link).max() < 2e-5
    tau = run.matrix("tau")[:len(fine.tau)]
    noise = np.array([robust_sigma(tau[:, j]) for j in range(tau.shape[1])])
    rms = np.sqrt(np.mean((rule.tau - fine.tau) ** 2, axis=0))
    assert np.all(rms < 0.1 * noise), (rms, noise)

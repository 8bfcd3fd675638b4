"""A fitted gap's gear stiffness, chosen on the fitting rows' fast band (diagnosis/gap_gear.py).

The choice is checked against synthetic replays whose fast band is known in closed form
(a 50 Hz sine of amplitude A has RMS A / sqrt(2) above the 20 Hz cutoff), and end to end
on the sweep case that showed the need: seed 10's case 13, a 0.70 mrad gap on axis 1 on a
5e5 N m/rad gear during a sine, rejected before the choice existed (its replay on the
catalog's 4.25e5 N m/rad gear rattled where the run did not).
"""

import json
import types

import numpy as np
import pytest

from cornerlab.diagnosis.catalog import _apply_backlash, _transmission
from cornerlab.diagnosis.channels.whitening import Candidate
from cornerlab.diagnosis.gap_gear import choose_gap_gears, fast_band_rms
from cornerlab.diagnosis.selection import FittedEffect
from cornerlab.models.robot_params import default_robot
from cornerlab.runs.contract import IRB1600_PERIOD

N = 1240  # 5 s of 4.032 ms samples
T = np.arange(N) * IRB1600_PERIOD
FIT = (np.arange(N) // 124) % 3 == 0  # blocks of 0.5 s: a third fit, a third select
SELECT = (np.arange(N) // 124) % 3 == 1


TAU_GEAR = 15.0  # N m: the gear torque's magnitude (a square wave: it reverses each second)


def _signals():
    tau = np.zeros((N, 6))
    tau[:, 0] = TAU_GEAR * np.where((T // 1.0) % 2 == 0, 1.0, -1.0)
    return [types.SimpleNamespace(period=IRB1600_PERIOD, fit=FIT, select=SELECT, t=T,
                                  camera_fit=None, tau=tau, qdd=np.zeros((N, 6)))]


def _residual(torque_1):
    torque = np.zeros((N, 6))
    torque[:, 0] = torque_1
    return types.SimpleNamespace(t=T, torque=torque, camera=None)


def _gap(width=7e-4, joint=1):
    cand = Candidate(effect="backlash", joint=joint, channel="camera",
                     param_names=["backlash"], X=np.zeros((N, 1)), apply=_apply_backlash(joint))
    return FittedEffect(cand, np.array([width]), np.array([1e-5]), 100.0, 0.3)


def _replays(catalog_rattle, stiffest_rattle, seen):
    """replay_all(model): a 50 Hz rattle of the given amplitude on each gear, recorded."""
    def replay_all(model):
        tr = _transmission(model, 1)
        seen.append((tr.stiffest, tr.stiffest_margin))
        a = stiffest_rattle if tr.stiffest_margin else catalog_rattle
        return [_residual(a * np.sin(2 * np.pi * 50.0 * T) + 0.3 * np.sin(2 * np.pi * T))]

    return replay_all


H = IRB1600_PERIOD / 4  # the IRB 1600's plant step: 1.008 ms


def test_fast_band_rms_of_a_50_hz_sine_is_its_amplitude_over_root_two():
    res = [_residual(2.0 * np.sin(2 * np.pi * 50.0 * T) + 5.0 * np.sin(2 * np.pi * T))]
    # The 1 Hz motion is below the 20 Hz cutoff: only the 50 Hz part is left (1 %).
    assert fast_band_rms(_signals(), res, 1, 20.0) == pytest.approx(2.0 / np.sqrt(2), rel=0.01)


def test_a_gap_moves_to_the_stiffest_gear_when_its_replay_rattles_less_there():
    seen = []
    out, records = choose_gap_gears(_signals(), default_robot(), [_gap()],
                                    _replays(15.0, 2.0, seen), H, 0)
    record = records["backlash[1]"]
    low, high = record["stiffness_n_m_per_rad"]
    assert low < high == pytest.approx(5e5)
    assert record["torque_fast_band_fit_rms_n_m"] == pytest.approx(
        [15.0 / np.sqrt(2), 2.0 / np.sqrt(2)], rel=0.02)
    assert record["chosen_n_m_per_rad"] == high
    # The width's sigma from the gear: 2 mean|tau_gear| |1/k_0 - 1/k_1|.
    assert record["width_sigma_from_gear_rad"] == pytest.approx(
        2 * TAU_GEAR * (1 / low - 1 / high), rel=1e-12)
    model = default_robot()
    out[0].candidate.apply(model, out[0].params)
    tr = _transmission(model, 1)
    assert (tr.stiffest, tr.stiffest_margin, tr.backlash) == (True, 0.95, pytest.approx(7e-4))
    assert seen == [(True, 0.0), (True, 0.95)]  # one replay on each gear


def test_a_gap_stays_on_the_catalogs_gear_unless_the_fast_band_drops_by_the_margin():
    # 12 % less than the catalog gear's: below the 15 % margin, the catalog's gear stays.
    out, records = choose_gap_gears(_signals(), default_robot(), [_gap()],
                                    _replays(10.0, 8.8, []), H, 0)
    assert records["backlash[1]"]["chosen_n_m_per_rad"] == records["backlash[1]"][
        "stiffness_n_m_per_rad"][0]
    model = default_robot()
    out[0].candidate.apply(model, out[0].params)
    assert _transmission(model, 1).stiffest


def test_other_causes_and_gaps_on_the_models_own_elastic_gear_are_left_alone():
    belief = default_robot()
    _transmission(belief, 1).stiffness = 2e5  # the model already has an elastic gear
    other = FittedEffect(Candidate(effect="joint_offset", joint=2, channel="camera",
                                   param_names=["offset"], X=np.zeros((N, 1)),
                                   apply=lambda m, p: None),
                         np.array([1e-3]), np.array([1e-5]), 50.0, 0.2)
    gap = _gap()
    out, records = choose_gap_gears(_signals(), belief, [other, gap],
                                    _replays(15.0, 2.0, []), H, 0)
    assert out[0] is other and out[1] is gap and records == {}


def test_seed_10_case_13s_gap_is_named_with_its_width_on_a_gear_it_does_not_rattle_on(
        tmp_path):
    """The run does not rattle, so the named gap must sit on a gear on which its replay
    does not either. Which gear that is turns on the fitted width: the diagnosis of
    b9f3959 (a quintic derivative filter everywhere) fitted 0.6875 mrad, quiet on the
    catalog's gear and rattling on the stiffer; today's fit rattles on the catalog's."""
    from cornerlab.sweeps.detection import DetectionSweepConfig, draw_case, run_case

    case = draw_case(DetectionSweepConfig(seed=10), 13)
    assert (case["truth"]["name"], case["truth"]["joint"], case["experiment"]) == (
        "backlash", 1, "sine")
    row = run_case(case, str(tmp_path))
    report = json.loads((tmp_path / "cases" / "case0013" / "diagnosis" / "report.json")
                        .read_text(encoding="utf-8"))
    gap = [c for c in report["causes"] if c["effect"] == "backlash" and c["joint"] == 1]
    assert row["detected"] and len(gap) == 1
    # The hidden width within 2 sigma of the reported one (calibration_z).
    assert abs(row["calibration_z"]) < 2.0
    record = gap[0]["gap_gear"]
    rms = record["torque_fast_band_fit_rms_n_m"]
    chosen = int(np.argmin(rms))  # the two differ ten-fold: the rule's 15 % is no matter
    assert rms[chosen] < 2.0 < rms[1 - chosen]  # N m above 20 Hz; the belief's: 1.44
    assert record["chosen_n_m_per_rad"] == pytest.approx(record["stiffness_n_m_per_rad"][chosen])

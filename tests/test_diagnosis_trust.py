"""The diagnosis on data it did not make, and its honesty about what it cannot name.

Each case hides something in a lab-twin run (seeds and magnitudes drawn here) and hands
only the run folder to `diagnose`:

  * a joint-3 zero offset on a gear whose torque never reverses: an offset and a dead
    zone have the same camera signature there. With the sign a dead zone can mimic, the
    two form one alias group (the prior's joint_offset named, the separating experiment
    given, nothing impossible named, no channel worse); with the other sign the dead
    zone would need a negative width and is rejected, saying so;
  * a cogging ripple on joint 1 (no catalog entry has that form), written here into the
    logged torque: nothing is named on joint 1, and `unexplained` holds joint 1's torque
    with a character periodic in joint 1's position;
  * a run whose logged gains make the loop unstable: the replay stops and the diagnosis
    ends with an error naming the run, never a report of NaN;
  * a gap on axis 1 whose motor rattles (a limit cycle of a slower drive): the torque's
    fast oscillation is no sensor noise, and the gap is named from its amplitude.
"""

import json

import numpy as np
import pytest

from cornerlab.diagnosis.catalog import CATALOG, HiddenEffect, reverses, smooth_sign
from cornerlab.diagnosis.diagnose import ReplayStopped, diagnose
from cornerlab.diagnosis.experiments import START_Q, ExperimentConfig
from cornerlab.diagnosis.lab_twin import make_lab_data

SHORT = ExperimentConfig(duration=4.0)
# A channel is "not worse" when its held-out gain is above -2 % (the replay's noise on
# the scored blocks; the verification's own tolerance is 2 % + 0.1 noise).
NOT_WORSE = -0.02


def joint3_gravity_sign():
    """Sign of joint 3's resting torque at the sine experiment's centre (belief)."""
    from cornerlab.diagnosis.drive_settings import holding_torque
    from cornerlab.models.robot_params import default_robot

    return float(np.sign(holding_torque(default_robot(), START_Q)[2]))


def admissible(cause):
    """Every parameter of the resulting model within the catalog's bounds."""
    p = cause["parameters"]
    checks = {"backlash": lambda: p["backlash"] >= 0,
              "joint_elasticity": lambda: p["compliance"] > 0,
              "payload": lambda: p["mass_delta"] > -1e9,
              "hidden_integrator": lambda: p["hidden_ki"] >= 0}
    return checks.get(cause["effect"], lambda: True)()


def offset_case(tmp_path, sign, experiment):
    """A joint-3 offset of 0.6-1.2 mrad whose sign relative to the gear torque is `sign`
    (+1: a dead zone would need a positive width, -1: a negative one)."""
    rng = np.random.default_rng(20261216)
    magnitude = float(rng.uniform(0.6e-3, 1.2e-3))
    # Dead zone on a one-flank gear: link = motor - (b/2) sign(tau); an offset d gives
    # link = motor + d, so b = -2 d sign(tau): b > 0 needs d of the opposite sign.
    delta = -sign * joint3_gravity_sign() * magnitude
    seed = int(rng.integers(1, 10_000))
    run = make_lab_data(experiment, [HiddenEffect("joint_offset", 3, delta)], tmp_path / "lab",
                        seed=seed, experiment_config=SHORT)
    from cornerlab.runs.run_format import read_run

    tau3 = read_run(run).matrix("tau")[:, 2]
    assert not reverses(smooth_sign(tau3)), "joint 3's gear torque reverses: not the case"
    return delta, diagnose([run], tmp_path / "diagnosis", progress=False, plots=False)


def test_offset_and_dead_zone_on_a_one_flank_gear_are_one_alias_group(tmp_path):
    """On the square (the issue's case: slow moves, joint 3's gear torque 5-17 N m) the
    two signatures are equal to 1e-12; on the sine run the torque dips close enough to
    zero (accelerations) that a dead zone would show, and they separate."""
    delta, report = offset_case(tmp_path, +1, "square")
    groups = [a for a in report["aliases"]
              if {"effect": "joint_offset", "joint": 3} in a["members"]]
    assert groups, report["aliases"]
    group = groups[0]
    assert {"effect": "backlash", "joint": 3} in group["members"], group
    assert group["preferred"] == {"effect": "joint_offset", "joint": 3}
    assert "reverse joint 3's gear torque" in group["separating_experiment"]
    named = {(c["effect"], c["joint"]): c for c in report["causes"]}
    assert ("joint_offset", 3) in named and ("backlash", 3) not in named, named.keys()
    # The named offset within 10 % of the hidden one (camera noise 21 um per axis).
    assert named[("joint_offset", 3)]["parameters"]["zero_offset"] == pytest.approx(
        delta, rel=0.1)
    assert all(admissible(c) for c in report["causes"])
    assert all(g is None or g > NOT_WORSE for g in report["gain"].values()), report["gain"]
    assert report["gain"]["camera"] > 0.5


def test_a_dead_zone_that_would_need_a_negative_width_is_rejected(tmp_path):
    delta, report = offset_case(tmp_path, -1, "sine")
    named = {(c["effect"], c["joint"]) for c in report["causes"]}
    assert ("joint_offset", 3) in named and ("backlash", 3) not in named, named
    reasons = [r["reason"] for r in report["rejected"]
               if (r["effect"], r["joint"]) == ("backlash", 3)]
    assert reasons and "needs backlash < 0" in reasons[0], report["rejected"]
    assert not any({"effect": "backlash", "joint": 3} in a["members"]
                   for a in report["aliases"])
    assert all(g is None or g > NOT_WORSE for g in report["gain"].values()), report["gain"]


def test_cogging_ripple_is_unexplained_and_periodic_in_joint_1(tmp_path):
    """A position-periodic torque (cogging) added to joint 1's logged torque — written
    here, not with catalog code: tau_1 += A sin(2 pi q_1 / P), A = 1.5-3 N m, P = 0.06-0.1
    rad (joint 1 sweeps 0.7 rad: 7-12 periods)."""
    from cornerlab.runs.run_format import read_run, write_run

    rng = np.random.default_rng(7_1216)
    A, P = float(rng.uniform(1.5, 3.0)), float(rng.uniform(0.06, 0.1))
    clean = make_lab_data("sine", [], tmp_path / "lab", seed=int(rng.integers(1, 10_000)),
                          experiment_config=SHORT)
    run = read_run(clean)
    q1 = np.asarray(run.axis["q_1"], float)
    run.axis["tau_1"] = np.asarray(run.axis["tau_1"], float) + A * np.sin(2 * np.pi * q1 / P)
    write_run(run, tmp_path / "cogging")
    report = diagnose([tmp_path / "cogging"], tmp_path / "diagnosis", progress=False)
    assert not [c for c in report["causes"] if c["joint"] == 1], report["causes"]
    rows = [u for u in report["unexplained"] if u["channel"] == "torque" and u["joint"] == 1]
    assert rows, report["unexplained"]
    periodic = rows[0]["character"]["periodic_in_position"]
    assert periodic["periodic"] and periodic["joint"] == 1, periodic
    # The period within 3 % (the spatial periodogram's resolution over 0.7 rad is ~1 %).
    assert periodic["period_rad"] == pytest.approx(P, rel=0.03)
    # The residual's size is the ripple's RMS, A / sqrt(2), within 15 %.
    assert rows[0]["rms"] == pytest.approx(A / np.sqrt(2), rel=0.15)
    assert "unexplained.png" in report["plots"]
    text = (tmp_path / "diagnosis" / "report.md").read_text()
    assert "periodic in joint 1's position" in text


def test_unstable_logged_gains_end_in_a_clear_error_not_nan(tmp_path):
    """The logged kv read literally in SI (joint side without the gear ratio: x 1/N in
    the joint-side law) is unstable on every joint (README, test_axis_computer): ten times
    Table 2.1's kp with kv / 100 diverges within the run."""
    import yaml

    run_dir = make_lab_data("sine", [], tmp_path / "lab", seed=3, experiment_config=SHORT)
    meta = yaml.safe_load((run_dir / "run.yaml").read_text())
    meta["gains"]["kp"] = [10 * k for k in meta["gains"]["kp"]]
    meta["gains"]["kv"] = [k / 100 for k in meta["gains"]["kv"]]
    from cornerlab.runs.run_format import read_run, write_run

    run = read_run(run_dir)
    run.meta.gains = {k: list(v) for k, v in meta["gains"].items()}
    write_run(run, tmp_path / "unstable")
    with pytest.raises(ReplayStopped, match="unstable"):
        diagnose([tmp_path / "unstable"], tmp_path / "out", progress=False, plots=False)
    assert not (tmp_path / "out" / "report.json").exists()


def test_report_json_has_no_nan_and_catalog_entries_are_whole():
    """Every catalog entry says what the diagnosis needs (no silent gaps for other
    engineers' entries), and the JSON writer turns non-finite numbers into null."""
    from cornerlab.diagnosis.diagnose import to_json

    for name, e in CATALOG.items():
        assert e.channels and e.shows_in in ("encoder", "torque", "camera", "link"), name
        assert set(e.signatures) <= set(e.channels), name
        assert callable(e.draw) and callable(e.apply_hidden) and e.text, name
        for p in e.params:
            assert p.unit and p.lower <= p.upper, (name, p)
    text = to_json({"gain": {"torque": float("nan"), "camera": float("inf")}, "x": [1.0]})
    assert json.loads(text) == {"gain": {"torque": None, "camera": None}, "x": [1.0]}


def test_selection_share_counts_the_structure_not_the_noise():
    """explained_share on whitened rows (noise variance 1 per row): a candidate that
    removes all of a structure as small as the noise scores ~1 (the plain RSS share would
    be ~0.5), half of it ~0.5, and on pure noise nothing. Closed form: share =
    (RSS_before - RSS_after) / (RSS_before - n); tolerance 0.05 at n = 20000 rows."""
    from cornerlab.diagnosis.selection import explained_share

    rng = np.random.default_rng(7)
    n = 20_000
    noise = rng.standard_normal(n)
    structure = np.sin(np.linspace(0, 40, n)) * np.sqrt(2.0)  # mean square 1: as the noise
    before = noise + structure
    assert explained_share(before, noise) == pytest.approx(1.0, abs=0.05)
    assert 1.0 - (noise @ noise) / (before @ before) == pytest.approx(0.5, abs=0.05)
    half = noise + structure * np.sqrt(0.5)  # leaves half the structure's power
    assert explained_share(before, half) == pytest.approx(0.5, abs=0.05)
    # Rows whose RSS is no more than the noise's carry no structure: nothing to explain.
    # (Where the structure is within the noise's own fluctuation the share is ill-defined;
    # the BIC drop on the fitting rows, >= 40, is what admits a candidate there.)
    quiet = noise * np.sqrt(0.99 * n / (noise @ noise))
    assert explained_share(quiet, 0.5 * quiet) == 0.0


def test_serial_stderr_counts_correlated_residuals():
    """serial_stderr against the closed form of a mean under AR(1) noise, u_t = rho
    u_{t-1} + w_t: Var(mean) -> sigma_u^2 (1 + rho) / ((1 - rho) T). Over 400 seeded runs
    of T = 2000 samples x 3 rows (one regressor, the three rows of a sample share u_t):
    at rho = 0.8 the mean reported standard error is within 15 % of the closed form and
    of the spread of the estimates, where the i.i.d. formula is 3x too small; on white
    noise it is the i.i.d. figure (within 5 %)."""
    from cornerlab.diagnosis.selection import bounded_lstsq, serial_stderr

    T, columns = 2000, 3
    rng = np.random.default_rng(21)
    sample = np.repeat(np.arange(T), columns)
    A = np.ones((T * columns, 1))
    for rho in (0.8, 0.0):
        estimates, reported, iid = [], [], []
        for _ in range(400):
            w = rng.standard_normal(T)
            u = np.empty(T)
            u[0] = w[0] / np.sqrt(1 - rho ** 2)
            for t in range(1, T):
                u[t] = rho * u[t - 1] + w[t]
            y = np.repeat(u, columns)
            p, se, _, _ = bounded_lstsq(A, y, np.array([-np.inf]), np.array([np.inf]))
            estimates.append(p[0])
            iid.append(se[0])
            reported.append(serial_stderr(A, y - p[0], sample, se)[0])
        closed = np.sqrt((1 + rho) / ((1 - rho) * T)) / np.sqrt(1 - rho ** 2)
        assert np.mean(reported) == pytest.approx(closed, rel=0.15 if rho else 0.05)
        assert np.mean(reported) == pytest.approx(np.std(estimates), rel=0.15)
        if rho:
            assert np.mean(iid) < closed / 2.5


def test_alias_lead_uncertainty_against_its_closed_form():
    """lead_uncertainty: the standard error of RSS(a) - RSS(b) for two fits of the same
    rows. Two independent unit-white residuals: d = a^2 - b^2 has variance 2 + 2, so the
    error is 2 sqrt(n) (5 % at n = 20000); the same residuals each held for 4 rows (a
    smooth residual, a quarter of the independent rows) raise it by ~sqrt(7), the lag-one
    inflation (1 + rho) / (1 - rho) at rho = 3/4 (the exact factor for blocks is 2: the
    lag-one form errs towards calling two fits aliases); identical fits differ by
    nothing."""
    from cornerlab.diagnosis.selection import lead_uncertainty

    rng = np.random.default_rng(11)
    n = 20_000
    a, b = rng.standard_normal(n), rng.standard_normal(n)
    assert lead_uncertainty(a, b) == pytest.approx(2 * np.sqrt(n), rel=0.05)
    held_a, held_b = np.repeat(a[:n // 4], 4), np.repeat(b[:n // 4], 4)
    assert lead_uncertainty(held_a, held_b) == pytest.approx(2 * np.sqrt(n) * np.sqrt(7),
                                                             rel=0.08)
    assert lead_uncertainty(a, a) == 0.0


def test_block_jackknife_stderr_against_closed_forms():
    """block_jackknife_stderr, the uncertainty of a form that only approximates its truth.
    (1) A level that drifts along the run, y_t = a(t) with a a ramp from -d to d, fitted
    as one constant over G = 10 equal blocks: with no noise the i.i.d. formula sees only
    the ramp's misfit, the jackknife gives exactly the standard error of the mean of the
    block means, sqrt(sum (a_g - a)^2 / (G (G - 1))) = (2 d / G) sqrt((G^2 - 1) / (12 (G - 1)))
    (to 1e-12). (2) White noise on a right form: over 300 seeded runs the mean jackknife
    standard error is within 10 % of the spread of the estimates (and of the i.i.d.
    figure). (3) A run too short to cut (fewer than 20 samples a block) gives zeros."""
    from cornerlab.diagnosis.selection import (
        JACKKNIFE_BLOCKS,
        block_jackknife_stderr,
        bounded_lstsq,
    )

    G, T, d = JACKKNIFE_BLOCKS, 2000, 0.3
    sample = np.arange(T)
    A = np.ones((T, 1))
    ramp = np.linspace(-d, d, T)
    block_means = ramp.reshape(G, -1).mean(axis=1)
    closed = np.sqrt(np.sum((block_means - block_means.mean()) ** 2) / (G * (G - 1)))
    assert closed == pytest.approx(2 * d / G * np.sqrt((G ** 2 - 1) / (12 * (G - 1))),
                                   rel=1e-3)  # the ramp's block means are evenly spaced
    assert block_jackknife_stderr(A, ramp, sample)[0] == pytest.approx(closed, rel=1e-12)

    rng = np.random.default_rng(5)
    x = rng.uniform(0.5, 1.5, (T, 1))
    estimates, jackknife, iid = [], [], []
    for _ in range(300):
        y = 2.0 * x[:, 0] + rng.standard_normal(T)
        p, se, _, _ = bounded_lstsq(x, y, np.array([-np.inf]), np.array([np.inf]))
        estimates.append(p[0])
        iid.append(se[0])
        jackknife.append(block_jackknife_stderr(x, y, sample)[0])
    assert np.mean(jackknife) == pytest.approx(np.std(estimates), rel=0.1)
    assert np.mean(jackknife) == pytest.approx(np.mean(iid), rel=0.1)

    short = np.arange(20 * 3 - 1)
    assert np.all(block_jackknife_stderr(np.ones((len(short), 1)), np.sin(short), short) == 0)


@pytest.mark.parametrize("seed, width", [(4_000_233, 6.37e-4), (4_000_299, 1.465e-3)])
def test_a_rattling_gear_gap_is_named_from_its_rattle(tmp_path, seed, width):
    """A gap on axis 1 (seed 4's sweep cases 233 and 299, circles, on drives drawn one
    sample slower in both dead times): in the lab twin the motor rattles in the gap at
    ~50 Hz, 32-74 N m in the torque log, whose own noise is 0.1 % of axis 1's torque limit
    (LabDrive: 0.3 N m). That residual's sample-to-sample change is no sensor noise: it
    is a fast oscillation, and the gap is named from its amplitude: the width within 2
    sigma of the hidden one (the twin's gap gear is written through the robot file, at
    5e5 N m/rad), the replayed rattle at the measured frequency and RMS."""
    from cornerlab.truths.library import Truth
    from cornerlab.truths.twin import make_truth_run

    run = make_truth_run("circle", Truth("backlash", 1, width), tmp_path / "t", seed=seed,
                         experiment_config=ExperimentConfig(duration=3.0, circle_travel_time=4.0))
    report = diagnose([run], tmp_path / "diagnosis", progress=False)
    torque_noise = report["drive_settings"]["torque_noise_nm"][0]
    assert torque_noise == pytest.approx(0.3, rel=0.2)  # LabDrive's log noise, 0.3 N m
    rows = [u for u in report["unexplained"] if u["channel"] == "torque" and u["joint"] == 1]
    assert rows, report["unexplained"]
    fast = rows[0]["fast_oscillation"]
    assert fast["sensor_noise"] == pytest.approx(torque_noise)
    assert fast["sample_to_sample_noise"] > 30 * torque_noise, fast
    assert fast["named"] == "backlash[1], rattling"
    gaps = [c for c in report["causes"] if c["channel"] == "rattle"]
    assert [(c["effect"], c["joint"]) for c in gaps] == [("backlash", 1)], report["causes"]
    gap = gaps[0]
    fitted, sigma = gap["parameters"]["backlash"], gap["uncertainty"]["backlash"]
    assert abs(fitted - width) <= 2 * sigma, (fitted, sigma, width)
    assert sigma < 0.35 * width  # an estimate, not a shrug
    record = gap["rattle"]
    assert 40.0 < record["frequency_hz"]["measured"] < 62.0  # below Nyquist, 124 Hz
    assert record["frequency_hz"]["model"] == pytest.approx(record["frequency_hz"]["measured"],
                                                            rel=0.05)
    # On the rows neither fitting nor selection touched: the replayed rattle's RMS within
    # 15 % of the measured one.
    assert record["score_rms"]["model"] == pytest.approx(record["score_rms"]["measured"],
                                                         rel=0.15)
    from cornerlab.models.robot_params import load_robot

    extended = load_robot(report["extended_model"])
    assert [(t.joint, t.backlash) for t in extended.effects.transmissions] == [(1, fitted)]
    text = (tmp_path / "diagnosis" / "report.md").read_text()
    assert "Named from its rattle" in text and "a fast oscillation" in text


def test_no_joint_rattles_in_white_residuals():
    """rattling_joints on written residuals: white torque noise at the sensor's sigma on
    every joint rattles nowhere; a 50 Hz sinusoid on joint 2 rattles there only; without
    a known torque noise nothing is tried."""
    from cornerlab.diagnosis.rattle import RattleConfig, rattling_joints
    from cornerlab.diagnosis.replay import Residuals

    rng = np.random.default_rng(12_22)
    n, period, sigma = 1000, 0.004032, 0.3
    t = np.arange(n) * period
    torque = rng.normal(0.0, sigma, (n, 6))
    res = Residuals(t=t, encoder=np.zeros((n, 6)), torque=torque, camera_t=None, camera=None,
                    link=None, holdout=np.zeros(n, bool), camera_holdout=None)

    class Sig:
        q = np.zeros((n, 6))

    noise = [sigma] * 6
    assert rattling_joints([Sig], [res], noise, RattleConfig()) == []
    res.torque[:, 1] += 20 * sigma * np.sin(2 * np.pi * 50.0 * t)
    assert rattling_joints([Sig], [res], noise, RattleConfig()) == [2]
    assert rattling_joints([Sig], [res], None, RattleConfig()) == []


def test_white_residuals_are_not_called_fast_oscillations():
    """find_unexplained on written series: white noise of the sensor's sigma is at its
    floor; a 50 Hz sinusoid of 100 sigma sampled at 248 Hz is unexplained and fast only
    when the sensor's noise is known (without it the differences read as noise: the blind
    spot the sensor noise closes)."""
    from cornerlab.diagnosis.unexplained import find_unexplained

    rng = np.random.default_rng(12_21)
    n, period, sigma = 1200, 0.004032, 0.3
    t = np.arange(n) * period
    q = np.column_stack([0.3 * np.sin(2 * np.pi * 0.5 * t)] * 2)
    base = {"channel": "torque", "joint": 1, "t": t, "q": q, "qd": np.gradient(q, axis=0),
            "qdd": np.zeros_like(q), "tau": None, "nominal_rms": 1.0}
    white = rng.normal(0.0, sigma, n)
    rattle = white + 100 * sigma * np.sin(2 * np.pi * 50.0 * t)
    found, tested = find_unexplained([{**base, "r": white, "sensor_noise": sigma},
                                      {**base, "r": rattle, "nominal_rms": 30.0}])
    assert found == [] and "fast_oscillation" not in tested[0]
    assert tested[0]["ratio"] < 1.5 and tested[1]["ratio"] < 3.0  # both read as noise
    found, _ = find_unexplained([{**base, "r": rattle, "nominal_rms": 30.0,
                                  "sensor_noise": sigma}])
    assert len(found) == 1 and "fast_oscillation" in found[0]
    # RMS of the sinusoid over the sensor's sigma: 100 / sqrt(2), within 5 %.
    assert found[0]["ratio"] == pytest.approx(100 / np.sqrt(2), rel=0.05)


def test_a_long_series_periodogram_finds_the_period_every_row_finds():
    """best_sinusoid on a written 10 s series at the KUKA log's 0.8 ms (12 500 rows, over
    PERIODOGRAM_ROWS: its periodogram sees every 5th row): a ripple of 0.05 rad period in
    a joint's position sweeping 0.6 rad out and back, under noise of its amplitude, is
    found at the period and R^2 of a search over every row (PERIODOGRAM_ROWS raised), and
    the period is the written one within the grid's 1 % spacing."""
    import cornerlab.diagnosis.unexplained as unexplained

    rng = np.random.default_rng(12_22)
    t = np.arange(12_500) * 0.0008
    q = 0.3 * np.sin(2 * np.pi * 0.2 * t)
    r = np.sin(2 * np.pi * q / 0.05) + rng.normal(0.0, 1.0, len(t))
    period, r2 = unexplained.best_sinusoid(q, r)
    rows = unexplained.PERIODOGRAM_ROWS
    try:
        unexplained.PERIODOGRAM_ROWS = len(t)
        period_all, r2_all = unexplained.best_sinusoid(q, r)
    finally:
        unexplained.PERIODOGRAM_ROWS = rows
    assert period == pytest.approx(0.05, rel=0.01)
    assert period == pytest.approx(period_all, rel=0.01)
    # R^2 of a unit sinusoid (variance 1/2) under unit noise: 1/3 (the grid's nearest
    # period a little less).
    assert r2 == pytest.approx(r2_all, abs=1e-3) and r2 == pytest.approx(1 / 3, abs=0.04)


def test_an_effect_that_grows_over_the_run_is_not_constant():
    """constant_over_run on written whitened rows (unit noise, 4000 samples, one row
    each): a footprint X of constant size passes; the same footprint growing linearly
    in time, r = X t / T, is 1/2 then 3/2 of its whole-run size on the two halves
    (closed form for |X| = 1: the half-means of t / T over the mean), 100 % apart, and is
    not constant; a nuisance column (an offset) fitted beside it changes neither."""
    from cornerlab.diagnosis.selection import SelectionConfig, constant_over_run, is_constant

    rng = np.random.default_rng(12_23)
    n = 4000
    t = np.arange(n) / n
    X = np.sign(np.sin(2 * np.pi * 7.3 * t))[:, None]  # a friction-like sign footprint
    offset = np.ones((n, 1))
    fit = np.ones(n, bool)
    noise = rng.normal(0.0, 1.0, n)
    config = SelectionConfig()
    steady = constant_over_run([offset], X, 0.5 + 3.0 * X[:, 0] + noise, fit, 1)
    assert is_constant(steady, config)
    assert steady["early"] == pytest.approx(1.0, abs=0.03)
    assert steady["late"] == pytest.approx(1.0, abs=0.03)
    growing = constant_over_run([offset], X, 0.5 + 6.0 * t * X[:, 0] + noise, fit, 1)
    assert not is_constant(growing, config)
    assert growing["early"] == pytest.approx(0.5, abs=0.03)
    assert growing["late"] == pytest.approx(1.5, abs=0.03)
    assert growing["change"] == pytest.approx(1.0, abs=0.05) and growing["sigmas"] > 20
    # Too few samples for two halves: no verdict.
    assert constant_over_run([offset], X[:30], noise[:30], fit[:30], 1) is None


def test_the_halves_see_both_directions_of_an_out_and_back_run():
    """constant_over_run on a constant-velocity run that goes out (first half, X = +1)
    and comes back (X = -1), on written rows (unit noise, 4000 samples). A friction of
    3 out and 1.5 back, fitted by a symmetric law (X alone): the whole-run size is their
    mean, 2.25. Split in time alone, the halves would be the two directions, 3 / 2.25 =
    4/3 and 1.5 / 2.25 = 2/3, 67 % apart: a drift that is not there. Split by direction,
    each half holds as many rows out as back: 1 and 1. A drift r = X t / T (size
    growing linearly) on the same run: the halves are then the first and third quarters
    against the second and fourth, mean t / T 3/8 against 5/8 of the whole run's 1/2,
    so 3/4 then 5/4 (closed form), 50 % apart: on such a run a drift must be larger to
    be seen."""
    from cornerlab.diagnosis.selection import SelectionConfig, constant_over_run, is_constant

    rng = np.random.default_rng(12_22)
    n = 4000
    t = np.arange(n) / n
    X = np.where(t < 0.5, 1.0, -1.0)[:, None]
    fit = np.ones(n, bool)
    noise = rng.normal(0.0, 1.0, n)
    asymmetric = np.where(X[:, 0] > 0, 3.0, -1.5) + noise
    split = constant_over_run([], X, asymmetric, fit, 1)
    assert split["early"] == pytest.approx(1.0, abs=0.03)
    assert split["late"] == pytest.approx(1.0, abs=0.03)
    assert is_constant(split, SelectionConfig())
    growing = constant_over_run([], X, 6.0 * t * X[:, 0] + noise, fit, 1)
    assert growing["early"] == pytest.approx(0.75, abs=0.03)
    assert growing["late"] == pytest.approx(1.25, abs=0.03)
    assert growing["change"] == pytest.approx(0.5, abs=0.05)


def test_a_drifting_torque_offset_is_not_named_a_constant_effect(tmp_path):
    """Seed 4's sweep case 169, made again by the lab twin: a current sensor's offset on
    axis 1 warming up, tau = A (1 - exp(-t / T)) (truths/torques.py, not a catalog form),
    on a sine. A static torque (A sin q + B cos q) fits its mean, but on the earlier and
    the later half of the fitting rows it has another size: it is rejected as not
    constant over the run, nothing is named on axis 1, and axis 1's residual is left
    unexplained."""
    from cornerlab.sweeps.detection import DetectionSweepConfig, draw_case
    from cornerlab.truths.library import Truth
    from cornerlab.truths.twin import make_truth_run

    config = DetectionSweepConfig(seed=4)
    case = draw_case(config, 169)
    truth = Truth.from_json(case["truth"])
    assert (truth.name, truth.joint, case["experiment"]) == ("drifting_torque_offset", 1, "sine")
    run = make_truth_run(case["experiment"], truth, tmp_path / "t", seed=case["seed"],
                         experiment_config=ExperimentConfig(
                             duration=config.duration,
                             circle_travel_time=config.circle_travel_time))
    report = diagnose([run], tmp_path / "diagnosis", progress=False, plots=False)
    assert not [c for c in report["causes"] if c["joint"] == 1], report["causes"]
    drifting = [r for r in report["rejected"] if r["joint"] == 1
                and "not constant over the run" in r["reason"]]
    assert drifting, report["rejected"]
    assert any(u["joint"] == 1 for u in report["unexplained"]), report["unexplained"]

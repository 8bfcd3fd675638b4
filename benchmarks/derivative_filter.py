"""What the diagnosis' derivative filters keep of a corner's acceleration, and what the
belief's model torque loses on a null run, into docs/results/derivative_filter.json.

1. A minimum-jerk rest-to-rest move (the shape of a corner's or a reversal's acceleration
   pulse) of 0.1, 0.2 and 0.3 s sampled at 4.032 ms: the least-squares scale of each
   filter's acceleration on the exact one (what an inertia or a torque constant fitted
   through it is scaled by), and each filter's noise gain on white position noise (the
   norm of its coefficients, relative to the cubic over 15 samples).
2. A null lab-twin run (no effect hidden; seed 23's case 159: a constant-velocity run):
   the least-squares scale of each joint's logged torque on the belief's model torque
   (inverse dynamics on the measured motion + friction - static torques), with the
   acceleration of each filter. With no torque constant hidden it should be 1.

Usage: python benchmarks/derivative_filter.py
"""

import json
import tempfile
from pathlib import Path

import numpy as np

PERIOD = 0.004032
FILTERS = {"cubic, 15 samples (the default)": (15, 3), "quintic, 15 samples": (15, 5),
           "quintic, 25 samples (the inverse dynamics')": None}  # None: DYNAMICS_FILTER


def _filters():
    from cornerlab.diagnosis.signals import DYNAMICS_FILTER

    return {name: (f or DYNAMICS_FILTER) for name, f in FILTERS.items()}


def pulse_gains(durations=(0.1, 0.2, 0.3)) -> dict:
    from scipy.signal import savgol_coeffs

    from cornerlab.diagnosis.signals import smooth_derivatives

    out = {}
    base = np.linalg.norm(savgol_coeffs(15, 3, deriv=2, delta=PERIOD))
    for name, (window, order) in _filters().items():
        gains = []
        for d in durations:
            t = np.arange(0.0, 1.5, PERIOD)
            s = np.clip((t - 0.5) / d, 0.0, 1.0)
            q = 0.1 * (10 * s**3 - 15 * s**4 + 6 * s**5)
            exact = 0.1 * (60 * s - 180 * s**2 + 120 * s**3) / d**2 * ((t > 0.5) & (t < 0.5 + d))
            _, a = smooth_derivatives(q[:, None], PERIOD, window=window, order=order)
            gains.append(float(np.dot(a[:, 0], exact) / np.dot(exact, exact)))
        noise = np.linalg.norm(savgol_coeffs(window, order, deriv=2, delta=PERIOD)) / base
        out[name] = {"window": window, "order": order, "pulse_seconds": list(durations),
                     "acceleration_scale": gains, "noise_gain_over_cubic_15": float(noise)}
    return out


def null_run_torque_scale(seed=23, index=159) -> dict:
    from cornerlab.diagnosis.channels.dynamics import (
        applied_torque,
        belief_friction,
        belief_static_torque,
        interval_mean,
        rigid_body_torques,
    )
    from cornerlab.diagnosis.diagnose import HOLDOUT_FRACTION, SELECT_FRACTION, load_belief
    from cornerlab.diagnosis.drive_estimation import estimate_for_diagnosis, with_drive
    from cornerlab.diagnosis.drive_settings import drive_settings
    from cornerlab.diagnosis.experiments import ExperimentConfig
    from cornerlab.diagnosis.signals import signals_from_run, smooth_derivatives
    from cornerlab.kinematics.dynamics import RobotDynamics
    from cornerlab.models.effects import RobotEffects
    from cornerlab.models.robot_plant import make_robot_plant
    from cornerlab.runs.run_format import read_run
    from cornerlab.sweeps.detection import DetectionSweepConfig, draw_case
    from cornerlab.truths.library import NULL, Truth
    from cornerlab.truths.twin import make_truth_run

    case = draw_case(DetectionSweepConfig(seed=seed), index)
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = make_truth_run(case["experiment"], Truth(NULL), Path(tmp) / "null",
                                 seed=case["seed"], experiment_config=ExperimentConfig(
                                     duration=case["duration"],
                                     circle_travel_time=case["circle_travel_time"]))
        runs = [read_run(Path(run_dir))]
    belief = load_belief(runs, None)
    if getattr(belief, "effects", None) is None:
        belief.effects = RobotEffects()
    axis = drive_settings(runs[0]).log_axis_config()
    sig = signals_from_run(runs[0], belief, holdout_fraction=HOLDOUT_FRACTION,
                           select_fraction=SELECT_FRACTION)
    drive, _ = estimate_for_diagnosis(runs, [sig], axis, belief)
    if drive is not None:  # the drive the diagnosis would use
        axis = drive_settings(with_drive(runs[0], drive.nuisance(axis))).log_axis_config()
    delay = axis.computation_delay_samples
    dynamics = RobotDynamics(make_robot_plant(belief))
    other = interval_mean(belief_friction(belief, sig.qd, sig.period)
                          - belief_static_torque(belief, sig.q))
    command = applied_torque(sig, delay)
    out = {"seed": seed, "case": index, "experiment": case["experiment"], "filters": {}}
    for name, (window, order) in _filters().items():
        sig.qdd_dynamics = smooth_derivatives(sig.q, sig.period, window=window, order=order)[1]
        model = interval_mean(rigid_body_torques(dynamics, sig)) + other
        # k with command = model / k (the torque-constant signature's least squares).
        scale = [float(np.dot(model[:, j], model[:, j]) / np.dot(command[:, j], model[:, j]))
                 for j in range(3)]
        out["filters"][name] = {"torque_scale_joints_1_3": scale}
    return out


def main():
    from cornerlab.figures.results_file import code_version, command_line, write_results

    code_version()
    results = {"pulses": pulse_gains(), "null_run": null_run_torque_scale(),
               "command": command_line()}
    path = write_results("derivative_filter", results)
    print(json.dumps({"results": str(path), **results}, indent=2))


if __name__ == "__main__":
    main()

"""A lab twin: measured runs from a robot that differs from the belief by hidden effects.

robot = nominal + hidden effect(s) + the sensors' noise. `make_lab_data` writes the run
(the measured-run format) and, beside it, `truth.sealed.json`: what was hidden. The
diagnosis reads run folders only, never that file; tests compare against it.
"""

import json
from pathlib import Path

from cornerlab.diagnosis.catalog import (  # noqa: F401  (the lab twin's API)
    HiddenEffect,
    apply_hidden_effect,
    draw_effect,
    effect_names,
)

SEALED_NAME = "truth.sealed.json"


def make_lab_data(experiment, effects, out_dir, *, seed=0, belief_model="irb1600",
                  experiment_config=None, progress=False, overwrite=False,
                  camera_noise=True, hidden_robot=None, drive=None, hidden_truth=None):
    """Simulate one experiment on a robot with the hidden effects; write run + sealed truth.

    effects: list of HiddenEffect (empty: sensor noise only). hidden_robot: a robot file
    (e.g. other masses and inertias) that replaces the belief as the robot the effects are
    added to. drive: a LabDrive (diagnosis/lab_drive.py) that draws the drive's delays
    and hidden gains per seed and logs a noisy, quantized torque (None: the defaults and
    the exact command). hidden_truth(robot, reference, station_config) -> (station
    options, record), if given, hides more in the robot copy (the truth library,
    truths/twin.py): it edits the copy and returns build_station's encoder_chain /
    actuation_chain and what the sealed file records of it. Returns the run folder.
    """
    from cornerlab.diagnosis.experiments import experiment_reference
    from cornerlab.diagrams.experiment import make_run, run_reference
    from cornerlab.diagrams.square import SquareStudyConfig
    from cornerlab.models.robot_params import load_robot
    from cornerlab.runs.atomic import write_text_atomic
    from cornerlab.runs.run_format import write_run

    out_dir = Path(out_dir)
    belief = load_robot(belief_model)
    study = SquareStudyConfig()
    study.robot_model = belief_model
    study.station.camera.seed = int(seed)
    if not camera_noise:
        study.station.camera.noise_sigma_per_axis = 0.0
    reference, gains = experiment_reference(experiment, belief, experiment_config,
                                            study.station.axis.period)
    for name, values in gains.items():
        setattr(study.station.axis, name, list(values))
    drawn_drive = (None if drive is None
                   else drive.draw(seed, study.station.axis))
    robot = load_robot(hidden_robot) if hidden_robot is not None else belief.copy()
    for hidden in effects:
        apply_hidden_effect(robot, hidden, study.station.axis)
    station_options, truth_record = ({}, None) if hidden_truth is None else hidden_truth(
        robot, reference, study.station)
    result = run_reference(robot, reference, study.station, progress=progress,
                           description=f"lab twin ({experiment})", name=f"lab_{experiment}",
                           **station_options)
    run = make_run(belief, study, result, "abb", experiment,
                   notes="lab twin: nominal robot + hidden effects + sensor noise")
    # The robot's real state is the twin's secret: a measured run has no q_true.
    for key in [k for k in run.axis if k.startswith(("q_true_", "v_true_"))]:
        del run.axis[key]
    run.meta.extra = {"seed": str(seed), "lab_twin": "true"}
    if drive is not None:
        drive.log_torque(run, robot, seed)
    run_dir = out_dir / "run"
    write_run(run, run_dir, overwrite=overwrite)
    truth = {"experiment": experiment, "seed": int(seed), "belief_model": str(belief_model),
             "effects": [h.to_json() for h in effects], "complete": result.complete,
             "hidden_robot": None if hidden_robot is None else str(hidden_robot),
             "drive": drawn_drive, "truth": truth_record,
             "stop_reason": result.stop_reason}
    write_text_atomic(out_dir / SEALED_NAME, json.dumps(truth, indent=2) + "\n")
    return run_dir


def random_effects(spec, rng, joint=None, magnitude=None):
    """`--effect NAME|random|none` -> a list of HiddenEffect."""
    if spec == "none":
        return []
    if spec == "random":
        return [draw_effect(str(rng.choice(effect_names())), rng)]
    return [draw_effect(spec, rng, joint, magnitude)]

"""The `cornerlab` command: a thin layer over the Python API.

Only argparse runs at start-up; each subcommand imports what it needs (pydrake
included) when it runs, so `cornerlab --help` answers at once.
"""

import argparse
import json
import re
import sys
from pathlib import Path


def _vector(text: str):
    try:
        return [float(x) for x in text.split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc


_NEGATIVE_START = re.compile(r"-\.?\d")


class _Parser(argparse.ArgumentParser):
    """argparse takes `-0.1,0.2` for an option (only a lone number like `-0.1` passes), so
    `--q -0.1,0.2,...` would fail with "expected one argument". Before parsing, a value that
    starts with a negative number and follows a list-valued option (any option whose type is
    `_vector`) is attached to it as `--q=-0.1,0.2,...`, the form argparse never misreads."""

    def parse_known_args(self, args=None, namespace=None):
        args = sys.argv[1:] if args is None else list(args)
        flags = {flag for action in self._actions if action.type is _vector
                 for flag in action.option_strings}
        joined, i = [], 0
        while i < len(args):
            if (args[i] in flags and i + 1 < len(args)
                    and _NEGATIVE_START.match(args[i + 1])):
                joined.append(f"{args[i]}={args[i + 1]}")
                i += 2
            else:
                joined.append(args[i])
                i += 1
        return super().parse_known_args(joined, namespace)


def _load_config(schema, config_file, overrides):
    """A study config: defaults <- YAML file <- YAML override strings (Drake typed YAML,
    through the guarded reader: unknown, duplicate and _-keys and tags are errors)."""
    from cornerlab.runs.guarded_read import load_typed

    config = schema()
    if config_file:
        config = load_typed(schema, path=config_file, defaults=config, what="--config file")
    for i, text in enumerate(overrides or [], start=1):
        config = load_typed(schema, text=text, where=f"--set #{i} {text!r}", defaults=config)
    return config


def _add_config_args(p):
    p.add_argument("--config", type=Path, help="YAML scenario file (typed, see README)")
    p.add_argument("--set", dest="overrides", action="append", metavar="YAML",
                   help="YAML override, e.g. --set '{movel: {speed: 0.03}}' (repeatable)")
    p.add_argument("--model", help="robot parameter file (default: the nominal IRB 1600)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output run")


def _print_json(obj):
    """Valid JSON only (NaN -> null with a reason), temporary output paths as final ones."""
    from cornerlab.runs.output_folder import finite_json_value, unalias

    print(unalias(json.dumps(finite_json_value(obj), indent=2, allow_nan=False,
                             default=float)))


# -- kinematics ---------------------------------------------------------------------
def cmd_fk(args):
    from cornerlab.kinematics.forward import forward_points
    from cornerlab.kinematics.joint_checks import check_joint_vector
    from cornerlab.models.robot_params import load_robot

    params = load_robot(args.model or "irb1600")
    try:
        q = check_joint_vector(params, args.q)
    except ValueError as e:
        raise ValueError(f"--q: {e}") from None
    _print_json({k: [float(x) for x in v] for k, v in forward_points(params, q).items()})


def cmd_ik(args):
    from cornerlab.kinematics.inverse import ik_point
    from cornerlab.models.robot_params import load_robot

    params = load_robot(args.model or "irb1600")
    solutions = ik_point(params, args.xyz, point=args.point)
    _print_json({"point": args.point, "target": args.xyz,
                 "solutions": [s.to_json() for s in solutions]})


# -- diagrams -----------------------------------------------------------------------
def cmd_render(args):
    from cornerlab.diagrams.registry import DIAGRAMS, render_diagram

    if args.list or not args.diagram:
        for name, (_, description) in DIAGRAMS.items():
            print(f"{name:24s} {description}")
        return
    if args.out is None:
        raise SystemExit("cornerlab render: --out FILE.svg is required")
    written, note = render_diagram(args.diagram, args.out, max_depth=args.max_depth,
                                   full=args.full)
    print(f"wrote {written}" + (f" ({note})" if note else ""))


def cmd_show(args):
    from cornerlab.diagrams.visualize import show

    show(run_dir=args.run, html=args.html, model=args.model, seconds=args.seconds)


# -- studies ------------------------------------------------------------------------
def cmd_square(args):
    from cornerlab.diagrams.square import SquareStudyConfig, run_square

    config = _load_config(SquareStudyConfig, args.config, args.overrides)
    config.controller = args.controller
    if args.model:
        config.robot_model = args.model
    if args.generator:
        config.generator_file = str(args.generator)
    outcome = run_square(config, args.out, progress=not args.no_progress,
                         overwrite=args.overwrite)
    _print_json({k: v for k, v in outcome.report.items() if k != "per_side"})


def cmd_friction_identify(args):
    from cornerlab.identification.friction_identification import run_friction_identification

    report = run_friction_identification(args.out, progress=not args.no_progress,
                                         overwrite=args.overwrite, hidden_robot=args.hidden_robot)
    _print_json({k: report[k] for k in report if k in ("fit_error", "wall_seconds", "maps")})


def _add_dask_args(parser):
    """Where a sweep's cases run (sweeps/engine.py): local Dask workers or a cluster."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local Dask worker processes (default 2; "
                                                   "1: in this process)")
    where.add_argument("--scheduler", help="address of a running Dask scheduler, "
                                           "e.g. tcp://host:8786")


def cmd_friction_validate(args):
    from cornerlab.diagrams.friction_experiments import run_friction_validation

    config = None
    if args.model or args.belief:
        from cornerlab.diagrams.friction_experiments import FrictionValidationConfig

        config = FrictionValidationConfig(robot_model=args.model or "irb1600",
                                          belief_model=args.belief or "")
    report = run_friction_validation(args.out, map_dir=args.maps, quick=args.quick,
                                     progress=not args.no_progress, overwrite=args.overwrite,
                                     workers=args.workers, scheduler=args.scheduler,
                                     config=config)
    _print_json(report.get("improvement_pct", report))


def cmd_excite(args):
    from cornerlab.identification.excitation import ExcitationConfig, run_excite

    config = _load_config(ExcitationConfig, args.config, args.overrides)
    if args.model:
        config.robot_model = args.model
    report = run_excite(args.out, config, results=args.results, progress=not args.no_progress)
    _print_json({k: report[k] for k in ("condition_number_excitation", "condition_number_sine",
                                        "condition_number_on_sine_identifiable_columns",
                                        "ipopt_status")})


def cmd_lab_data(args):
    import numpy as np

    from cornerlab.diagnosis.lab_twin import make_lab_data, random_effects

    if args.joint is not None:
        from cornerlab.models.robot_params import load_robot

        n = load_robot(args.model or "irb1600").num_joints
        if not 1 <= args.joint <= n:
            raise ValueError(f"--joint {args.joint}: the robot has joints 1..{n}")
    if args.magnitude is not None and args.effect not in ("none", "random"):
        _check_magnitude(args, random_effects)
    rng = np.random.default_rng(args.seed)
    effects = random_effects(args.effect, rng, args.joint, args.magnitude)
    run_dir = make_lab_data(args.experiment, effects, args.out, seed=args.seed,
                            belief_model=args.model or "irb1600", progress=not args.no_progress,
                            overwrite=args.overwrite)
    hidden = "sealed" if args.effect == "random" else [e.to_json() for e in effects]
    _print_json({"run": str(run_dir), "hidden": hidden})


# A --magnitude far beyond what the lab twin draws for an effect makes its simulation
# diverge (NaN deep inside Drake): refuse it up front, naming the option.
MAGNITUDE_HEADROOM = 100.0


def _check_magnitude(args, random_effects):
    import numpy as np

    typical = [float(np.max(np.abs(np.atleast_1d(np.asarray(e.magnitude, dtype=float)))))
               for seed in range(5)
               for e in random_effects(args.effect, np.random.default_rng(seed), args.joint)
               if e.magnitude is not None]
    if typical and abs(args.magnitude) > MAGNITUDE_HEADROOM * max(typical):
        raise ValueError(f"--magnitude {args.magnitude:g}: the lab twin draws {args.effect} "
                         f"up to about {max(typical):.3g}; more than {MAGNITUDE_HEADROOM:g}x "
                         "that is outside what it can simulate")


def _preflight(args, purpose, holdout=None):
    """Read and check the runs before a long analysis; the reader's warnings on stderr."""
    from cornerlab.runs.preflight import read_runs_for

    _, warnings = read_runs_for(args.runs, purpose, holdout=holdout)
    for w in warnings:
        print(f"cornerlab {args.command}: warning: {w}", file=sys.stderr)


def cmd_diagnose(args):
    from cornerlab.diagnosis.diagnose import diagnose

    _preflight(args, "a diagnosis", holdout=args.holdout)
    report = diagnose(args.runs, args.out, model=args.model, progress=not args.no_progress,
                      holdout_fraction=args.holdout, refine=args.refine)
    _print_json(diagnosis_summary(report))


def diagnosis_summary(report) -> dict:
    """What `cornerlab diagnose` prints: report.json's keys other tools read, compact (the
    whole report is DIR/report.json)."""
    drive = report.get("drive_settings") or {}
    return {
        "causes": [{k: c.get(k) for k in ("effect", "joint", "parameters", "uncertainty",
                                          "contribution")}
                   | ({"parameters_linear": c.get("parameters_linear")} if c.get("refined")
                      else {}) for c in report["causes"]],
        "refinement": report.get("refinement"),
        "aliases": report["aliases"],
        "rejected": [f"{r['effect']}[{r['joint']}]: {r['reason']}" for r in report["rejected"]],
        "unexplained": [{k: u.get(k) for k in ("channel", "joint", "rms", "noise", "ratio")}
                        for u in report["unexplained"]],
        "gain": report["gain"], "gain_kind": report["gain_kind"],
        "drive_settings": {k: drive.get(k) for k in ("delays", "delays_uncertainty",
                                                     "hidden_ki", "used")},
        "extended_model": report["extended_model"], "wall_seconds": report["wall_seconds"],
    }


def cmd_score(args):
    from cornerlab.diagnosis.score import score

    _preflight(args, "scoring")
    report = score(args.runs, args.model, args.out, nominal_model=args.nominal,
                   progress=not args.no_progress)
    _print_json(report)


def cmd_optimize(args):
    from cornerlab.optimization.motion_generator import run_optimize

    config = None
    if args.as_posed:
        from cornerlab.optimization.side_problem import thesis_as_posed

        config = thesis_as_posed(args.as_posed)
    report = run_optimize(args.out, starts=args.starts, progress=not args.no_progress,
                          workers=args.workers, scheduler=args.scheduler, config=config)
    _print_json({"sides": [{k: side[k] for k in ("cost", "peak_speed_m_s", "duration_s")}
                           for side in report["sides"]], "wall_seconds": report["wall_seconds"]})


def cmd_compare(args):
    from cornerlab.diagrams.compare import run_compare

    report = run_compare(args.out, progress=not args.no_progress, generator_file=args.generator)
    _print_json(report)


def cmd_import_kuka(args):
    from cornerlab.importers.kuka_kr300 import import_kuka_run

    _print_json({"run": str(import_kuka_run(args.path, args.out, overwrite=args.overwrite))})


def cmd_sweep_detection(args):
    from cornerlab.sweeps.detection import DetectionSweepConfig, run_detection_sweep

    config = _load_config(DetectionSweepConfig, args.config, args.overrides)
    config.cases, config.seed = args.cases, args.seed
    summary = run_detection_sweep(config, args.out, workers=args.workers,
                                  scheduler=args.scheduler, resume=args.resume,
                                  progress=not args.no_progress)
    _print_json({k: summary[k] for k in (
        "cases", "failed", "engine", "workers", "wall_seconds", "detection_rate",
        "wrong_name_rate", "false_positive_rate", "unexplained_flag_rate", "calibration")})


def cmd_study(args):
    from cornerlab.studies import run_main_study

    run_main_study(Path(args.out), progress=not args.no_progress, parts=args.part,
                   results=args.results, workers=args.workers, scheduler=args.scheduler)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="cornerlab",
        description="A Drake digital twin of an industrial robot's path accuracy at sharp "
                    "corners (ABB IRB 1600, thesis reference in README).")
    sub = parser.add_subparsers(dest="command", required=True)

    kin = sub.add_parser("kinematics", help="forward / inverse kinematics of the robot model")
    kin_sub = kin.add_subparsers(dest="kin_command", required=True)
    fk = kin_sub.add_parser("fk", help="flange, wrist centre and tool point of a joint vector")
    fk.add_argument("--q", type=_vector, required=True, help="Q1,...,Q6 in radians")
    fk.add_argument("--model", help="robot parameter file")
    fk.set_defaults(func=cmd_fk)
    ik = kin_sub.add_parser("ik", help="every inverse-kinematics branch of a point")
    ik.add_argument("--xyz", type=_vector, required=True, help="X,Y,Z in metres, base frame")
    ik.add_argument("--point", choices=["wrist_center", "flange"], default="wrist_center")
    ik.add_argument("--model", help="robot parameter file")
    ik.set_defaults(func=cmd_ik)

    render = sub.add_parser("render", help="render a diagram's block graph (Graphviz)")
    render.add_argument("diagram", nargs="?", help="diagram name (see --list)")
    render.add_argument("--out", type=Path, help="output .svg (or .dot, .png)")
    render.add_argument("--list", action="store_true", help="name the diagrams")
    render.add_argument("--max-depth", type=int, default=2,
                        help="nesting shown (1: the station as one block)")
    render.add_argument("--full", action="store_true",
                        help="Drake's full view: every port of every system, every logger")
    render.set_defaults(func=cmd_render)

    show = sub.add_parser("show", help="Meshcat view of the robot; HTML animation of a run")
    show.add_argument("--run", type=Path, help="a run folder to animate")
    show.add_argument("--html", type=Path, help="write a standalone HTML animation here")
    show.add_argument("--model", help="robot parameter file")
    show.add_argument("--seconds", type=float, default=0.0,
                      help="keep the live Meshcat server up this long (0: until Ctrl-C)")
    show.set_defaults(func=cmd_show)

    square = sub.add_parser("square", help="the 10 cm square experiment (thesis ch. 7)")
    square.add_argument("--controller", choices=["abb", "orbital"], default="abb")
    square.add_argument("--generator", type=Path,
                        help="orbital: the motion-generator YAML (default: the shipped one, "
                             "models/orbital_generator.yaml)")
    square.add_argument("--out", type=Path, required=True)
    _add_config_args(square)
    square.set_defaults(func=cmd_square)

    opt = sub.add_parser("optimize", help="the motion generators h(theta) per side "
                                          "(MathematicalProgram + IPOPT, multi-start)")
    opt.add_argument("--out", type=Path, required=True)
    opt.add_argument("--starts", type=int, default=8, help="initial guesses per side")
    opt.add_argument("--as-posed", choices=("time", "path"), default=None,
                     help="sec 5.4 as the thesis posed it (no sec 8.2 acceleration limit), "
                          "the cost measured per unit time or per unit path")
    _add_dask_args(opt)
    opt.add_argument("--no-progress", action="store_true")
    opt.add_argument("--overwrite", action="store_true",
                     help="replace a previous output of this command")
    opt.set_defaults(func=cmd_optimize)

    cmp_ = sub.add_parser("compare", help="ABB profile, Toppra, single- and multi-start "
                                          "optimum on the square")
    cmp_.add_argument("--out", type=Path, required=True)
    cmp_.add_argument("--generator", type=Path, help="the multi-start generator YAML")
    cmp_.add_argument("--no-progress", action="store_true")
    cmp_.add_argument("--overwrite", action="store_true",
                      help="replace a previous output of this command")
    cmp_.set_defaults(func=cmd_compare)

    imp = sub.add_parser("import", help="convert another robot's recordings into a run")
    imp_sub = imp.add_subparsers(dest="importer", required=True)
    kk = imp_sub.add_parser("kuka-kr300", help="a recorded KUKA KR300 R2500 run (.mat)")
    kk.add_argument("path", type=Path, help="the run folder or its .mat file (a relative path "
                    "that does not exist is looked up under $CORNERLAB_KUKA_DATA)")
    kk.add_argument("--out", type=Path, required=True, help="the run folder to write")
    kk.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    kk.set_defaults(func=cmd_import_kuka)

    fr = sub.add_parser("friction", help="friction identification and validation (thesis 4.1)")
    fr_sub = fr.add_subparsers(dest="friction_command", required=True)
    fi = fr_sub.add_parser("identify", help="the constant-speed experiments -> friction maps")
    fi.add_argument("--out", type=Path, required=True)
    fi.add_argument("--no-progress", action="store_true")
    fi.add_argument("--overwrite", action="store_true")
    fi.set_defaults(func=cmd_friction_identify)
    fv = fr_sub.add_parser("validate", help="sinusoids and circles with and without the maps")
    fv.add_argument("--out", type=Path, required=True)
    fv.add_argument("--maps", type=Path, help="folder with the identified maps "
                                                "(default: the ones shipped in models/)")
    fv.add_argument("--quick", action="store_true", help="0.5 rad/s and one circle only")
    fv.add_argument("--model", help="the robot's parameter file (default: the nominal IRB 1600)")
    fv.add_argument("--belief", help="the controllers' model (default: the robot's file)")
    _add_dask_args(fv)
    fv.add_argument("--no-progress", action="store_true")
    fv.add_argument("--overwrite", action="store_true")
    fv.set_defaults(func=cmd_friction_validate)

    lab = sub.add_parser("lab-data", help="a measured run from the lab twin, with a hidden "
                                          "effect")
    lab.add_argument("--experiment", required=True,
                     choices=["square", "circle", "sine", "constant-velocity", "excitation"])
    lab.add_argument("--effect", required=True,
                     help="an effect of the catalog (friction, backlash, joint_elasticity, "
                          "delay, joint_offset, link_length, camera_registration, payload, "
                          "hidden_integrator, static_torque), random or none")
    lab.add_argument("--joint", type=int, help="joint of the effect (default: drawn)")
    lab.add_argument("--magnitude", type=float, help="its size (default: drawn, see README)")
    lab.add_argument("--seed", type=int, required=True)
    lab.add_argument("--out", type=Path, required=True)
    lab.add_argument("--model", help="the nominal robot (default irb1600)")
    lab.add_argument("--hidden-robot", type=Path,
                     help="a robot file the twin really is (other masses, inertias), the "
                          "hidden effect added to it (default: the nominal robot)")
    lab.add_argument("--no-progress", action="store_true")
    lab.add_argument("--overwrite", action="store_true")
    lab.set_defaults(func=cmd_lab_data)

    diag = sub.add_parser("diagnose", help="what the simulation gets wrong, the cause, the "
                                           "extended model, the gain")
    diag.add_argument("runs", nargs="+", type=Path, help="run folders")
    diag.add_argument("--out", type=Path, required=True)
    diag.add_argument("--model", help="the belief (default: the runs' robot_model)")
    diag.add_argument("--holdout", type=float, default=0.4,
                      help="fraction of each run held out for scoring (default 0.4)")
    diag.add_argument("--refine", action="store_true",
                      help="refine the named causes' parameters together by replay (bounded "
                           "least squares over simulations; tens of replays: a 10 s run "
                           "takes ~2x longer); the linear values stay in parameters_linear")
    diag.add_argument("--no-progress", action="store_true")
    diag.add_argument("--overwrite", action="store_true",
                      help="replace a previous output of this command")
    diag.set_defaults(func=cmd_diagnose)

    sc = sub.add_parser("score", help="the gain of a model on runs it was not fitted on")
    sc.add_argument("runs", nargs="+", type=Path)
    sc.add_argument("--model", required=True, help="the model file to score")
    sc.add_argument("--nominal", help="the nominal model (default: the runs' robot_model)")
    sc.add_argument("--out", type=Path, required=True)
    sc.add_argument("--no-progress", action="store_true")
    sc.add_argument("--overwrite", action="store_true",
                    help="replace a previous output of this command")
    sc.set_defaults(func=cmd_score)

    exc = sub.add_parser("excite", help="an excitation trajectory designed for inertial "
                                        "identification (Fourier series, IPOPT)")
    exc.add_argument("--out", type=Path, required=True)
    exc.add_argument("--results", action="store_true",
                     help="also write docs/results/excitation.json")
    _add_config_args(exc)
    exc.set_defaults(func=cmd_excite)

    sweep = sub.add_parser("sweep", help="sweeps over many cases on the Dask engine")
    sweep_sub = sweep.add_subparsers(dest="sweep_command", required=True)
    det = sweep_sub.add_parser("detection", help="hide drawn truths in realistic lab-twin runs, "
                                                 "diagnose each, measure the detection rates")
    det.add_argument("--cases", type=int, required=True, help="number of cases")
    det.add_argument("--seed", type=int, default=0, help="the cases' seed (default 0)")
    det.add_argument("--out", type=Path, required=True,
                     help="folder for cases.csv, summary.json, the plots and each case's run")
    where = det.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local Dask worker processes (default 2)")
    where.add_argument("--scheduler", help="address of a running Dask scheduler, "
                                           "e.g. tcp://host:8786")
    det.add_argument("--resume", action="store_true",
                     help="continue the sweep in --out without redoing finished cases")
    det.add_argument("--no-progress", action="store_true")
    det.add_argument("--config", type=Path, help="YAML DetectionSweepConfig (sweeps/detection.py)")
    det.add_argument("--set", dest="overrides", action="append", metavar="YAML",
                     help="YAML override, e.g. --set '{duration: 2.0}' (repeatable)")
    det.set_defaults(func=cmd_sweep_detection)

    study = sub.add_parser("study", help="the main study: every experiment, one report")
    study.add_argument("--out", type=Path, default=Path("out/study"))
    study.add_argument("--no-progress", action="store_true")
    study.add_argument("--part", action="append", metavar="NAME",
                       help="run only this part (repeatable; names in studies.PARTS)")
    study.add_argument("--results", action="store_true",
                       help="also write each part's figures to docs/results/study_PART.json")
    study.add_argument("--overwrite", action="store_true",
                       help="replace a previous output of this command")
    _add_dask_args(study)  # the parts are cases of the Dask engine (studies.py)
    study.set_defaults(func=cmd_study)
    return parser


# Commands that write a folder: through runs/output_folder.py (a temporary sibling renamed
# into place at the end, a marker file naming the command, --overwrite to replace).
# (`sweep detection` writes its folder case by case and resumes in it: not listed.)
FOLDER_COMMANDS = ("square", "optimize", "compare", "friction identify", "friction validate",
                   "lab-data", "diagnose", "score", "excite", "study")
# Numeric options' ranges: (low, high, low_open, high_open, unit); every float must be finite.
OPTION_RANGES = {
    "holdout": (0.0, 1.0, True, True, "fraction of each run"),
    "seed": (0, 2**63 - 1, False, False, ""),
    "joint": (1, 64, False, False, ""),
    "starts": (1, 10_000, False, False, "initial guesses"),
    "workers": (1, 256, False, False, "processes"),
    "cases": (1, 1_000_000, False, False, "cases"),
    "max_depth": (0, 100, False, False, "levels"),
    "seconds": (0.0, 1e7, False, False, "s"),
}
# Exceptions that are a safety stop (exit 3, the partial output kept), by class name so
# that this module imports nothing heavy.
SAFETY_STOPS = ("SimulationStopped", "ReplayStopped")


def _command_name(args) -> str:
    sub = {"friction": "friction_command", "kinematics": "kin_command", "import": "importer",
           "sweep": "sweep_command"}
    extra = getattr(args, sub.get(args.command, ""), None)
    return f"{args.command} {extra}" if extra else args.command


def _check_numbers(args) -> None:
    """ValueError naming the option when a number is not finite or out of its range."""
    import math

    for dest, value in vars(args).items():
        option = "--" + dest.replace("_", "-")
        values = value if isinstance(value, list) else [value]
        for v in values:
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"{option} {v}: must be a finite number")
        if dest in OPTION_RANGES and value is not None and not isinstance(value, bool):
            lo, hi, lo_open, hi_open, unit = OPTION_RANGES[dest]
            if (value <= lo if lo_open else value < lo) or (value >= hi if hi_open else
                                                            value > hi):
                span = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
                raise ValueError(f"{option} {value}: must lie in {span}"
                                 + (f" ({unit})" if unit else ""))


def _is_safety_stop(exc) -> bool:
    return any(cls.__name__ in SAFETY_STOPS for cls in type(exc).__mro__)


def _run(args, name) -> None:
    if name in FOLDER_COMMANDS and getattr(args, "out", None) is not None:
        from cornerlab.runs.output_folder import output_folder

        # `study --part X` redoes some parts: the others' folders are kept.
        update = name == "study" and bool(getattr(args, "part", None))
        with output_folder(args.out, name, overwrite=getattr(args, "overwrite", False),
                           keep_on=_is_safety_stop, update=update) as tmp:
            args.out = tmp
            args.func(args)
    else:
        args.func(args)


def main(argv=None) -> int:
    """Exit 0; 2 for any error (`cornerlab <command>: error: ...`, naming what and where);
    3 only for a safety stop (its partial output is kept, marked complete: false)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    name = _command_name(args)

    def say(kind, text):
        from cornerlab.runs.output_folder import unalias

        print(f"cornerlab {name}: {kind}: {unalias(str(text))}", file=sys.stderr)

    try:
        _check_numbers(args)
        _run(args, name)
    except KeyboardInterrupt:
        say("error", "interrupted")
        return 130
    except SystemExit as exc:
        if exc.code in (None, 0):
            return 0
        say("error", str(exc.code).removeprefix(f"cornerlab {name}: "))
        return 2
    except Exception as exc:  # every error ends as a message and exit 2, never a traceback
        if _is_safety_stop(exc):
            say("stopped", exc)
            return 3
        known = isinstance(exc, (ValueError, OSError))
        say("error", exc if known else f"{type(exc).__name__}: {exc}")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

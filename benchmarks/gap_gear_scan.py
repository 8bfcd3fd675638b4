"""A gap's gear: whether a gap rattles against its gear's stiffness, and what choosing it gains.

A sweep case with a hidden gap (default: seed 10's case 13, a 0.70 mrad gap on axis 1 on
a 5e5 N m/rad gear, a sine, the miss that led to diagnosis/gap_gear.py) is made again from
its seed, then replayed with the hidden gap at its hidden width and the hidden drive on
gears of several stiffnesses: the truth's own form (truths/catalog_forms.py, an explicit
stiffness) at each --stiffness, and the catalog's form (a `stiffest` gear) at the
drivetrain's margin and at gap_gear's. Each row states the RMS of the joint's torque
residual above RattleConfig.cutoff_hz on the fitting rows (the fast band gap_gear.py
compares; the run's own noise is the floor) and on all rows. The case's diagnosis,
with the gear it chose, is recorded beside.

Then what the choice gains on sweeps that ran after it was made (--choice-seeds, default
13 14 15, the fresh seeds of README's second pool): every gap case of those seeds
(catalog-form backlash, drawn from (seed, index) as the sweep draws them) is made again
and diagnosed twice, as the sweep does and with the gap left on the catalog's gear
(GapGearConfig(min_reduction=1.0): no drop is large enough), each scored as the sweep
scores it (sweeps/detection.score_case). The cases run on the Dask engine
(sweeps/engine.run_cases).

Usage: python benchmarks/gap_gear_scan.py [--seed 10] [--case 13]
       [--stiffness 3e5 3.5e5 4e5 4.5e5 5e5] [--choice-seeds 13 14 15] [--cases 300]
       [--workers 2] [--out out/gap_gear_scan] [--name gap_gear_scan]
Writes docs/results/NAME.json (figures/results_file.write_results).
"""

import argparse
import json
from pathlib import Path


def scan(seed, index, stiffnesses, out):
    import numpy as np

    from cornerlab.diagnosis.diagnose import (
        HOLDOUT_FRACTION,
        SELECT_FRACTION,
        _replayer,
        diagnose,
        load_belief,
    )
    from cornerlab.diagnosis.drive_estimation import with_drive
    from cornerlab.diagnosis.experiments import ExperimentConfig
    from cornerlab.diagnosis.gap_gear import (
        GapGearConfig,
        fast_band_rms,
        gear_stiffness,
        replay_time_step,
    )
    from cornerlab.diagnosis.rattle import RattleConfig
    from cornerlab.diagnosis.signals import signals_from_run
    from cornerlab.models.effects import TransmissionParams
    from cornerlab.runs.run_format import read_run
    from cornerlab.sweeps.detection import DetectionSweepConfig, draw_case
    from cornerlab.systems.drivetrain import STIFFEST_MARGIN
    from cornerlab.truths.catalog_forms import GAP_GEAR_STIFFNESS
    from cornerlab.truths.library import Truth
    from cornerlab.truths.twin import make_truth_run

    case = draw_case(DetectionSweepConfig(seed=seed), index)
    truth = Truth.from_json(case["truth"])
    if truth.name != "backlash":
        raise SystemExit(f"seed {seed} case {index} hides {truth.name}, not a catalog-form "
                         "gap (backlash)")
    folder = Path(out) / case["key"]
    run_dir = make_truth_run(case["experiment"], truth, folder, seed=case["seed"],
                             experiment_config=ExperimentConfig(
                                 duration=case["duration"],
                                 circle_travel_time=case["circle_travel_time"]),
                             overwrite=True)
    sealed = json.loads((folder / "truth.sealed.json").read_text(encoding="utf-8"))
    run = with_drive(read_run(run_dir), sealed["drive"])  # the hidden drive
    belief = load_belief([run], None)
    signals = [signals_from_run(run, belief, holdout_fraction=HOLDOUT_FRACTION,
                                select_fraction=SELECT_FRACTION, name=str(run_dir))]
    replay_all = _replayer([run], signals)
    joint, width = truth.joint, float(truth.magnitude)
    cutoff = RattleConfig().cutoff_hz

    def row(form, transmission):
        model = belief.copy()
        model.effects.transmissions.append(transmission)
        residuals = replay_all(model)
        return {"form": form,
                "stiffness_n_m_per_rad": gear_stiffness(model, joint, replay_time_step(run)),
                "fast_band_fit_rms_n_m": fast_band_rms(signals, residuals, joint, cutoff),
                "fast_band_all_rms_n_m": fast_band_rms(signals, residuals, joint, cutoff,
                                                       which="all")}

    rows = [row("truth (explicit stiffness)",
                TransmissionParams(joint=joint, backlash=width, stiffness=float(k)))
            for k in stiffnesses]
    for margin in (STIFFEST_MARGIN, GapGearConfig().stiff_margin):
        rows.append(row(f"catalog (stiffest, margin {margin:g})",
                        TransmissionParams(joint=joint, backlash=width, stiffest=True,
                                           stiffest_margin=margin)))
    nominal = replay_all(belief)
    report = diagnose([run_dir], folder / "diagnosis", progress=False, plots=False)
    named = [{"effect": c["effect"], "joint": c.get("joint"),
              "parameters": c["parameters"], "uncertainty": c["uncertainty"],
              **({"gap_gear": c["gap_gear"]} if "gap_gear" in c else {})}
             for c in report["causes"]]
    return {"seed": seed, "case": index, "experiment": case["experiment"],
            "hidden": {"effect": truth.name, "joint": joint, "width_rad": width,
                       "stiffness_n_m_per_rad": GAP_GEAR_STIFFNESS},
            "drive": sealed["drive"], "cutoff_hz": cutoff,
            "nominal_fast_band_fit_rms_n_m": fast_band_rms(signals, nominal, joint, cutoff),
            "replays": rows, "diagnosis": named,
            "named_right": any(c["effect"] in ("backlash", "lost_motion")
                               and c.get("joint") == joint for c in named),
            "width_error_in_sigma": next(
                (float((c["parameters"]["backlash"] - width) / c["uncertainty"]["backlash"])
                 for c in named if c["effect"] == "backlash" and c.get("joint") == joint
                 and np.isfinite(c["uncertainty"].get("backlash", np.nan))), None)}


def with_and_without_choice(seed, index, out):
    """Worker side: one gap case, diagnosed with the gear choice and without it."""
    from cornerlab.diagnosis.diagnose import diagnose
    from cornerlab.diagnosis.gap_gear import GapGearConfig
    from cornerlab.sweeps.detection import (
        DetectionSweepConfig,
        draw_case,
        expected_values,
        run_case,
        score_case,
    )
    from cornerlab.truths.library import Truth

    case = draw_case(DetectionSweepConfig(seed=seed), index)
    folder = Path(out) / f"seed{seed}"
    with_choice = run_case(case, str(folder))  # the sweep's own path
    case_dir = folder / "cases" / case["key"]
    truth = Truth.from_json(case["truth"])
    sealed = json.loads((case_dir / "truth.sealed.json").read_text(encoding="utf-8"))
    report = diagnose([case_dir / "run"], case_dir / "diagnosis_catalog_gear", progress=False,
                      plots=False, gap_gear=GapGearConfig(min_reduction=1.0))
    without = score_case(case, truth, report, expected_values(truth, sealed))
    moved = [c["gap_gear"] for c in json.loads(
        (case_dir / "diagnosis" / "report.json").read_text(encoding="utf-8"))["causes"]
             if "gap_gear" in c and c["gap_gear"]["chosen_n_m_per_rad"]
             > c["gap_gear"]["stiffness_n_m_per_rad"][0]]

    def verdict(row):
        return {"detected": row["detected"] is True, "causes": row["causes"],
                "calibration_z": row["calibration_z"]}

    return {"seed": seed, "case": index, "experiment": case["experiment"],
            "width_rad": truth.magnitude, "gear_moved": bool(moved),
            "with_choice": verdict(with_choice), "catalog_gear": verdict(without)}


def gear_choice(seeds, cases, out, workers):
    """The gap cases of `seeds`' sweeps with the gear choice and without it."""
    import math

    from cornerlab.sweeps.detection import DetectionSweepConfig, draw_case
    from cornerlab.sweeps.engine import run_cases

    jobs = [{"seed": s, "index": i, "out": str(out)} for s in seeds for i in range(cases)
            if draw_case(DetectionSweepConfig(seed=s), i)["truth"]["name"] == "backlash"]
    outcomes, engine = run_cases(with_and_without_choice, jobs,
                                 keys=[f"seed{j['seed']}_case{j['index']}" for j in jobs],
                                 workers=workers, description="gap cases")
    failed = [{"key": o.key, "error": o.error} for o in outcomes if not o.ok]
    rows = [o.value for o in outcomes if o.ok]

    def counts(which):
        zs = [r[which]["calibration_z"] for r in rows
              if r[which]["detected"] and math.isfinite(r[which]["calibration_z"])]
        return {"detected": sum(r[which]["detected"] for r in rows),
                "within_2_sigma": sum(abs(z) <= 2.0 for z in zs), "calibrated": len(zs)}

    return {"seeds": list(seeds), "cases_per_seed": cases, "gap_cases": len(jobs),
            "engine": engine.engine, "workers": engine.workers, "failed": failed,
            "with_choice": counts("with_choice"), "catalog_gear": counts("catalog_gear"),
            "gear_moved": sum(r["gear_moved"] for r in rows),
            "verdict_changed": sum(r["with_choice"]["detected"] != r["catalog_gear"]["detected"]
                                   for r in rows),
            "rows": rows}


def main(argv=None):
    from cornerlab.figures.results_file import code_version, write_results

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=10)
    parser.add_argument("--case", type=int, default=13)
    parser.add_argument("--stiffness", type=float, nargs="+",
                        default=[3e5, 3.5e5, 4e5, 4.5e5, 5e5])
    parser.add_argument("--choice-seeds", type=int, nargs="*", default=[13, 14, 15],
                        help="sweep seeds whose gap cases measure the choice (none: skip)")
    parser.add_argument("--cases", type=int, default=300, help="cases per sweep seed")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("out/gap_gear_scan"))
    parser.add_argument("--name", default="gap_gear_scan")
    args = parser.parse_args(argv)
    code_version()  # this code, taken before the run
    results = scan(args.seed, args.case, args.stiffness, args.out)
    if args.choice_seeds:
        results["gear_choice"] = gear_choice(args.choice_seeds, args.cases,
                                             args.out / "choice", args.workers)
    path = write_results(args.name, results)
    print(json.dumps({"results": str(path)}))


if __name__ == "__main__":
    main()

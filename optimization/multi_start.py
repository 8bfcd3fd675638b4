"""Multi-start (thesis sec 8.2): every side from several initial guesses, on the Dask engine
(sweeps/engine.run_cases), the distinct local minima per side, and `cornerlab optimize`.

Each case is one (side, start) solve. A worker builds a side's problem (the transverse
linearization on the theta grid) once and reuses it for every start of that side it runs.
"""

from __future__ import annotations

import time

import numpy as np

from cornerlab.optimization.side_problem import (
    OptimizeConfig,
    build_side_problem,
    check_constraints,
)
from cornerlab.optimization.side_solve import initial_guesses, solve_side

# -- multi-start -------------------------------------------------------------------------
_SIDE_PROBLEMS: dict = {}  # per worker process: (side, config) -> SideProblem


def solve_start(config: OptimizeConfig, side: int, start: int, guess) -> dict:
    """One case of the sweep (module-level, run on a Dask worker): side `side` from initial
    guess `guess`; the side's problem is built once per worker and config."""
    key = (side, repr(config))
    if key not in _SIDE_PROBLEMS:
        from cornerlab.models.robot_params import load_robot

        _SIDE_PROBLEMS[key] = build_side_problem(load_robot(config.robot_model), config, side)
    out = solve_side(_SIDE_PROBLEMS[key], guess)
    out.update(side=side, start=start)
    return out


def distinct_minima(results, problem_theta, tolerance):
    """Group results whose h differ by at most ``tolerance`` m/s on problem_theta."""
    groups = []
    for r in sorted(results, key=lambda r: (np.isnan(r["cost"]), r["cost"])):
        h = np.polynomial.polynomial.polyval(problem_theta, r["alphas"])
        for g in groups:
            if np.max(np.abs(h - g["h"])) <= tolerance:
                g["starts"].append(r["start"])
                break
        else:
            groups.append({"h": h, "best": r, "starts": [r["start"]]})
    return groups


def profile_summary(alphas, side_length, end_tolerance) -> dict:
    from cornerlab.planning.orbital_motion import PolynomialGenerator, side_duration

    g = PolynomialGenerator(alphas, side_length)
    theta = np.linspace(0.0, side_length, 2001)
    return {"alphas": [float(v) for v in alphas],
            "peak_speed_m_s": float(g.h(theta).max()),
            "duration_s": float(side_duration(g, 0.0, side_length - end_tolerance,
                                              end_tolerance))}


def optimize_square(config: OptimizeConfig | None = None, starts: int = 8,
                    workers: int | None = None, progress: bool = True,
                    scheduler: str | None = None) -> dict:
    """All sides, all starts (start 0 = the single-start, thesis-like run), on Dask
    (`sweeps.engine.run_cases`: a LocalCluster of `workers` processes, or the cluster at
    `scheduler`). workers=1 without a scheduler solves in this process.

    Returns {"sides": [...], "single_start": [...], "wall_seconds", "solve_seconds", ...}.
    """
    from cornerlab.models.robot_params import load_robot
    from cornerlab.sweeps.engine import run_cases

    config = config or OptimizeConfig()
    if starts < 1:
        raise ValueError(f"optimize: starts must be >= 1, got {starts}")
    params = load_robot(config.robot_model)
    guesses = initial_guesses(config, starts)
    num_sides = len(config.directions)
    cases = [(config, side, k, g) for side in range(num_sides) for k, g in enumerate(guesses)]
    keys = [f"side{side + 1}-start{k}" for side in range(num_sides) for k in range(starts)]
    t0 = time.perf_counter()
    outcomes, engine = run_cases(
        solve_start, cases, keys=keys, workers=workers, scheduler=scheduler,
        progress=progress, description="optimize (sides x starts)",
        inline=(workers == 1 and not scheduler))
    failed = [o for o in outcomes if not o.ok]
    if failed:
        raise RuntimeError(f"optimize: {len(failed)} solve(s) failed, first {failed[0].key}: "
                           f"{failed[0].error}\n{failed[0].traceback}")
    results = [o.value for o in outcomes]
    wall = time.perf_counter() - t0
    theta = np.linspace(0.0, config.side, 1001)
    sides, single = [], []
    for side in range(num_sides):
        mine = [r for r in results if r["side"] == side]
        for r in mine:
            r["violations"] = (check_constraints(params, config, side, r["alphas"])
                               if np.isfinite(r["cost"]) else ["cost not finite"])
        # A local minimum: IPOPT converged and every constraint holds densely.
        good = [r for r in mine if r["converged"] and not r["violations"]]
        converged = bool(good)
        if not good:  # fall back to feasible points IPOPT stopped at (flagged)
            good = [r for r in mine if not r["violations"]]
        groups = distinct_minima(good, theta, config.distinct_tolerance)
        if not groups:
            raise RuntimeError(f"optimize: no start of side {side + 1} ended at a feasible "
                               f"point: {[(r['start'], r['status']) for r in mine]}")
        best = groups[0]["best"]
        s = profile_summary(best["alphas"], config.side, config.end_tolerance)
        s.update(cost=best["cost"], violations=best["violations"], converged=converged)
        s["local_minima"] = []
        for g in groups:
            m = profile_summary(g["best"]["alphas"], config.side, config.end_tolerance)
            m.update(cost=g["best"]["cost"], starts=sorted(g["starts"]),
                     ipopt_status=g["best"]["status"])
            s["local_minima"].append(m)
        s["not_converged"] = [{"start": r["start"], "ipopt_status": r["status"],
                               "cost": r["cost"], "violations": r["violations"]}
                              for r in mine if not any(r is g for g in good)]
        s["initial_cost"] = next(r["initial_cost"] for r in mine if r["start"] == 0)
        sides.append(s)
        first = next(r for r in mine if r["start"] == 0)
        f = profile_summary(first["alphas"], config.side, config.end_tolerance)
        f.update(cost=first["cost"], ipopt_status=first["status"],
                 wall_seconds=first["wall_seconds"], violations=first["violations"])
        single.append(f)
    return {"sides": sides, "single_start": single, "wall_seconds": wall,
            "solve_seconds": [r["wall_seconds"] for r in results], "starts": starts,
            "workers": engine.workers, "engine": engine.engine,
            "scheduler": engine.scheduler}


def run_optimize(out_dir, *, starts: int = 8, progress: bool = True,
                 config: OptimizeConfig | None = None, workers: int | None = None,
                 scheduler: str | None = None) -> dict:
    """``cornerlab optimize``: out_dir/generator.yaml (multi-start best per side),
    out_dir/generator_single_start.yaml and out_dir/report.json."""
    import json
    from pathlib import Path

    from cornerlab.planning.orbital_motion import (
        GeneratorSide,
        MotionGeneratorFile,
        save_generator_file,
    )
    from cornerlab.runs.atomic import write_text_atomic

    config = config or OptimizeConfig()
    out_dir = Path(out_dir)
    # One side alone, single start, in this process: the benchmark of sec 5.4's solve.
    from cornerlab.models.robot_params import load_robot

    t0 = time.perf_counter()
    problem = build_side_problem(load_robot(config.robot_model), config, 0)
    solve_side(problem, initial_guesses(config, 1)[0])
    one_side = time.perf_counter() - t0
    result = optimize_square(config, starts=starts, workers=workers, progress=progress,
                             scheduler=scheduler)
    measure = ("time integral of the squared path error (m^2 s)"
               if config.cost_measure == "time"
               else "integral per unit path of the squared path error (m^3)")
    note = (f"design gains: {config.design_gains}; acceleration limits: "
            f"{'on' if config.use_acceleration_limits else 'off'}; cost = sum over "
            f"Table 5.1 of the {measure}")
    for name, sides, source in (
            ("generator.yaml", result["sides"], f"cornerlab optimize, best of {starts} starts"),
            ("generator_single_start.yaml", result["single_start"],
             "cornerlab optimize, single start (thesis-like bell, 0.05 m/s)")):
        save_generator_file(MotionGeneratorFile(
            side_length=config.side, end_tolerance=config.end_tolerance,
            sides=[GeneratorSide(alphas=list(s["alphas"]), cost=s["cost"]) for s in sides],
            source=source, notes=note), out_dir / name)
    report = {
        "sides": result["sides"],
        "single_start": result["single_start"],
        "wall_seconds": result["wall_seconds"],
        "one_side_single_start_seconds": one_side,
        "starts": starts,
        "workers": result["workers"],
        "engine": result["engine"],
        "scheduler": result["scheduler"],
        "design_gains": config.design_gains,
        "cost_measure": config.cost_measure,
        "use_acceleration_limits": config.use_acceleration_limits,
        "generator_file": "generator.yaml",
        "notes": note,
    }
    write_text_atomic(out_dir / "report.json", json.dumps(report, indent=2) + "\n")
    return report

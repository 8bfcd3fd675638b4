"""Speed of the simulations and the optimization, measured in one run (`make bench`).

* square: the full ABB square experiment (plant, robot friction, axis computer, reference
  player, camera, loggers, safety monitor) simulated for 5, 10 and 20 s (the square takes
  9.84 s; after it the robot holds its last pose), its real-time factor, and its wall
  time over the bare MultibodyPlant stepping the same simulated time (same discrete step,
  constant actuation), the two interleaved and the best of `--repeat` kept for each;
* optimization: one side's single-start solve (side 1, in this process) and the default
  multi-start (8 starts x 4 sides on the Dask engine, `--workers` local processes);
* diagnosis: a full-catalog diagnosis of one lab-twin run of 5, 10 and 20 s, without and
  with the refinement by replay (best of --repeat).

The machine's core count and its load average (other work shares it) are recorded with
the figures; each timing has its wall time and, where it runs in this process, its CPU
time (what an idle machine would show). Writes benchmarks/results.json and
docs/results/benchmarks.json (figures/results_file.write_results).

Usage: python benchmarks/run_benchmarks.py [--repeat 3] [--workers 2]
       [--only square|optimization|diagnosis]   (--only prints, writes nothing)
"""

import argparse
import json
import os
import time
from pathlib import Path

RUN_LENGTHS = (5.0, 10.0, 20.0)  # s


class Clock:
    """Wall and CPU (this process) seconds of a block."""

    def __enter__(self):
        self._wall, self._cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self._wall
        self.cpu = time.process_time() - self._cpu


def machine_yardstick(repeat=3, duration=10.0):
    """CPU seconds of the bare IRB 1600 plant stepping `duration` s (best of `repeat`): the
    machine's speed, on code no sweep or study changes, so that wall times measured in the
    machine's slow and fast hours can be compared."""
    from cornerlab.diagrams.experiment import load_models
    from cornerlab.diagrams.square import SquareStudyConfig

    config = SquareStudyConfig()
    robot, _ = load_models(config)
    return min(_bare_plant_seconds(robot, config.station.plant_time_step, duration)[1]
               for _ in range(repeat))


def machine_yardstick_two_at_once(workers=2):
    """`machine_yardstick` on `workers` Dask worker processes at the same time, their mean:
    the machine's speed with every core busy, as in a sweep or the study. On this virtual
    machine a core is slower while the other computes too, which the one-process
    yardstick does not see."""
    import sys

    import cloudpickle

    from cornerlab.sweeps.engine import run_cases

    # This script is not importable on the workers: its functions go by value.
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    outcomes, _ = run_cases(machine_yardstick, [()] * workers, workers=workers,
                            progress=False)
    failed = [o.error for o in outcomes if not o.ok]
    if failed:
        raise RuntimeError(f"yardstick on {workers} workers failed: {failed[0]}")
    return sum(o.value for o in outcomes) / workers


def cpu_counters():
    """The machine's CPU time since boot in clock ticks, from /proc/stat's first line:
    {"busy", "idle", "steal"}; None where there is no /proc/stat (not Linux)."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()
        user, nice, system, idle, iowait, irq, softirq, steal = (int(v) for v in fields[1:9])
    except (OSError, ValueError, IndexError):
        return None
    return {"busy": user + nice + system + irq + softirq, "idle": idle + iowait,
            "steal": steal}


def steal_share(before, after):
    """The share of the machine's CPU time between two `cpu_counters()` that the
    hypervisor gave to other guests (steal time): the cores this virtual machine had
    were that much less than its core count. None without the counters."""
    if not before or not after:
        return None
    delta = {k: after[k] - before[k] for k in before}
    total = sum(delta.values())
    return round(delta["steal"] / total, 3) if total > 0 else None


def _bare_plant_seconds(params, time_step, duration):
    """(wall, cpu) seconds of the bare plant simulating `duration` s (plant alone)."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from cornerlab.kinematics.dynamics import RobotDynamics
    from cornerlab.models.robot_plant import add_robot

    q0 = [0.0, 1.0592, 0.7031, 0.0, -1.9, 0.0]
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step))
    add_robot(plant, params)
    plant.Finalize()
    hold = RobotDynamics.from_params(params).gravity(q0)  # keeps the arm near q0
    source = builder.AddSystem(ConstantVectorSource(hold))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), q0)
    simulator.Initialize()
    with Clock() as clock:
        simulator.AdvanceTo(duration)
    return clock.wall, clock.cpu


def _square_seconds(config, robot, reference, duration):
    """(wall, cpu) seconds of the ABB square experiment simulating `duration` s (the
    diagram is built before the clock starts)."""
    from cornerlab.diagrams.experiment import build_experiment, player
    from cornerlab.diagrams.simulate import simulate

    experiment = build_experiment(robot, player(reference.period, reference.q, reference.qd,
                                                reference.tau_ff),
                                  config.station, name="square_abb")
    with Clock() as clock:
        result = simulate(experiment, duration, reference.q[0], reference.tau_ff[0],
                          safety=config.safety, progress=False)
    if not result.complete:
        raise RuntimeError(f"benchmark square: the run stopped: {result.stop_reason}")
    return clock.wall, clock.cpu


def benchmark_square(repeat, lengths=RUN_LENGTHS):
    from cornerlab.diagrams.experiment import load_models
    from cornerlab.diagrams.square import SquareStudyConfig, plan_abb_reference

    config = SquareStudyConfig()
    robot, belief = load_models(config)
    reference = plan_abb_reference(belief, config)
    step = config.station.plant_time_step
    rows = []
    for duration in lengths:
        square, bare = [], []
        for _ in range(repeat):  # interleaved: both see the same load
            square.append(_square_seconds(config, robot, reference, duration))
            bare.append(_bare_plant_seconds(robot, step, duration))
        sq_wall, sq_cpu = min(s[0] for s in square), min(s[1] for s in square)
        bp_wall, bp_cpu = min(b[0] for b in bare), min(b[1] for b in bare)
        rows.append({
            "simulated_seconds": duration,
            "square_wall_seconds": sq_wall, "square_cpu_seconds": sq_cpu,
            "bare_plant_wall_seconds": bp_wall, "bare_plant_cpu_seconds": bp_cpu,
            "square_real_time_factor": duration / sq_wall,
            "square_real_time_factor_cpu": duration / sq_cpu,
            "square_over_bare_plant": sq_wall / bp_wall,
            "square_over_bare_plant_cpu": sq_cpu / bp_cpu,
        })
    return {"rows": rows, "repeat": repeat, "square_motion_seconds": reference.duration,
            "plant_time_step": step}


def benchmark_optimization(workers, repeat=1):
    from cornerlab.models.robot_params import load_robot
    from cornerlab.optimization.multi_start import optimize_square
    from cornerlab.optimization.side_problem import OptimizeConfig, build_side_problem
    from cornerlab.optimization.side_solve import initial_guesses, solve_side

    config = OptimizeConfig()
    # One side from the default guess, its problem built too: the best of `repeat` (the
    # first in a process also pays the solver's loading).
    runs = []
    for _ in range(repeat):
        with Clock() as clock:
            problem = build_side_problem(load_robot(config.robot_model), config, 0)
            solved = solve_side(problem, initial_guesses(config, 1)[0])
        runs.append(clock)
    one = min(runs, key=lambda c: c.wall)
    with Clock() as multi:
        result = optimize_square(config, starts=8, workers=workers, progress=False)
    return {
        "one_side_wall_seconds": one.wall, "one_side_cpu_seconds": one.cpu,
        "one_side_ipopt_status": solved["status"],
        "one_side_cost_evaluations": solved["cost_evaluations"],
        "multi_start_wall_seconds": multi.wall,
        "multi_start_starts": result["starts"], "multi_start_sides": len(result["sides"]),
        "multi_start_engine": result["engine"], "multi_start_workers": result["workers"],
        "multi_start_solve_seconds_sum": float(sum(result["solve_seconds"])),
    }


def benchmark_diagnosis(repeat, lengths=RUN_LENGTHS):
    """Wall and CPU time of a full-catalog diagnosis of one lab-twin run against its length,
    without and with the refinement by replay: the best of `repeat` (as the square's; one
    diagnosis varies by ~30 % from run to run on this shared machine)."""
    import tempfile

    import numpy as np

    from cornerlab.diagnosis.diagnose import diagnose
    from cornerlab.diagnosis.experiments import ExperimentConfig
    from cornerlab.diagnosis.lab_twin import draw_effect, make_lab_data

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for duration in lengths:
            hidden = [draw_effect("friction", np.random.default_rng(1), joint=2)]
            run = make_lab_data("sine", hidden, Path(tmp) / f"d{duration}", seed=1,
                                experiment_config=ExperimentConfig(duration=duration))
            plain, refined = [], []
            for k in range(repeat):
                with Clock() as clock:
                    diagnose([run], Path(tmp) / f"diag{duration}_{k}", progress=False,
                             plots=False)
                plain.append(clock)
                # The same with the named causes refined by replay (diagnosis/refinement.py).
                with Clock() as clock:
                    report = diagnose([run], Path(tmp) / f"refined{duration}_{k}",
                                      progress=False, plots=False, refine=True)
                refined.append(clock)
            rows.append({"run_seconds": duration + 0.6,
                         "diagnosis_wall_seconds": min(c.wall for c in plain),
                         "diagnosis_cpu_seconds": min(c.cpu for c in plain),
                         "refined_diagnosis_wall_seconds": min(c.wall for c in refined),
                         "refined_diagnosis_cpu_seconds": min(c.cpu for c in refined),
                         "refinement_replays": (report.get("refinement") or {}).get("replays")})
    return rows


def machine() -> dict:
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return {"cores": os.cpu_count(), "load_average_1_5_15_min": list(load)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2,
                        help="local Dask workers of the multi-start (default 2)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results.json"))
    parser.add_argument("--only", choices=["square", "optimization", "diagnosis"],
                        help="one benchmark, printed only (the files hold full runs)")
    args = parser.parse_args()
    if args.repeat < 1 or args.workers < 1:
        parser.error("--repeat and --workers must be >= 1")
    from cornerlab.figures.results_file import code_version

    code_version()  # the code as the run starts (cached): a commit made meanwhile is not it
    results = {"machine_at_start": machine()}
    sections = (("square", lambda: benchmark_square(args.repeat)),
                ("optimization", lambda: benchmark_optimization(args.workers, args.repeat)),
                ("diagnosis", lambda: benchmark_diagnosis(args.repeat)))
    for name, run in sections:
        if args.only not in (None, name):
            continue
        try:
            results[name] = run()
        except Exception as error:  # noqa: BLE001 - a failed benchmark is reported, not fatal
            import traceback

            traceback.print_exc()
            results[name] = {"error": f"{type(error).__name__}: {error}"}
        print(json.dumps({name: results[name]}, indent=2), flush=True)
    results["machine_at_end"] = machine()
    if args.only is None:
        from cornerlab.figures.results_file import write_results
        from cornerlab.runs.atomic import write_text_atomic

        write_text_atomic(args.out, json.dumps(results, indent=2) + "\n")
        print(write_results("benchmarks", results))


if __name__ == "__main__":
    main()

"""Speed of the simulations, measured in one run (README reports the ratios).

* square real-time factor: simulated seconds per wall second of the full ABB square
  diagram (plant, axis computer, reference, camera, loggers);
* overhead ratio: the full diagram's wall time over stepping the bare plant (same
  discrete time step, same simulated time, constant actuation).

Usage: python benchmarks/run_benchmarks.py [--repeat 3] [--out benchmarks/results.json]
"""

import argparse
import json
import time
from pathlib import Path


def _bare_plant_seconds(params, time_step, duration):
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
    t0 = time.perf_counter()
    simulator.AdvanceTo(duration)
    return time.perf_counter() - t0


def benchmark_square(repeat):
    from cornerlab.diagrams.simulate import simulate_station
    from cornerlab.diagrams.square import (
        SquareStudyConfig,
        build_square_station,
        load_models,
        plan_abb_reference,
    )
    from cornerlab.diagrams.station import initial_robot_state

    config = SquareStudyConfig()
    robot, belief = load_models(config)
    reference = plan_abb_reference(belief, config)
    full, bare = [], []
    for _ in range(repeat):
        station = build_square_station(robot, reference, config)
        result = simulate_station(
            station, lambda st, c: initial_robot_state(st, c, reference.q[0],
                                                       reference.tau_ff[0]),
            reference.duration, progress=False)
        full.append(result.wall_seconds)
        bare.append(_bare_plant_seconds(robot, config.station.plant_time_step,
                                        reference.duration))
    best_full, best_bare = min(full), min(bare)
    return {
        "simulated_seconds": reference.duration,
        "square_wall_seconds": best_full,
        "bare_plant_wall_seconds": best_bare,
        "square_real_time_factor": reference.duration / best_full,
        "square_over_bare_plant": best_full / best_bare,
        "repeat": repeat,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results.json"))
    args = parser.parse_args()
    results = {"square": benchmark_square(args.repeat)}
    from cornerlab.runs.atomic import write_text_atomic

    write_text_atomic(args.out, json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()

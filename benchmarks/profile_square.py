"""Where the ABB square's time goes: each system's Python callbacks, per step.

Every Python callback a LeafSystem declares (output-port calcs, discrete updates, periodic
publishes such as the safety monitor's) and a Simulator monitor, if any, is wrapped in an
exclusive timer (time spent in nested callbacks, e.g.
an input port's Eval that computes an upstream Python output, is charged to the upstream
system). What is left of the wall time is Drake's compiled code: the MultibodyPlant's
steps, the Simulator's event dispatch and the loggers. The bare plant stepping the same
simulated time (benchmarks/run_benchmarks.py) is measured beside it, in the same run,
and so is the framework's floor under the square (`_floor_seconds`): the bare plant, then
the robot's compiled friction law, then the three Python events the square has at each
sample doing no work, then its loggers. The square's compiled reference player, state
split and adders are not in the floor: the square's cost above the floor is its systems'
Python work and those.
Times are this process's CPU seconds (time.process_time): the machine is shared, and CPU
time is what an idle machine would show as wall time; the wall times are recorded too.

Usage: python benchmarks/profile_square.py [--name profile_square] [--no-write]
Writes docs/results/NAME.json (figures/results_file.write_results); the profile taken
before the speed work is kept as profile_square_before, the one after its first pass
(the safety monitor a Simulator monitor at every plant step) as profile_square_pass1.
"""

import argparse
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


class ExclusiveTimers:
    """Exclusive wall time per label: a callback's own time, nested callbacks excluded."""

    def __init__(self):
        self.seconds = defaultdict(float)
        self.calls = defaultdict(int)
        self._stack = []  # [label, start, time in children]

    def wrap(self, label, fn):
        clock = time.process_time

        def timed(*args, **kwargs):
            frame = [label, clock(), 0.0]
            self._stack.append(frame)
            try:
                return fn(*args, **kwargs)
            finally:
                self._stack.pop()
                elapsed = clock() - frame[1]
                self.seconds[label] += elapsed - frame[2]
                self.calls[label] += 1
                if self._stack:
                    self._stack[-1][2] += elapsed

        return timed


def instrument(timers):
    """Patch LeafSystem's Declare* methods and Simulator.set_monitor to time callbacks.
    Returns a function that undoes the patches."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import LeafSystem

    originals = {}

    def patch(owner, name, callback_position, kind):
        original = getattr(owner, name)
        originals[(owner, name)] = original

        def declare(self, *args, **kwargs):
            args = list(args)
            label = f"{type(self).__name__} ({kind})"
            if len(args) > callback_position and callable(args[callback_position]):
                args[callback_position] = timers.wrap(label, args[callback_position])
            for key in ("calc", "update"):
                if callable(kwargs.get(key)):
                    kwargs[key] = timers.wrap(label, kwargs[key])
            return original(self, *args, **kwargs)

        setattr(owner, name, declare)

    patch(LeafSystem, "DeclareVectorOutputPort", 2, "output")
    patch(LeafSystem, "DeclarePeriodicDiscreteUpdateEvent", 2, "update")
    patch(LeafSystem, "DeclarePeriodicPublishEvent", 2, "publish")
    original_monitor = Simulator.set_monitor
    originals[(Simulator, "set_monitor")] = original_monitor
    Simulator.set_monitor = lambda self, fn: original_monitor(
        self, timers.wrap("safety monitor (Simulator monitor)", fn))

    def undo():
        for (owner, name), original in originals.items():
            setattr(owner, name, original)

    return undo


def _simulate_square(config):
    """(robot, reference, result, cpu seconds of the simulation)."""
    from cornerlab.diagrams.experiment import build_experiment, load_models, player
    from cornerlab.diagrams.simulate import simulate
    from cornerlab.diagrams.square import plan_abb_reference

    robot, belief = load_models(config)
    reference = plan_abb_reference(belief, config)
    experiment = build_experiment(robot, player(reference.period, reference.q, reference.qd,
                                                reference.tau_ff),
                                  config.station, name="square_abb")
    cpu0 = time.process_time()
    result = simulate(experiment, reference.duration, reference.q[0], reference.tau_ff[0],
                      safety=config.safety, progress=False)
    return robot, reference, result, time.process_time() - cpu0


def _idle_sample_system(state_size, groups, kind, period):
    """A Python LeafSystem at the sample rate that does no work: each event reads the
    robot state once (the least I/O a controller, a camera or a monitor has). `groups`:
    the initial values of its state groups, each a state output port (the square's
    outputs are state output ports too). kind: "update" (a periodic discrete update
    that keeps its state) or "publish" (a periodic publish returning Succeeded)."""
    from pydrake.systems.framework import EventStatus, LeafSystem

    class IdleSampleSystem(LeafSystem):
        def __init__(self):
            super().__init__()
            self.robot_state = self.DeclareVectorInputPort("robot_state", state_size)
            for i, initial in enumerate(groups):
                self.DeclareStateOutputPort(f"state_{i}", self.DeclareDiscreteState(initial))
            if kind == "update":
                self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
            else:
                self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

        def _update(self, context, discrete_state):
            self.robot_state.Eval(context)
            discrete_state.get_mutable_value(0)

        def _publish(self, context):
            self.robot_state.Eval(context)
            return EventStatus.Succeeded()

    return IdleSampleSystem()


def _floor_seconds(params, station, duration, level):
    """CPU seconds of the framework's floor under the square at `level` (FLOOR_LEVELS):
    the bare plant; + the robot's compiled friction law; + the square's three Python
    events at the sample rate doing no work (the axis computer's update, holding the
    torque and the log on state output ports; the camera's update; the safety monitor's
    publish); + the square's loggers at their periods. What the square costs above the
    last level is its systems' Python work; the last level over the bare plant is the
    least ratio a design with these Python systems can reach."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    from cornerlab.diagrams.station import resolved_configs
    from cornerlab.kinematics.dynamics import RobotDynamics
    from cornerlab.models.robot_plant import add_robot
    from cornerlab.systems.axis_computer import LOG_FIELDS
    from cornerlab.systems.robot_friction import friction_effect

    rank = FLOOR_LEVELS.index(level)
    axis_config, camera_config = resolved_configs(params, station)
    q0 = [0.0, 1.0592, 0.7031, 0.0, -1.9, 0.0]
    hold = RobotDynamics.from_params(params).gravity(q0)  # keeps the arm near q0
    T = axis_config.period
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(station.plant_time_step))
    robot = add_robot(plant, params)
    plant.Finalize()
    n, x = plant.num_positions(), plant.num_multibody_states()
    if rank >= 1:
        builder.Connect(friction_effect(builder, plant, robot),
                        plant.get_applied_generalized_force_input_port())
    if rank < 2:
        source = builder.AddSystem(ConstantVectorSource(hold))
        builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    else:
        axis = _idle_sample_system(x, [hold, np.zeros(len(LOG_FIELDS) * n)], "update", T)
        camera = _idle_sample_system(x, [np.zeros(4)], "update", camera_config.sample_period)
        monitor = _idle_sample_system(x, [], "publish", T)
        for system in (axis, camera, monitor):
            builder.AddSystem(system)
            builder.Connect(plant.get_state_output_port(), system.robot_state)
        builder.Connect(axis.get_output_port(0), plant.get_actuation_input_port())
        if rank >= 3:
            LogVectorOutput(axis.get_output_port(1), builder, T)
            LogVectorOutput(camera.get_output_port(0), builder, camera_config.sample_period)
            if station.log_plant_state:
                LogVectorOutput(plant.get_state_output_port(), builder, T)
    simulator = Simulator(builder.Build())
    plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), q0)
    simulator.Initialize()
    cpu0 = time.process_time()
    simulator.AdvanceTo(duration)
    return time.process_time() - cpu0


FLOOR_LEVELS = ("bare plant", "+ the robot's friction law (compiled)",
                "+ the square's Python events at the sample rate, doing no work",
                "+ the square's loggers")


def profile_square(repeats=3):
    """The instrumented square once; the uninstrumented square and the bare plant
    `repeats` times each, interleaved, their minima compared (the machine is shared:
    the least disturbed run of each is the closest to an idle machine)."""
    from run_benchmarks import _bare_plant_seconds

    from cornerlab.diagrams.square import SquareStudyConfig

    config = SquareStudyConfig()
    plain_cpus, plain_walls, bare_cpus, bare_walls = [], [], [], []
    floor_cpus = defaultdict(list)
    for _ in range(repeats):
        robot, reference, plain, cpu = _simulate_square(config)  # uninstrumented
        plain_cpus.append(cpu)
        plain_walls.append(plain.wall_seconds)
        wall, cpu = _bare_plant_seconds(robot, config.station.plant_time_step,
                                        reference.duration)
        bare_cpus.append(cpu)
        bare_walls.append(wall)
        for level in FLOOR_LEVELS[1:]:
            floor_cpus[level].append(_floor_seconds(robot, config.station, reference.duration,
                                                    level))
    plain_cpu, bare_cpu, bare_wall = min(plain_cpus), min(bare_cpus), min(bare_walls)
    floor_cpus[FLOOR_LEVELS[0]] = bare_cpus
    floor = [{"level": level, "cpu_seconds": min(floor_cpus[level]),
              "over_bare_plant": min(floor_cpus[level]) / bare_cpu,
              "cpu_seconds_runs": floor_cpus[level]} for level in FLOOR_LEVELS]
    timers = ExclusiveTimers()
    undo = instrument(timers)
    try:
        _, _, timed, timed_cpu = _simulate_square(config)
    finally:
        undo()
    duration = reference.duration
    plant_steps = duration / config.station.plant_time_step
    total = timed_cpu
    rows = []
    for label in sorted(timers.seconds, key=timers.seconds.get, reverse=True):
        seconds = timers.seconds[label]
        rows.append({"callback": label, "calls": timers.calls[label],
                     "seconds": seconds, "us_per_call": 1e6 * seconds / timers.calls[label],
                     "us_per_plant_step": 1e6 * seconds / plant_steps,
                     "share": seconds / total})
    python = sum(timers.seconds.values())
    rows.append({"callback": "Drake compiled (plant steps, events, loggers, "
                             "Python-call overhead)", "calls": None,
                 "seconds": total - python, "us_per_call": None,
                 "us_per_plant_step": 1e6 * (total - python) / plant_steps,
                 "share": (total - python) / total})
    return {
        "clock": "process CPU seconds (time.process_time)",
        "simulated_seconds": duration,
        "plant_steps": round(plant_steps),
        "square_cpu_seconds_uninstrumented": plain_cpu,
        "square_cpu_seconds_instrumented": timed_cpu,
        "square_wall_seconds_uninstrumented": min(plain_walls),
        "bare_plant_cpu_seconds": bare_cpu,
        "bare_plant_wall_seconds": bare_wall,
        "square_over_bare_plant_cpu": plain_cpu / bare_cpu,
        "square_over_bare_plant_wall": min(plain_walls) / bare_wall,
        "repeats": repeats,  # the figures above are the minima of these runs
        "square_cpu_seconds_runs": plain_cpus,
        "bare_plant_cpu_seconds_runs": bare_cpus,
        "python_share": python / total,
        "load_average_1_5_15_min": list(os.getloadavg()),
        "rows": rows,
        # The framework's floor under the square (`_floor_seconds`), each level's best
        # of `repeats`, interleaved with the square's runs.
        "floor": floor,
        "square_over_floor_cpu": plain_cpu / floor[-1]["cpu_seconds"],
    }


def format_table(results) -> str:
    lines = ["| callback | calls | CPU s | us/call | us/plant step | share |",
             "|---|---:|---:|---:|---:|---:|"]
    for r in results["rows"]:
        calls = "" if r["calls"] is None else str(r["calls"])
        per_call = "" if r["us_per_call"] is None else f"{r['us_per_call']:.1f}"
        lines.append(f"| {r['callback']} | {calls} | {r['seconds']:.3f} | {per_call} | "
                     f"{r['us_per_plant_step']:.1f} | {100 * r['share']:.0f} % |")
    lines += ["", "| floor under the square | CPU s | / bare plant |", "|---|---:|---:|"]
    lines += [f"| {f['level']} | {f['cpu_seconds']:.3f} | {f['over_bare_plant']:.2f} |"
              for f in results["floor"]]
    lines.append(f"\nsquare {results['square_cpu_seconds_uninstrumented']:.3f} CPU s for "
                 f"{results['simulated_seconds']:.2f} s simulated; bare plant "
                 f"{results['bare_plant_cpu_seconds']:.3f} CPU s "
                 f"(ratio {results['square_over_bare_plant_cpu']:.2f})")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-write", action="store_true",
                        help="print the table only, write no results file")
    parser.add_argument("--name", default="profile_square", help="results file name")
    parser.add_argument("--repeats", type=int, default=3,
                        help="runs of the square and of the bare plant (minima compared)")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    results = profile_square(args.repeats)
    print(format_table(results))
    if not args.no_write:
        from cornerlab.figures.results_file import write_results

        print(write_results(args.name, results))


if __name__ == "__main__":
    main()

"""Build the ABB square diagram, simulate it, plot the joint tracking error.

    python examples/square_abb.py [OUT_DIR]
"""

import sys
from pathlib import Path

import numpy as np

from cornerlab.diagrams.simulate import simulate_station
from cornerlab.diagrams.square import SquareStudyConfig, load_models, plan_abb_reference
from cornerlab.diagrams.station import build_station, initial_robot_state, player_factory
from cornerlab.plots.figures import new_figure, save_figure


def main(out_dir: Path) -> Path:
    config = SquareStudyConfig()
    robot, belief = load_models(config)  # the robot and the controllers' belief
    reference = plan_abb_reference(belief, config)  # MoveL references + feedforward
    station = build_station(  # the Drake diagram: plant, axis computer, camera, loggers
        robot, player_factory(reference.period, reference.q, reference.qd, reference.tau_ff),
        config.station, name="square_abb")
    result = simulate_station(
        station,
        lambda st, context: initial_robot_state(st, context, reference.q[0], reference.tau_ff[0]),
        reference.duration,
    )
    t = result.axis["t"]
    fig, ax = new_figure(figsize=(8, 3.5))
    for i in range(1, 4):
        error = result.axis[f"q_ref_{i}"][:-3] - result.axis[f"q_{i}"][3:]  # 3-sample lag
        ax.plot(t[3:], error * 1e6, label=f"joint {i}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("q_ref(k-3) - q(k) [urad]")
    ax.legend()
    path = save_figure(fig, out_dir / "square_joint_errors.png")
    print(f"max |error| {np.max(np.abs(error)) * 1e6:.1f} urad; figure {path}")
    return path


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples"))

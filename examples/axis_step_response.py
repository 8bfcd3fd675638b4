"""The axis computer alone on a rigid inertia: a step in q_ref, plotted.

    python examples/axis_step_response.py [OUT_DIR]
"""

import sys
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LinearSystem, LogVectorOutput

from cornerlab.plots.figures import new_figure, save_figure
from cornerlab.systems.axis_computer import AxisComputerConfig, make_axis_computer
from cornerlab.systems.reference_player import make_reference_player


def main(out_dir: Path) -> Path:
    inertia, gear, steps = 8.0, 120.0, 300  # one joint: 8 kg m^2 behind a 120:1 gear
    config = AxisComputerConfig(kp=[20.0], kv=[1.8], ki=[18.0], hidden_ki=[1.8])
    q_ref = np.r_[np.zeros(10), np.full(steps - 10, 1e-3)][:, None]  # 1 mrad step
    zero = np.zeros_like(q_ref)
    builder = DiagramBuilder()
    axis = builder.AddSystem(make_axis_computer(config, [gear], [300.0]))
    player = builder.AddSystem(make_reference_player(config.period, q_ref, zero, zero))
    joint = builder.AddSystem(LinearSystem([[0, 1], [0, 0]], [[0], [1 / inertia]], [[1, 0]],
                                           [[0]]))
    for port in ("q_ref", "qd_ref", "tau_ff"):
        builder.Connect(player.GetOutputPort(port), axis.GetInputPort(port))
    builder.Connect(axis.torque, joint.get_input_port())
    builder.Connect(joint.get_output_port(), axis.motor_position)
    logger = LogVectorOutput(axis.encoder_position, builder, config.period)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(steps * config.period)
    log = logger.FindLog(simulator.get_context())
    fig, ax = new_figure(figsize=(7, 3.5))
    ax.step(np.arange(steps) * config.period, q_ref[:, 0] * 1e3, where="post", label="q_ref")
    ax.plot(log.sample_times(), log.data()[0] * 1e3, ".-", ms=3, label="encoder")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("q [mrad]")
    ax.legend()
    path = save_figure(fig, out_dir / "axis_step_response.png")
    print(f"final position {log.data()[0, -1] * 1e3:.4f} mrad; figure {path}")
    return path


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples"))

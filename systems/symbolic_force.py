"""A robot-state-to-generalized-force law as a compiled Drake system.

The robot's friction and its static (balancer) torques are laws of the robot state that
feed the plant's applied generalized force at every plant step. Written as symbolic
expressions in a `SymbolicVectorSystem`, they run in Drake's compiled code with no Python
per step. `build_force_law` makes the Diagram subclass that holds one such law, with the
two ports every force law has: `robot_state` in, `generalized_force` out.
"""


def build_force_law(diagram, law_name: str, x, force, state=(), update=(),
                    time_period=0.0) -> None:
    """Build `diagram` (a Diagram subclass, not yet built) around force(x), or around
    force(x, s) with a discrete state s+ = update(x, s) every time_period s."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import SymbolicVectorSystem

    builder = DiagramBuilder()
    if len(state):
        system = SymbolicVectorSystem(state=list(state), input=x, dynamics=list(update),
                                      output=force, time_period=time_period)
    else:
        system = SymbolicVectorSystem(state=[], input=x, output=force)
    law = builder.AddNamedSystem(law_name, system)
    builder.ExportInput(law.get_input_port(), "robot_state")
    builder.ExportOutput(law.get_output_port(), "generalized_force")
    builder.BuildInto(diagram)
    diagram.robot_state = diagram.get_input_port(0)
    diagram.generalized_force = diagram.get_output_port(0)

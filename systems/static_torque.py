"""A configuration-dependent torque on joints, e.g. a spring balancer (catalog: static_torque).

Per StaticTorqueParams entry on joint j (models/effects.py), joint side:

    tau_j(q) = sin_amplitude sin(q_j) + cos_amplitude cos(q_j) + offset

a torque ON the joint, added to the plant's applied generalized force (positive drives
q_j positive). Several entries on one joint add up. tau is linear in the three
amplitudes, so a diagnosis fits them by least squares on [sin q_j, cos q_j, 1].
"""

import numpy as np


def _check(static_torques, n):
    for i, s in enumerate(static_torques, start=1):
        if not (isinstance(s.joint, int | np.integer) and 1 <= s.joint <= n):
            raise ValueError(f"static torque entry {i}: joint {s.joint!r} is not a joint "
                             f"number 1..{n}")
        for field in ("sin_amplitude", "cos_amplitude", "offset"):
            if not np.isfinite(getattr(s, field)):
                raise ValueError(f"static torque entry {i} (joint {s.joint}): {field} is "
                                 f"{getattr(s, field)}")


def static_torque(static_torques, q, n) -> np.ndarray:
    """tau (n,), N m, of the entries at joint positions q (n,) rad."""
    static_torques = list(static_torques)
    _check(static_torques, n)
    q = np.asarray(q, float)
    if q.shape != (n,):
        raise ValueError(f"static_torque: q has shape {q.shape}, expected ({n},)")
    tau = np.zeros(n)
    for s in static_torques:
        qj = q[s.joint - 1]
        tau[s.joint - 1] += s.sin_amplitude * np.sin(qj) + s.cos_amplitude * np.cos(qj) + s.offset
    return tau


def make_static_torque(n, static_torques):
    """The LeafSystem "static_torque": input robot_state (2n, [q; v]), output
    generalized_force (n) = static_torque(static_torques, q, n) (direct feedthrough)."""
    from pydrake.systems.framework import BasicVector, LeafSystem

    entries = list(static_torques)
    _check(entries, n)

    class StaticTorque(LeafSystem):
        def __init__(self):
            super().__init__()
            self.static_torques = entries
            self.robot_state = self.DeclareVectorInputPort("robot_state", 2 * n)
            self.generalized_force = self.DeclareVectorOutputPort(
                "generalized_force", n, self._calc, {self.robot_state.ticket()})

        def _calc(self, context, output: BasicVector):
            output.SetFromVector(static_torque(entries, self.robot_state.Eval(context)[:n], n))

    StaticTorque.__qualname__ = "StaticTorque"
    system = StaticTorque()
    system.set_name("static_torque")
    return system


def static_torque_effect(static_torques):
    """A station robot_effect (diagrams/station.py): (builder, plant, robot_model) -> the
    generalized-force port of a static_torque system reading the plant state."""

    def effect(builder, plant, robot_model):
        system = builder.AddSystem(make_static_torque(robot_model.nq, static_torques))
        builder.Connect(plant.get_state_output_port(), system.robot_state)
        return system.generalized_force

    return effect

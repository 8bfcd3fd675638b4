"""Plays a sampled table of joint references to the axis computer, one row per sample.

This is what the main computer (or ExtCtrl's Simulink model) does: every T it sends
the next q_ref, qd_ref and tau_ff. The row index lives in discrete state, so a
simulation can be reset or replayed exactly; after the last row the last one holds
(the robot stays at the end of the motion).

Timing: the axis computer's update at t_k must see row k. Both update at t_k and
read pre-update values, so the player holds row k *before* its update at t_k and
advances to k+1 in it.
"""

import numpy as np


def make_reference_player(period, q_ref, qd_ref, tau_ff, name="reference", gains=None):
    """gains: optional {"kp": (N, n), "kv": ..., "ki": ...} tables played on ports of the
    same names (gains scheduled while running, e.g. a replayed orbital-controller run)."""
    from pydrake.systems.framework import BasicVector, LeafSystem

    q_ref, qd_ref, tau_ff = (np.atleast_2d(np.asarray(a, float)) for a in (q_ref, qd_ref, tau_ff))
    if not q_ref.shape == qd_ref.shape == tau_ff.shape:
        raise ValueError(f"reference tables differ in shape: q_ref {q_ref.shape}, "
                         f"qd_ref {qd_ref.shape}, tau_ff {tau_ff.shape}")
    rows, n = q_ref.shape
    gains = {k: np.atleast_2d(np.asarray(v, float)) for k, v in (gains or {}).items()}
    for key, table in gains.items():
        if key not in ("kp", "kv", "ki") or table.shape != q_ref.shape:
            raise ValueError(f"reference player: gain table {key!r} has shape {table.shape}, "
                             f"expected one of kp/kv/ki with shape {q_ref.shape}")

    class ReferencePlayer(LeafSystem):
        def __init__(self):
            super().__init__()
            self.set_name(name)
            self.num_rows = rows
            self._gain_names = list(gains)
            self._table = np.hstack([q_ref, qd_ref, tau_ff, *gains.values()])
            self._index = self.DeclareDiscreteState(1)
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._advance)
            deps = {self.discrete_state_ticket(self._index)}
            self.q_ref = self.DeclareVectorOutputPort("q_ref", n, self._out(0), deps)
            self.qd_ref = self.DeclareVectorOutputPort("qd_ref", n, self._out(1), deps)
            self.tau_ff = self.DeclareVectorOutputPort("tau_ff", n, self._out(2), deps)
            for block, key in enumerate(self._gain_names, start=3):
                self.DeclareVectorOutputPort(key, n, self._out(block), deps)

        def _row(self, context):
            k = int(context.get_discrete_state(self._index).get_value()[0])
            return self._table[min(k, rows - 1)]

        def _out(self, block):
            def calc(context, output: BasicVector):
                output.SetFromVector(self._row(context)[block * n:(block + 1) * n])

            return calc

        def _advance(self, context, discrete_state):
            k = context.get_discrete_state(self._index).get_value()[0]
            discrete_state.get_mutable_vector(self._index).SetAtIndex(0, k + 1)

    ReferencePlayer.__qualname__ = "ReferencePlayer"  # reads well in rendered diagrams
    return ReferencePlayer()

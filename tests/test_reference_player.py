"""The reference player: row k at t_k, the last row held, scheduled gains played alongside."""

import numpy as np
import pytest

from cornerlab.systems.reference_player import make_reference_player


def test_rows_and_gains_are_played_in_order():
    from pydrake.systems.analysis import Simulator

    rows, n, T = 5, 2, 0.01
    table = np.arange(rows * n, dtype=float).reshape(rows, n)
    gains = {"kp": 100 + table, "kv": 200 + table}
    player = make_reference_player(T, table, -table, 2 * table, gains=gains)
    sim = Simulator(player)
    context = sim.get_mutable_context()
    seen = []
    for k in range(rows + 2):
        sim.AdvanceTo(k * T)
        # AdvanceTo(t_k) stops before the update due at t_k (Drake handles it at the start
        # of the next step): the player holds row k, what a discrete update at t_k reads.
        # Only at t = 0 has Initialize() already run the first update (row 1 is out).
        seen.append(player.GetOutputPort("kp").Eval(context).copy())
    expected = [100 + table[min(max(k, 1), rows - 1)] for k in range(rows + 2)]
    np.testing.assert_array_equal(np.array(seen), np.array(expected))
    np.testing.assert_array_equal(player.GetOutputPort("kv").Eval(context), 200 + table[-1])
    np.testing.assert_array_equal(player.GetOutputPort("tau_ff").Eval(context), 2 * table[-1])


def test_bad_tables_are_refused():
    q = np.zeros((4, 2))
    with pytest.raises(ValueError, match="differ in shape"):
        make_reference_player(0.01, q, np.zeros((3, 2)), q)
    with pytest.raises(ValueError, match="gain table 'kq'"):
        make_reference_player(0.01, q, q, q, gains={"kq": q})

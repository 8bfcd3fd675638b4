"""The link channel: where link-side encoders exist (KUKA KR300 axes 1-3), the link minus
the motor position. The motor encoder reads the link plus the gear's deflection
x = tau_t / k + (b / 2) sign(tau_t) plus its zero error, so q_link - q = zero_offset - x,
linear in [zero_offset, compliance, backlash] (catalog: joint_offset, backlash,
joint_elasticity)."""

import numpy as np

from cornerlab.diagnosis.channels.dynamics import gear_torque
from cornerlab.diagnosis.channels.whitening import candidates, make_channel, stacked_rows


def link_joints_of(signals):
    """0-based joints whose link encoders are finite in every run with q_link columns."""
    runs = [s for s in signals if s.q_link is not None]
    if not runs:
        return []
    n = runs[0].q_link.shape[1]
    return [j for j in range(n) if all(np.all(np.isfinite(s.q_link[:, j])) for s in runs)]


def link_residual(signals, belief, computation_delay, joints):
    """(q_link - q) measured minus the belief's, on `joints`, (N_total, len(joints)) rad.

    The belief's link-minus-motor: the motor encoder's zero error (zero_offset: the link
    sits at q + zero_offset) less the deflection of its gears, if it has any."""
    from cornerlab.systems.drivetrain import gear_stiffness, preload_deflection

    gears = {tr.joint - 1: tr for tr in belief.effects.transmissions}
    out = []
    for sig in signals:
        if sig.q_link is None:
            continue
        tau_t = gear_torque(sig, belief, computation_delay)
        cols = []
        for j in joints:
            predicted = np.full(len(sig.t), belief.joints[j].zero_offset)
            if j in gears:
                tr = gears[j]
                k = gear_stiffness(tr)
                predicted = predicted - preload_deflection(tau_t[:, j], k, tr.backlash)
            cols.append(sig.q_link[:, j] - sig.q[:, j] - predicted)
        out.append(np.column_stack(cols))
    return np.vstack(out)


def build_link_channel(signals, belief, axis_config):
    """Link minus motor encoder where link encoders exist (q_link columns) and the
    catalog's link-channel candidates of those joints (None without link data)."""
    from cornerlab.diagnosis.catalog import LinkContext

    joints = link_joints_of(signals)
    if not joints:
        return None
    d = axis_config.computation_delay_samples
    link_signals = [s for s in signals if s.q_link is not None]
    r = link_residual(link_signals, belief, d, joints)
    chan, scales = make_channel("link", r, stacked_rows(link_signals, "fit"),
                                stacked_rows(link_signals, "select"), "rad")
    ctx = LinkContext(belief=belief, joints=joints,
                      gear_torque=np.vstack([gear_torque(s, belief, d) for s in link_signals]))
    return chan, candidates("link", ctx, scales)

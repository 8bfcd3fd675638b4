"""The dynamics channel: the logged torque, applied d samples later and held, must
balance the belief's inverse dynamics on the measured motion plus its friction, less
its static torques (catalog: friction, payload, static_torque)."""

import numpy as np

from cornerlab.diagnosis.channels.whitening import candidates, make_channel, stacked_rows


def applied_torque(sig, computation_delay):
    """The torque acting on the robot during [t_k, t_k+1): the command of sample k-d."""
    idx = np.clip(np.arange(len(sig.t)) - computation_delay, 0, len(sig.t) - 1)
    return sig.tau[idx]


def interval_mean(x):
    """Mean over [t_k, t_k+1) of a sampled signal (trapezoid)."""
    return 0.5 * (x + np.concatenate([x[1:], x[-1:]], axis=0))


def rigid_body_torques(dynamics, sig):
    """The belief's M qdd + C qd + G on the measured motion, per sample (N, n)."""
    return np.array([dynamics.inverse_dynamics(q, v, a)
                     for q, v, a in zip(sig.q, sig.qd, inertia_qdd(sig), strict=True)])


def inertia_qdd(sig):
    """The acceleration the inverse dynamics takes (signals.DYNAMICS_FILTER): the signals'
    qdd_dynamics, where they have it (else their qdd)."""
    qdd = getattr(sig, "qdd_dynamics", None)
    return sig.qdd if qdd is None else qdd


def dynamics_residual(signals, belief, computation_delay, dynamics=None, rigid=None):
    """Applied torque minus the belief's M qdd + C qd + G + friction - static torques.

    rigid: the per-signal rigid_body_torques when the caller already has them."""
    from cornerlab.kinematics.dynamics import RobotDynamics
    from cornerlab.models.robot_plant import make_robot_plant

    dynamics = dynamics or RobotDynamics(make_robot_plant(belief))
    rigid = rigid or [rigid_body_torques(dynamics, sig) for sig in signals]
    out = []
    for sig, model in zip(signals, rigid, strict=True):
        model = (model + belief_friction(belief, sig.qd, sig.period)
                 - belief_static_torque(belief, sig.q))
        out.append(applied_torque(sig, computation_delay) - interval_mean(model))
    return np.vstack(out)


def belief_friction(belief, v, period=None):
    """The belief's friction torque at the velocities v (N, n) of one run. With `period`
    (s) its joints with pre-sliding follow their history (the twin's recursion at the
    samples, v held over each); without it, or on stacked runs, the sliding map."""
    if not belief.friction:
        return np.zeros_like(v)
    from cornerlab.systems.robot_friction import FrictionArrays, presliding_friction_torque

    tau = FrictionArrays(belief.friction).torque(v)
    if period is not None:
        for j, f in enumerate(belief.friction):
            if f.presliding_displacement > 0:
                tau[:, j] = presliding_friction_torque(f, v[:, j], period)
    return tau


def belief_static_torque(belief, q):
    """The belief's static torques (systems/static_torque.py) at every sample of q (N, n)."""
    from cornerlab.systems.static_torque import static_torque

    if not belief.effects.static_torques:
        return np.zeros_like(q)
    return np.array([static_torque(belief.effects.static_torques, x, q.shape[1]) for x in q])


def gear_torque(sig, belief, computation_delay):
    """The torque the gears carry (N m, joint side): the applied motor torque less the
    motor's own inertia torque N^2 J_m qdd."""
    jm = np.array([j.gear_ratio ** 2 * j.rotor_inertia for j in belief.joints])
    return applied_torque(sig, computation_delay) - jm * sig.qdd


def link_side_belief(belief):
    """The belief's rigid plant behind its gears: no rotor inertia where a gear is."""
    if not belief.effects.transmissions:
        return belief
    from cornerlab.systems.drivetrain import link_side_params

    return link_side_params(belief, belief.effects.transmissions)


def link_side_signals(sig, belief, computation_delay):
    """The signals with q, qd, qdd of the links and tau of the gears, for joints the
    belief gives a transmission; unchanged otherwise."""
    if not belief.effects.transmissions:
        return sig
    import copy

    from cornerlab.diagnosis.signals import dynamics_acceleration, smooth_derivatives
    from cornerlab.systems.drivetrain import gear_stiffness, preload_deflection

    out = copy.copy(sig)
    q, tau = sig.q.copy(), sig.tau.copy()
    applied = applied_torque(sig, computation_delay)
    for tr in belief.effects.transmissions:
        j = tr.joint - 1
        jm = belief.joints[j].gear_ratio ** 2 * belief.joints[j].rotor_inertia
        tau_gear = applied[:, j] - jm * sig.qdd[:, j]
        k = gear_stiffness(tr)
        q[:, j] = sig.q[:, j] - preload_deflection(tau_gear, k, tr.backlash)
        # The dynamics residual shifts tau by the computation delay: undo it here.
        tau[:, j] = np.r_[tau_gear[computation_delay:], np.repeat(tau_gear[-1:],
                                                                    computation_delay)]
    out.q = q
    out.qd, out.qdd = smooth_derivatives(q, sig.period)
    out.qdd_dynamics = dynamics_acceleration(q, sig.period)
    out.tau = tau
    return out


def build_dynamics_channel(signals, belief, axis_config):
    """The inverse-dynamics residual and the catalog's dynamics-channel candidates.

    With transmissions in the belief (named by the camera channel), the links are where
    the gears' deflection puts them and the gears carry the motor torque less the
    motor's inertia torque: the residual is evaluated on that link motion.
    """
    from cornerlab.diagnosis.catalog import DynamicsContext
    from cornerlab.kinematics.dynamics import RobotDynamics
    from cornerlab.models.robot_plant import make_robot_plant

    d = axis_config.computation_delay_samples
    fit_rows, select_rows = stacked_rows(signals, "fit"), stacked_rows(signals, "select")
    signals = [link_side_signals(s, belief, d) for s in signals]
    rigid = link_side_belief(belief)
    dynamics = RobotDynamics(make_robot_plant(rigid))
    nominal_torques = [rigid_body_torques(dynamics, sig) for sig in signals]
    r = dynamics_residual(signals, rigid, d, dynamics, nominal_torques)
    chan, scales = make_channel("dynamics", r, fit_rows, select_rows, "N m")
    ctx = DynamicsContext(belief=rigid, friction_belief=belief,
                          q=np.vstack([s.q for s in signals]),
                          v=np.vstack([s.qd for s in signals]), signals=signals,
                          nominal_torques=nominal_torques)
    return chan, candidates("dynamics", ctx, scales)

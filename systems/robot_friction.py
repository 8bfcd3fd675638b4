"""The robot's joint friction: a generalized force on the plant (the truth, thesis sec 4.1).

MultibodyPlant has no joint dry friction (drake-style guide), so friction is its own
system reading the plant state and feeding the plant's applied generalized force: a
SymbolicVectorSystem of the law below (Drake evaluates it in C++ at every plant step;
the viscous part is not moved into the plant's joint damping, which the discrete plant
treats implicitly and would change the numbers).
Per joint, with the parameters of `models.robot_params.JointFriction` (levels are
magnitudes, s = pos for v > 0, neg for v < 0):

    f_s(v)  = [Fc_s + (Fs_s - Fc_s) exp(-(v / vs_s)^2)] tanh(v / v_eps) + b_s v
    w(v)    = (1 + tanh(v / v_eps)) / 2                       (weight of the + branch)
    tau_f(v) = w(v) f_pos(v) + (1 - w(v)) f_neg(v)

Coulomb, Stribeck bump and viscous friction, different in the two directions, C-infinity
and zero at v = 0 (no switching: the discrete plant steps stay well posed). tau_f is the
torque that resists the motion, i.e. the torque a drive must add to overcome friction
(the thesis' tau_fr of eq 4.2); the plant receives -tau_f(v).

Pre-sliding (JointFriction.presliding_displacement x_p > 0, none on the nominal robots):
below a few x_p of travel after a reversal a real gear is a stiff spring, not a sliding
contact (Dahl 1968; Armstrong-Helouvry et al. 1994). There the dry part of the torque
(tau_f less its viscous part b v, the lubricant's shear, which follows v at once) relaxes
towards the map's over the displacement x_p,

    dD/dq = (tau_dry(v) - D) / x_p,   i.e.  D' = |v| (tau_dry(v) - D) / x_p,
    F = D + b v,

a spring of stiffness ~ 2 Fc / x_p at a reversal that becomes the map once the joint
slides. D is a discrete state stepped exactly over each plant step h at the step's
velocity: D+ = tau_dry(v) + (D - tau_dry(v)) exp(-|v| h / x_p); the plant receives
-(D+ + b v) in that step (D+ is the value the state takes, so no step lags). x_p -> 0
gives the map.

The controllers never see these parameters: they compensate with an identified map
(systems/friction_compensator.py).
"""

import numpy as np
from pydrake.systems.framework import Diagram


class FrictionArrays:
    """The per-joint parameters of a list of JointFriction as arrays (vectorized evaluation)."""

    def __init__(self, params_friction):
        from cornerlab.models.robot_params import JointFriction

        entries = list(params_friction)
        for i, f in enumerate(entries, start=1):
            if not isinstance(f, JointFriction):
                raise ValueError(f"friction entry {i}: expected JointFriction, got "
                                 f"{type(f).__name__}")

        def col(name):
            return np.array([getattr(f, name) for f in entries], float)

        self.n = len(entries)
        self.fc_pos, self.fc_neg = col("coulomb_pos"), col("coulomb_neg")
        self.fs_pos, self.fs_neg = col("static_pos"), col("static_neg")
        self.vs_pos, self.vs_neg = col("stribeck_velocity_pos"), col("stribeck_velocity_neg")
        self.b_pos, self.b_neg = col("viscous_pos"), col("viscous_neg")
        self.v_eps = col("smoothing_velocity")
        if np.any(self.vs_pos <= 0) or np.any(self.vs_neg <= 0) or np.any(self.v_eps <= 0):
            bad = np.flatnonzero((self.vs_pos <= 0) | (self.vs_neg <= 0) | (self.v_eps <= 0))
            raise ValueError(f"friction of joint {bad[0] + 1}: Stribeck and smoothing "
                             "velocities must be > 0")

    def torque(self, v) -> np.ndarray:
        """tau_f(v) for v of shape (..., n), N m."""
        v = np.asarray(v, float)
        if v.shape[-1:] != (self.n,):
            raise ValueError(f"friction_torque: velocity has {v.shape[-1:] or 'no'} entries on "
                             f"its last axis, the friction has {self.n} joints")
        return _friction_law(self, slice(None), v, np.tanh, np.exp)

    def symbolic_torque(self, joint, v):
        """tau_f of joint `joint` (0-based) as a pydrake.symbolic Expression of v: the same
        arithmetic, operation for operation, as `torque` (so the same numbers)."""
        from pydrake.symbolic import exp, tanh

        return _friction_law(self, joint, v, tanh, exp)

    def viscous_torque(self, joint, v, tanh=np.tanh):
        """The viscous part of tau_f, (w b_pos + (1 - w) b_neg) v (the rest is dry)."""
        w = 0.5 * (1.0 + tanh(v / self.v_eps[joint]))
        return (w * self.b_pos[joint] + (1.0 - w) * self.b_neg[joint]) * v


def _friction_law(arrays, joint, v, tanh, exp):
    """The law of the module docstring for the joints `joint` (an index or a slice) at
    velocities v, with the given tanh and exp (numpy's or pydrake.symbolic's)."""
    a = arrays
    smooth_sign = tanh(v / a.v_eps[joint])
    f_pos = (a.fc_pos[joint] + (a.fs_pos[joint] - a.fc_pos[joint])
             * exp(-(v / a.vs_pos[joint]) ** 2)) * smooth_sign + a.b_pos[joint] * v
    f_neg = (a.fc_neg[joint] + (a.fs_neg[joint] - a.fc_neg[joint])
             * exp(-(v / a.vs_neg[joint]) ** 2)) * smooth_sign + a.b_neg[joint] * v
    w = 0.5 * (1.0 + smooth_sign)
    return w * f_pos + (1.0 - w) * f_neg


def friction_torque(params_friction, v) -> np.ndarray:
    """The friction torque tau_f(v) (N m) resisting joint velocities v (rad/s, shape (..., n)).

    params_friction: a list of JointFriction (RobotParams.friction) or a FrictionArrays.
    """
    arrays = params_friction if isinstance(params_friction, FrictionArrays) else FrictionArrays(
        params_friction)
    return arrays.torque(v)


def joint_friction_torque(joint_friction, v) -> np.ndarray:
    """tau_f of one joint (a JointFriction) at velocities v of any shape (the sliding map:
    pre-sliding needs the history, `presliding_friction_torque`)."""
    v = np.asarray(v, float)
    return friction_torque([joint_friction], v[..., None])[..., 0]


def presliding_friction_torque(joint_friction, v, period, initial=0.0) -> np.ndarray:
    """F of one joint along a velocity history v (rad/s, one value per plant step of
    `period` s): the module's recursion, from a dry part `initial`; F applied in step k
    holds D after step k. With presliding_displacement 0 it is the map."""
    v = np.asarray(v, float)
    arrays = FrictionArrays([joint_friction])
    tau = arrays.torque(v[..., None])[..., 0]
    x_p = joint_friction.presliding_displacement
    if x_p <= 0:
        return tau
    viscous = arrays.viscous_torque(0, v)
    dry = tau - viscous
    decay = np.exp(-np.abs(v) * period / x_p)
    out = np.empty_like(tau)
    state = float(initial)
    for k in range(len(v)):
        state = dry[k] + (state - dry[k]) * decay[k]
        out[k] = state + viscous[k]
    return out


class RobotFriction(Diagram):
    """-tau_f(v) on every joint, from the plant state (direct feedthrough), evaluated by
    Drake's compiled symbolic evaluator (a SymbolicVectorSystem of the law), not by Python:
    it runs at every plant step.

    Input robot_state [q; v] (num_states), output generalized_force (nv).
    velocity_indices[i] is the plant velocity index of joint i (nv = len(velocity_indices)
    is assumed to be the plant's num_velocities, one revolute joint per velocity).
    time_step: the discrete plant's step h, needed (> 0) when a joint has pre-sliding.
    """

    def __init__(self, params_friction, velocity_indices, num_states, time_step=0.0):
        from pydrake.symbolic import MakeVectorVariable, exp, tanh

        from cornerlab.systems.symbolic_force import build_force_law

        super().__init__()
        self.arrays = FrictionArrays(params_friction)
        index = np.asarray(velocity_indices, int)
        if len(index) != self.arrays.n:
            raise ValueError(f"robot friction: {self.arrays.n} friction entries for "
                             f"{len(index)} joints")
        nv = len(index)
        nq = num_states - nv
        if nq < 0 or len(set(index.tolist())) != nv or index.min() < 0 or index.max() >= nv:
            raise ValueError(f"robot friction: velocity indices {index.tolist()} are not a "
                             f"permutation of 0..{nv - 1} (state size {num_states})")
        x = MakeVectorVariable(num_states, "x")
        presliding = [float(f.presliding_displacement) for f in params_friction]
        sliding = [j for j, x_p in enumerate(presliding) if x_p > 0]
        if sliding and not time_step > 0:
            raise ValueError(f"robot friction: joint {sliding[0] + 1} has pre-sliding, which "
                             f"needs a discrete plant (time step > 0, got {time_step})")
        bristle = MakeVectorVariable(len(sliding), "D") if sliding else []
        force, update = [None] * nv, []
        for joint, i in enumerate(index):
            v = x[nq + i]
            tau = self.arrays.symbolic_torque(joint, v)
            if joint in sliding:
                x_p = presliding[joint]
                viscous = self.arrays.viscous_torque(joint, v, tanh)
                dry = tau - viscous
                state = bristle[sliding.index(joint)]
                # abs, not sqrt(v^2): Drake's symbolic simplification folds the latter to v.
                dry = dry + (state - dry) * exp(-abs(v) * (float(time_step) / x_p))
                update.append(dry)
                tau = dry + viscous
            force[i] = -tau
        build_force_law(self, "friction_law", x, force, state=bristle, update=update,
                        time_period=float(time_step) if sliding else 0.0)


def make_robot_friction(params_friction, velocity_indices, num_states, time_step=0.0):
    """The RobotFriction system (kept for callers of the factory)."""
    return RobotFriction(params_friction, velocity_indices, num_states, time_step)


def friction_effect(builder, plant, robot_model):
    """A station robot_effect (diagrams/station.py): adds the robot's friction, returns its
    generalized-force output port. Uses robot_model.params.friction (must be non-empty)."""
    params = robot_model.params
    if not params.friction:
        raise ValueError(f"robot {params.name!r} has no friction parameters")
    indices = [joint.velocity_start() for joint in robot_model.joints]
    system = builder.AddNamedSystem(
        "robot_friction",
        make_robot_friction(params.friction, indices, plant.num_multibody_states(),
                            plant.time_step()))
    builder.Connect(plant.get_state_output_port(), system.robot_state)
    return system.generalized_force

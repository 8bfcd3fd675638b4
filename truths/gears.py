r"""Gear truths between the link (the plant's joint) and the motor encoder.

The plant's joint is the link; what the motor encoder reports is the link plus the gear's
state (the station's `encoder_chain`, diagrams/station.py).

  LostMotion        motor = link + s,  s = clip(s + dq_link, -b/2, b/2)
                    lost motion on a rigid joint: the gap closes by the direction of
                    motion (a play operator), not by the sign of the gear torque as in
                    the catalog's dead zone;
  StiffeningGear    J_m v_m' = tau - tau_g,  x' = v_m - v_link,
                    tau_g = k1 x + k3 x^3 + d (v_m - v_link) drives the link
                    an elastic gear that stiffens with load (cubic) and has damping,
                    between the motor's own inertia (which the plant's joint then does
                    not carry) and the link: it sits in the encoder chain and in the
                    actuation chain. Without the motor's inertia the drive's velocity
                    loop would see x' = tau / d at once, a loop of gain Kv' / d with the
                    drive's dead time: on axis 2 (Kv' = 210 N m s/rad against d = 30-120)
                    it went unstable in 12 of 14 detection-sweep cases of seeds 13-15.
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from cornerlab.truths.torques import _joint_index


class LostMotion(LeafSystem):
    """Play of total width b (rad) between link and motor encoder on one joint.

    position (n, the link) in, position (n, what the motor encoder reads) out; discrete
    state [s, q_prev] stepped every `period` (the plant's step). Range b = 0.3-1.5 mrad:
    robot reducers are specified with 1-3 arcmin of lost motion (0.29-0.87 mrad), more
    when worn.
    """

    def __init__(self, n, joint, width, period, initial_gap=0.0):
        super().__init__()
        if not width > 0:
            raise ValueError(f"lost motion: width {width} rad must be > 0")
        self.n, self.j = int(n), _joint_index(joint, n, "lost motion")
        self.half = 0.5 * float(width)
        self.input = self.DeclareVectorInputPort("position", self.n)
        self._state = self.DeclareDiscreteState(np.array([float(initial_gap), np.nan]))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        self.output = self.DeclareVectorOutputPort("position", self.n, self._calc)
        self.set_name("lost_motion")

    def gap(self, context):
        s, q_prev = context.get_discrete_state(self._state).get_value()
        q = self.input.Eval(context)[self.j]
        if np.isnan(q_prev):  # first sample: the gap as initialized
            return s
        return float(np.clip(s + (q - q_prev), -self.half, self.half))

    def _calc(self, context, output: BasicVector):
        q = np.array(self.input.Eval(context), float)
        q[self.j] += self.gap(context)
        output.SetFromVector(q)

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            [self.gap(context), self.input.Eval(context)[self.j]])


def stiffening_gear_step(x, v_m, v_link, tau, k1, k3, damping, motor_inertia, h):
    """(x, v_m) after h s of J_m v_m' = tau - k1 x - k3 x^3 - d (v_m - v_link),
    x' = v_m - v_link, the link's velocity held: backward Euler with the spring
    linearized at x (one Newton step: stable for any h, exact in the steady state)."""
    stiffness = k1 + 3.0 * k3 * x * x
    spring = k1 * x + k3 * x**3
    v_next = ((v_m + h / motor_inertia * (tau - spring + (damping + h * stiffness) * v_link))
              / (1.0 + h / motor_inertia * (damping + h * stiffness)))
    return x + h * (v_next - v_link), v_next


def stiffening_gear_deflection(tau, k1, k3):
    """The steady deflection: the real root of k1 x + k3 x^3 = tau (Cardano)."""
    if k3 == 0.0:
        return tau / k1
    p, q = k1 / k3, -tau / k3
    root = np.sqrt(q * q / 4 + p**3 / 27)
    return float(np.cbrt(-q / 2 + root) + np.cbrt(-q / 2 - root))


class StiffeningGear(LeafSystem):
    """An elastic gear with cubic stiffening and damping between motor and link, one joint.

    inputs robot_state (2n, the plant's: the links), torque (n, the drive's command,
    joint side); outputs motor_position (n: the links, with position + x - x0 on the
    joint) and actuation (n: the command, with the gear torque tau_g on the joint, for
    the plant). State [x, v_m], stepped every `period` (the plant's step) with the
    plant's state of the step before (an explicit coupling, as in systems/drivetrain.py).
    The plant's coordinate is the link's angle plus the rest deflection x0 (the robot
    file's zero_offset less x0, `realize` in truths/library.py), so a robot at rest
    carrying tau0 starts in equilibrium with its encoder at the plant's coordinate, and
    encoder - link = x. Ranges: k1 = 1.5e4-4e4 N m/rad (the IRB 1600's axes 2-3 at
    their first resonance of 8-15 Hz with the arm's inertia); k3 = k1^3 / (3 tau_s^2),
    the stiffness doubling at tau_s = 150 N m (RV / harmonic reducers are 2-3x stiffer
    at rated load than near zero); damping ratio 0.05-0.2 on the motor's inertia
    J_m = N^2 J_rotor.
    """

    def __init__(self, n, joint, k1, k3, damping, motor_inertia, period, rest_deflection=0.0):
        super().__init__()
        if not (k1 > 0 and k3 >= 0 and damping > 0 and motor_inertia > 0):
            raise ValueError(f"stiffening gear: needs k1 > 0, k3 >= 0, damping > 0, motor "
                             f"inertia > 0 (got {k1}, {k3}, {damping}, {motor_inertia})")
        self.n, self.j = int(n), _joint_index(joint, n, "stiffening gear")
        self.k1, self.k3, self.damping, self.h = float(k1), float(k3), float(damping), float(
            period)
        self.motor_inertia = float(motor_inertia)
        self.robot_state = self.DeclareVectorInputPort("robot_state", 2 * self.n)
        self.torque = self.DeclareVectorInputPort("torque", self.n)
        self.x0 = float(rest_deflection)
        self._x = self.DeclareDiscreteState(np.array([self.x0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(self.h, 0.0, self._update)
        state = {self.robot_state.ticket(), self.discrete_state_ticket(self._x)}
        self.output = self.DeclareVectorOutputPort("motor_position", self.n, self._calc,
                                                   state)
        self.actuation = self.DeclareVectorOutputPort(
            "actuation", self.n, self._calc_actuation,
            state | {self.torque.ticket()})
        self.set_name("stiffening_gear")

    def _link(self, context):
        state = self.robot_state.Eval(context)
        return state[: self.n], state[self.n + self.j]

    def gear_torque(self, context) -> float:
        x, v_m = context.get_discrete_state(self._x).get_value()
        v_link = self._link(context)[1]
        return self.k1 * x + self.k3 * x**3 + self.damping * (v_m - v_link)

    def _calc(self, context, output: BasicVector):
        q = np.array(self._link(context)[0], float)
        q[self.j] += context.get_discrete_state(self._x).GetAtIndex(0) - self.x0
        output.SetFromVector(q)

    def _calc_actuation(self, context, output: BasicVector):
        tau = np.array(self.torque.Eval(context), float)
        tau[self.j] = self.gear_torque(context)
        output.SetFromVector(tau)

    def _update(self, context, discrete_state):
        x, v_m = context.get_discrete_state(self._x).get_value()
        tau = self.torque.Eval(context)[self.j]
        discrete_state.get_mutable_vector(self._x).SetFromVector(stiffening_gear_step(
            x, v_m, self._link(context)[1], tau, self.k1, self.k3, self.damping,
            self.motor_inertia, self.h))

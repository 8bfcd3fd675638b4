r"""The drivetrain: an elastic gear with backlash between a joint's motor and its link.

The catalog effects `joint_elasticity` and `backlash` (models/effects.py,
TransmissionParams). Per transmission joint the motor is its own inertia, kept here as
discrete state, and the link behind it is the plant's joint; everything is on the joint
(arm) side: angles and torques divided / multiplied by the gear ratio N, the motor
inertia J_m = N^2 J_rotor.

    x     = theta_m - q                        transmission deflection
    tau_t = k dz(x, b/2) + d (omega_m - qdot) [engaged]     torque on the link
    J_m omega_m' = tau_cmd - tau_t,            theta_m' = omega_m

with dz(x, c) = x - c (x > c), x + c (x < -c), 0 otherwise, b the total backlash and
engaged = |x| > b/2. With b > 0 the gear teeth push and never pull: tau_t is clipped to
the sign of the deflection (a damper may not glue separating teeth together); with
b = 0 it is a plain spring-damper shaft.

Integration: semi-implicit Euler at the plant's step h, offset 0, with tau_t evaluated
from the state at the start of the step, the same value the discrete plant receives as
applied generalized force (action = reaction each step). The plant integrates its side
with the same scheme, so the spring coupling is explicit and its stability depends on h:
`resolve_transmissions` computes the limits, `make_drivetrain` refuses what fails them.
That both sides read the same pre-step state needs the drivetrain's event to be of the
plant's kind (unrestricted update for Drake's default sampled-output plant, see
`make_drivetrain`); with the wrong kind the motor would react to the link's *next*
state and the gear would lose energy (71 % in 8 periods in the test's setting).

The encoder sees the motor: output motor_position is theta_m for a transmission joint
(q for a rigid one), which is what the axis computer's motor_position input reads.
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

# Backlash-only gears (stiffness 0) get this stiffness: stiff (motor-link oscillation
# 30-80 Hz on joints 1-3, well above the 4.032 ms position loop's bandwidth) and, at
# h = 1.008 ms, within MAX_OMEGA_H on the IRB 1600's joints 1-3 (largest omega h 0.41:
# joint 3's link side when joints 1-3 all have gears, 0.36 when only joint 3 has one;
# resolve_transmissions). 1.5e5 would exceed the limit on joint 3 in the first case.
DEFAULT_STIFFNESS = 1.0e5  # N m/rad, joint side
# A `stiffest` gear (a dead zone on a joint otherwise rigid): this fraction of the
# joint's own omega-h limit (omega h <= 0.39), at most STIFFEST_GEAR_CAP (omega h of the
# IRB 1600's axis 1 at 1.008 ms: 0.42 alone).
STIFFEST_MARGIN = 0.6
STIFFEST_GEAR_CAP = 5.0e5  # N m/rad
# damping 0: this damping ratio of the motor on the spring, d = 2 zeta sqrt(k J_m).
DEFAULT_MOTOR_DAMPING_RATIO = 0.1
# omega h at or below this on each side of the spring (motor sqrt(k/J_m), link
# sqrt(k/J_link)): the explicit coupling stays accurate (frequency error (omega h)^2/24
# < 1.1 %) and far from the symplectic-Euler limit omega_coupled h = 2.
MAX_OMEGA_H = 0.5
# Configurations sampled (uniformly within the position limits, fixed seed) for the
# smallest link-side inertia of each joint.
NUM_INERTIA_SAMPLES = 256


@dc.dataclass
class ResolvedTransmission:
    """A TransmissionParams with defaults applied and its stability figures."""

    joint: int  # 1-based
    stiffness: float  # N m/rad
    damping: float  # N m s/rad
    backlash: float  # rad, total
    motor_inertia: float  # N^2 J_rotor, kg m^2, joint side
    link_inertia_min: float  # min over sampled q of 1 / (M^-1)_ii, kg m^2
    motor_omega_h: float  # h sqrt(k / J_m)
    link_omega_h: float  # h sqrt(k / J_link_min)


def deadzone(x, half_width):
    """dz(x, c): x - c above c, x + c below -c, 0 inside (works on arrays)."""
    x = np.asarray(x, float)
    return np.where(x > half_width, x - half_width,
                    np.where(x < -half_width, x + half_width, 0.0))


def transmission_torque(deflection, relative_velocity, stiffness, damping, backlash):
    """tau_t on the link (N m) from x = theta_m - q and xdot = omega_m - qdot (arrays ok)."""
    x = np.asarray(deflection, float)
    xdot = np.asarray(relative_velocity, float)
    k, d, b = (np.asarray(a, float) for a in (stiffness, damping, backlash))
    half = 0.5 * b
    engaged = np.abs(x) > half
    tau = k * deadzone(x, half) + d * xdot * engaged
    # Teeth in contact push only; a shaft without backlash may pull.
    pushing_only = np.where(x > 0, np.maximum(tau, 0.0), np.minimum(tau, 0.0))
    return np.where(b > 0, np.where(engaged, pushing_only, 0.0), tau)


def preload_deflection(tau0, stiffness, backlash):
    """x with k dz(x, b/2) = tau0: the deflection of a gear at rest carrying tau0."""
    tau0 = np.asarray(tau0, float)
    return tau0 / stiffness + np.sign(tau0) * 0.5 * np.asarray(backlash, float)


def link_side_params(robot_params, transmissions):
    """A copy of robot_params for the plant behind the drivetrain: rotor_inertia 0 on the
    transmission joints (their motor inertia lives in the drivetrain instead)."""
    params = robot_params.copy()
    for t in transmissions:
        _check_joint_number(t.joint, params.num_joints, "transmission")
        params.joints[t.joint - 1].rotor_inertia = 0.0
    return params


def _check_joint_number(joint, n, what):
    if not (isinstance(joint, int | np.integer) and 1 <= joint <= n):
        raise ValueError(f"{what}: joint {joint!r} is not a joint number 1..{n}")


def min_link_inertias(robot_params, transmissions, num_samples=NUM_INERTIA_SAMPLES, seed=0):
    """Per joint (n,), the smallest 1 / (M^-1)_ii over sampled configurations of the
    link-side plant (transmission joints without their rotor inertia).

    1 / (M^-1)_ii is the inertia joint i's spring drives when the other joints are free
    (as they are over the 1 ms the spring acts: the axis computer samples every 4 ms);
    it is <= the mass-matrix diagonal M_ii, so it is the conservative one.
    Returns (J_min (n,), list of M^-1 matrices at the sampled configurations).
    """
    from cornerlab.models.robot_plant import make_robot_plant

    model = make_robot_plant(link_side_params(robot_params, transmissions))
    plant = model.plant
    context = plant.CreateDefaultContext()
    lo = np.array([j.position_limits[0] for j in robot_params.joints])
    hi = np.array([j.position_limits[1] for j in robot_params.joints])
    rng = np.random.default_rng(seed)
    samples = [np.clip(np.zeros(len(lo)), lo, hi)]
    samples += list(lo + (hi - lo) * rng.random((num_samples - 1, len(lo))))
    inverses = []
    for q in samples:
        plant.SetPositions(context, q)
        inverses.append(np.linalg.inv(plant.CalcMassMatrix(context)))
    diag = np.array([np.diag(w) for w in inverses])
    return 1.0 / diag.max(axis=0), inverses


def gear_stiffness(transmission) -> float:
    """A model's gear stiffness for its preload deflection (N m/rad): the given one, the
    default for 0, infinite for a `stiffest` gear (its deflection is what the dead zone's
    form leaves out)."""
    if transmission.stiffest:
        return np.inf
    return transmission.stiffness if transmission.stiffness > 0 else DEFAULT_STIFFNESS


def relative_map(stiffness, damping, motor_inertia, link_compliance, h):
    """The explicit scheme's update of (x, xdot) for engaged transmissions (linear):
    xdot+ = xdot - h G (K x + D xdot), x+ = x + h xdot+, G = J_m^-1 + (M^-1)_TT.
    The rigid motion drops out, so its spectral radius <= 1 is the stability condition."""
    K, D = np.diag(stiffness), np.diag(damping)
    G = np.diag(1.0 / np.asarray(motor_inertia, float)) + np.atleast_2d(link_compliance)
    m = len(K)
    eye = np.eye(m)
    A_xdot = np.hstack([-h * G @ K, eye - h * G @ D])
    A_x = np.hstack([eye, np.zeros((m, m))]) + h * A_xdot
    return np.vstack([A_x, A_xdot])


def resolve_transmissions(robot_params, transmissions, time_step,
                          default_stiffness=DEFAULT_STIFFNESS):
    """Apply defaults, check the numbers and the explicit coupling's stability.

    Raises ValueError naming the joint when a parameter is invalid or when, at step h:
      * h sqrt(k / J_m) > MAX_OMEGA_H (motor side), J_m = N^2 J_rotor;
      * h sqrt(k / J_link_min) > MAX_OMEGA_H (link side), J_link_min the smallest
        1 / (M^-1)_ii over NUM_INERTIA_SAMPLES configurations;
      * the linear update of all engaged transmissions together (`relative_map`, with
        the link compliance (M^-1)_TT of each sampled configuration and the damping)
        has spectral radius > 1.
    Returns a list of ResolvedTransmission, in the order given.
    """
    n = robot_params.num_joints
    h = float(time_step)
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"drivetrain: time_step must be > 0 s (a discrete plant), got {h}")
    if not (np.isfinite(default_stiffness) and default_stiffness > 0):
        raise ValueError(f"drivetrain: default_stiffness must be > 0 N m/rad, "
                         f"got {default_stiffness}")
    seen = set()
    for t in transmissions:
        _check_joint_number(t.joint, n, "transmission")
        if t.joint in seen:
            raise ValueError(f"transmission of joint {t.joint} given twice")
        seen.add(t.joint)
        for field in ("stiffness", "damping", "backlash"):
            value = getattr(t, field)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"transmission of joint {t.joint}: {field} must be a finite "
                                 f"number >= 0, got {value}")
        if t.stiffest and t.stiffness > 0:
            raise ValueError(f"transmission of joint {t.joint}: stiffest and stiffness "
                             f"{t.stiffness} N m/rad given together; give one")
        if not 0.0 <= t.stiffest_margin <= 1.0:  # (used only with stiffest)
            raise ValueError(f"transmission of joint {t.joint}: stiffest_margin must be in "
                             f"[0, 1], got {t.stiffest_margin}")
        jp = robot_params.joints[t.joint - 1]
        if jp.rotor_inertia <= 0:
            raise ValueError(
                f"transmission of joint {t.joint}: rotor_inertia is {jp.rotor_inertia}; the "
                "drivetrain needs the motor's inertia (pass the robot's own parameters, not "
                "link_side_params)")
    if not transmissions:
        return []
    j_link_min, inverses = min_link_inertias(robot_params, transmissions)
    resolved = []
    for t in transmissions:
        jp = robot_params.joints[t.joint - 1]
        j_m = jp.gear_ratio**2 * jp.rotor_inertia
        j_l = float(j_link_min[t.joint - 1])
        if t.stiffest:
            margin = t.stiffest_margin or STIFFEST_MARGIN
            k = min(STIFFEST_GEAR_CAP, margin * (MAX_OMEGA_H / h) ** 2 * min(j_m, j_l))
        else:
            k = t.stiffness if t.stiffness > 0 else float(default_stiffness)
        d = t.damping if t.damping > 0 else 2.0 * DEFAULT_MOTOR_DAMPING_RATIO * np.sqrt(k * j_m)
        r = ResolvedTransmission(t.joint, k, d, t.backlash, j_m, j_l, h * np.sqrt(k / j_m),
                                 h * np.sqrt(k / j_l))
        for side, omega_h, inertia in (("motor", r.motor_omega_h, j_m),
                                       ("link", r.link_omega_h, j_l)):
            if omega_h > MAX_OMEGA_H:
                k_max = (MAX_OMEGA_H / h) ** 2 * min(j_m, j_l)
                raise ValueError(
                    f"transmission of joint {t.joint}: stiffness {k:.4g} N m/rad is too stiff "
                    f"for the explicit coupling at h = {h * 1e3:.4g} ms: {side} side "
                    f"(inertia {inertia:.4g} kg m^2) has omega h = {omega_h:.3g} > "
                    f"{MAX_OMEGA_H}; this joint accepts at most {k_max:.4g} N m/rad")
        resolved.append(r)
    idx = [r.joint - 1 for r in resolved]
    K = np.array([r.stiffness for r in resolved])
    D = np.array([r.damping for r in resolved])
    J = np.array([r.motor_inertia for r in resolved])
    for w in inverses:
        A = relative_map(K, D, J, w[np.ix_(idx, idx)], h)
        eigvals, eigvecs = np.linalg.eig(A)
        worst = int(np.argmax(np.abs(eigvals)))
        if abs(eigvals[worst]) > 1.0 + 1e-9:
            joint = resolved[int(np.argmax(np.abs(eigvecs[:len(idx), worst])))].joint
            raise ValueError(
                f"transmissions of joints {[r.joint for r in resolved]}: the explicit coupling "
                f"at h = {h * 1e3:.4g} ms is unstable (spectral radius "
                f"{abs(eigvals[worst]):.4f} > 1, mostly joint {joint}); lower its stiffness "
                "or damping")
    return resolved


def gear_torques(gears, motor_state, robot_state, m, n):
    """`transmission_torque` of each gear (joint index, k, d, b) in Python floats: tau_t
    from motor_state [theta_m; omega_m] (2m) and robot_state [q; v] (2n), the same
    operations in the same order (tests/test_drivetrain.py checks it against the array
    form)."""
    out = []
    for i, (j, k, d, b) in enumerate(gears):
        x = float(motor_state[i]) - float(robot_state[j])
        xdot = float(motor_state[m + i]) - float(robot_state[n + j])
        half = 0.5 * b
        engaged = abs(x) > half
        dz = x - half if x > half else (x + half if x < -half else 0.0)
        tau = k * dz + d * xdot * (1.0 if engaged else 0.0)
        if b > 0:  # teeth in contact push only
            tau = (max(tau, 0.0) if x > 0 else min(tau, 0.0)) if engaged else 0.0
        out.append(tau)
    return out


class Drivetrain(LeafSystem):
    """Motor inertias behind elastic, backlashed gears (module docstring), the system
    "drivetrain".

    robot_params: the true robot (its rotor inertias are the motors'); the plant it
    drives must be built from `link_side_params(robot_params, transmissions)` with
    the plant's velocities in joint order (one robot alone in the plant).
    transmissions: TransmissionParams (1-based joints, any subset, each at most once).
    time_step: the plant's step h; the drivetrain steps every h at offset 0.
    plant_has_sampled_output_ports: the plant's has_sampled_output_ports() (Drake's
    default True). Why it matters: a sampled discrete MultibodyPlant steps in an
    *unrestricted* update, which Drake's Simulator performs before the discrete updates
    of the same instant. The drivetrain steps with the same kind of event as the plant
    so that both read the same pre-step context (the plant's tau_t is the motor's
    reaction exactly) and so that the axis computer, a discrete update, then reads
    theta_m and the rigid joints' q at the same (post-step) instant.
    `connect_drivetrain` checks this against the plant.

    Ports (n = robot_params.num_joints, m = len(transmissions)):
      inputs  torque_command (n, joint-side N m, from the axis computer),
              robot_state (2n, the plant's [q; v]: the link side);
      outputs actuation (n: the command on rigid joints, 0 on transmission joints),
              generalized_force (n: tau_t on transmission joints, 0 elsewhere),
              motor_position (n: theta_m on transmission joints, q elsewhere),
              motor_state (2m: [theta_m; omega_m] of the transmission joints, in order).
    Only actuation depends on torque_command (and holds no state); the others depend on
    the drivetrain's state and robot_state, so the loop axis computer -> drivetrain ->
    plant -> drivetrain -> axis computer has no algebraic loop (the discrete plant's
    state output has no feedthrough).
    """

    def __init__(self, robot_params, transmissions, time_step,
                 default_stiffness=DEFAULT_STIFFNESS, plant_has_sampled_output_ports=True):
        super().__init__()
        resolved = resolve_transmissions(robot_params, transmissions, time_step,
                                         default_stiffness)
        n = robot_params.num_joints
        h = float(time_step)
        m = len(resolved)
        sampled = bool(plant_has_sampled_output_ports)
        self._n, self._m, self._h = n, m, h
        self._index = np.array([r.joint - 1 for r in resolved], int)
        self._k = np.array([r.stiffness for r in resolved])
        self._b = np.array([r.backlash for r in resolved])
        self._j_m = np.array([r.motor_inertia for r in resolved])
        # The same numbers as Python floats, per transmission: the step's law on one to
        # three joints costs less in scalar arithmetic than in numpy calls (it runs at
        # every plant step; `gear_torques`).
        self._gears = [(int(r.joint - 1), float(r.stiffness), float(r.damping),
                        float(r.backlash)) for r in resolved]
        self.set_name("drivetrain")
        self.resolved = resolved
        self.transmission_joints = [r.joint for r in resolved]
        self.time_step = h
        self.plant_has_sampled_output_ports = sampled
        self.torque_command = self.DeclareVectorInputPort("torque_command", n)
        self.robot_state = self.DeclareVectorInputPort("robot_state", 2 * n)
        state_and_links = {self.robot_state.ticket()}
        if m:
            self._state_index = self.DeclareDiscreteState(2 * m)
            if sampled:
                self.DeclarePeriodicUnrestrictedUpdateEvent(h, 0.0, self._unrestricted_update)
            else:
                self.DeclarePeriodicDiscreteUpdateEvent(h, 0.0, self._discrete_update)
            state_and_links.add(self.discrete_state_ticket(self._state_index))
        self.actuation = self.DeclareVectorOutputPort(
            "actuation", n, self._calc_actuation, {self.torque_command.ticket()})
        self.generalized_force = self.DeclareVectorOutputPort(
            "generalized_force", n, self._calc_force, state_and_links)
        self.motor_position = self.DeclareVectorOutputPort(
            "motor_position", n, self._calc_motor_position, state_and_links)
        self.motor_state = self.DeclareVectorOutputPort(
            "motor_state", 2 * m, self._calc_motor_state,
            {self.discrete_state_ticket(self._state_index)} if m else
            {self.nothing_ticket()})

    def _motor(self, context):
        if not self._m:
            return np.zeros(0), np.zeros(0)
        x = context.get_discrete_state(self._state_index).get_value()
        return x[:self._m], x[self._m:]

    def _link_torque(self, context):
        """tau_t of the transmission joints (m,) from the state at this instant."""
        if not self._m:
            return np.zeros(0)
        x = context.get_discrete_state(self._state_index).get_value()
        state = self.robot_state.Eval(context)
        return np.array(gear_torques(self._gears, x, state, self._m, self._n))

    def next_motor_state(self, context):
        """[theta_m; omega_m] after one step (semi-implicit Euler, tau_t at the start).
        tau_t is the generalized_force port's value, which the plant's step has just
        evaluated on the same pre-step context (computed once: Drake caches it)."""
        theta, omega = self._motor(context)
        tau_cmd = self.torque_command.Eval(context)[self._index]
        tau_t = self.generalized_force.Eval(context)[self._index]
        omega_next = omega + self._h * (tau_cmd - tau_t) / self._j_m
        return np.concatenate([theta + self._h * omega_next, omega_next])

    def _discrete_update(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(
            self.next_motor_state(context))

    def _unrestricted_update(self, context, state):
        state.get_mutable_discrete_state(self._state_index).SetFromVector(
            self.next_motor_state(context))

    def _calc_actuation(self, context, output: BasicVector):
        tau = np.array(self.torque_command.Eval(context), float)
        tau[self._index] = 0.0
        output.SetFromVector(tau)

    def _calc_force(self, context, output: BasicVector):
        force = np.zeros(self._n)
        force[self._index] = self._link_torque(context)
        output.SetFromVector(force)

    def _calc_motor_position(self, context, output: BasicVector):
        position = np.array(self.robot_state.Eval(context)[:self._n], float)
        position[self._index] = self._motor(context)[0]
        output.SetFromVector(position)

    def _calc_motor_state(self, context, output: BasicVector):
        output.SetFromVector(np.concatenate(self._motor(context)))

    def set_motor_state(self, context, theta_m, omega_m):
        """Set [theta_m; omega_m] of the transmission joints (m each, joint side)."""
        x = np.concatenate([np.atleast_1d(theta_m), np.atleast_1d(omega_m)]).astype(float)
        if x.shape != (2 * self._m,):
            raise ValueError(f"drivetrain.set_motor_state: {self._m} transmission joints, got "
                             f"{np.shape(theta_m)} and {np.shape(omega_m)}")
        if self._m:
            context.get_mutable_discrete_state(self._state_index).SetFromVector(x)

    def initialize(self, context, q0, tau0=None):
        """At rest at q0 with each gear carrying tau0 (n, joint side; None: 0):
        theta_m = q0 + x with k dz(x, b/2) = tau0, omega_m = 0. With tau0 the
        gravity torque and the command tau0, a robot at rest starts in equilibrium."""
        q0 = np.asarray(q0, float)
        tau0 = np.zeros(self._n) if tau0 is None else np.asarray(tau0, float)
        if q0.shape != (self._n,) or tau0.shape != (self._n,):
            raise ValueError(f"drivetrain.initialize: q0 and tau0 need {self._n} entries, got "
                             f"{q0.shape} and {tau0.shape}")
        j = self._index
        self.set_motor_state(context, q0[j] + preload_deflection(tau0[j], self._k, self._b),
                             np.zeros(self._m))



def make_drivetrain(robot_params, transmissions, time_step, default_stiffness=DEFAULT_STIFFNESS,
                    plant_has_sampled_output_ports=True):
    """The Drivetrain system (kept for callers of the factory)."""
    return Drivetrain(robot_params, transmissions, time_step, default_stiffness,
                      plant_has_sampled_output_ports)


def connect_drivetrain(builder, plant, drivetrain):
    """Wire a drivetrain to its (finalized) plant: plant state -> robot_state and
    actuation -> the plant's actuation input. Returns the generalized_force port (to sum
    with the other robot effects into the plant's applied generalized force). The axis
    computer's torque goes to drivetrain.torque_command and drivetrain.motor_position to
    the axis computer's motor_position (the caller wires those).
    Raises ValueError when the plant's step or output sampling does not match."""
    if plant.time_step() != drivetrain.time_step:
        raise ValueError(f"drivetrain: built for a {drivetrain.time_step} s step, the plant "
                         f"steps {plant.time_step()} s")
    if plant.has_sampled_output_ports() != drivetrain.plant_has_sampled_output_ports:
        raise ValueError("drivetrain: plant_has_sampled_output_ports="
                         f"{drivetrain.plant_has_sampled_output_ports} but the plant's is "
                         f"{plant.has_sampled_output_ports()} (make_drivetrain docstring)")
    builder.Connect(plant.get_state_output_port(), drivetrain.robot_state)
    builder.Connect(drivetrain.actuation, plant.get_actuation_input_port())
    return drivetrain.generalized_force

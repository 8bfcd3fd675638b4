"""The ABB IRC5 axis computer as ExtCtrl sees it: a discrete cascade PID per joint.

Per joint, every T = 4.032 ms (thesis eq 6.2):

    u   = Kp (q_ref - q_hat) + (qd_ref - qd_hat)           velocity demand
    tau = Kv' u + Ki' * integral(u dt) + tau_ff

Units of Table 2.1 (the thesis states none). cornerlab's interpretation: ExtCtrl works
on motor-side angles (its position and velocity signals are the motor's; the thesis
multiplies them by the gear ratio to get joint values, sec 4.1), while its torque
signals are joint-side N m (the feedforward port takes the joint-side model torque
M a + C qd + G of eq 6.3). A velocity error of e rad/s at the joint is N*e rad/s at
the motor, so the joint-side gains are

    Kv' = N * Kv   [N m s/rad],   Ki' = N * Ki   [N m/rad],   Kp [1/s] unchanged.

Under this reading the default loops are stable at 4.032 ms with margin (see
`discrete_loop_matrix` and tests/test_axis_computer.py); the literal SI reading
(Kv' = Kv) gives a 0.07-damped, 3 rad/s loop on joint 1 and is rejected.

What the real axis computer does that this system models:
  * no velocity sensor: qd_hat is the difference of successive encoder samples / T;
  * motor-side encoders with `encoder_counts_per_rev` counts per motor turn, so the
    joint-side resolution is 2 pi / (counts * N);
  * the integral action that never switches off (thesis sec 6.1): the effective
    integral gain is max(Ki, hidden_ki), so with Ki = 0 an integrator of gain
    hidden_ki still acts;
  * the measured position lags the reference by 3-4 samples (sec 4.1.2): the
    references reach the loop `reference_delay_samples` (D) late and the computed
    torque is applied `computation_delay_samples` (d) after the measurement it used;
    the position/velocity references are compared D + d samples late so that they
    meet the robot where the (pipelined) feedforward has taken it; D may be a
    fraction of a sample (a dead time that is not a multiple of the period, e.g. a
    fieldbus offset): the delayed references are then the linear interpolation of the
    two samples around k - D (resp. k - D - d);
  * torque limits (joint side), with the integrator frozen while saturated.
Gains can change while running: optional input ports kp, kv, ki (Table 2.1 units)
override the configured gains each sample (the orbital controller schedules them).

Dual-loop drives (the KUKA KR300's axes 1-3, whose drives log their following error
against secondary encoders on the links): for the joints in `link_position_feedback`
the position term uses the link_position input (the link encoder) instead of the motor
encoder, u = Kp (q_ref - q_link_hat) + (qd_ref - qd_hat); the velocity estimate stays
the motor encoder's difference. For a rigid joint both encoders read the same.
"""

import copy
import dataclasses as dc

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

# Table 2.1 of the thesis (units: see module docstring).
TABLE_2_1_KP = [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
TABLE_2_1_KV = [1.8, 1.4, 0.3, 0.1, 0.14, 0.1]
TABLE_2_1_KI = [18.0, 14.0, 5.0, 2.0, 2.8, 2.2]
ABB_SAMPLE_PERIOD = 0.004032


@dc.dataclass
class AxisComputerConfig:
    period: float = ABB_SAMPLE_PERIOD
    kp: list[float] = dc.field(default_factory=lambda: list(TABLE_2_1_KP))
    kv: list[float] = dc.field(default_factory=lambda: list(TABLE_2_1_KV))
    ki: list[float] = dc.field(default_factory=lambda: list(TABLE_2_1_KI))
    # The integral gain that stays when Ki is set to 0 (sec 6.1). The thesis gives no
    # value; estimate: 10 % of Table 2.1's Ki.
    hidden_ki: list[float] = dc.field(default_factory=lambda: [1.8, 1.4, 0.5, 0.2, 0.28, 0.22])
    encoder_counts_per_rev: int = 2**17  # 0 disables quantization
    reference_delay_samples: int = 2  # a float is a fractional dead time (see above)
    computation_delay_samples: int = 1
    # 1-based joints whose position loop closes on the link encoder (input link_position).
    link_position_feedback: list[int] = dc.field(default_factory=list)


def joint_side_gains(kv, ki, hidden_ki, gear_ratio):
    """Table 2.1 units -> joint-side Kv' [N m s/rad] and effective Ki' [N m/rad]."""
    n = np.asarray(gear_ratio, float)
    ki_eff = np.maximum(np.asarray(ki, float), np.asarray(hidden_ki, float))
    return n * np.asarray(kv, float), n * ki_eff


def _sampled_loop(Ad, Bd, period, kp, kv_joint, ki_joint, computation_delay):
    """x_{k+1} = A x_k of eq 6.2's law on a plant x+ = Ad x + Bd tau (ZOH, n states,
    the encoder reads state 0). State [plant (n), encoder_{k-1}, I_{k-1}, tau pipeline
    (computation_delay entries, the oldest applied now)]."""
    T, d, n = period, computation_delay, len(Bd)
    # Controller at sample k: u = -kp q - (q - q_prev)/T ; I = I_prev + T u ;
    # tau_cmd = kv u + ki I.  Express u and tau_cmd as rows over x.
    nx = n + 2 + d
    eye = np.eye(nx)
    u = np.zeros(nx)
    u[0] = -kp - 1.0 / T
    u[n] = 1.0 / T
    integ = T * u.copy()
    integ[n + 1] += 1.0
    tau_cmd = kv_joint * u + ki_joint * integ
    tau_applied = tau_cmd if d == 0 else eye[n + 2]  # oldest entry of the pipeline
    A = np.zeros((nx, nx))
    A[:n, :n] = Ad
    A[:n] += np.outer(Bd, tau_applied)
    A[n] = eye[0]
    A[n + 1] = integ
    if d > 0:
        # pipeline: the first entry is applied now; entries shift; the newest gets tau_cmd.
        for i in range(n + 2, n + 2 + d - 1):
            A[i] = eye[i + 1]
        A[n + 2 + d - 1] = tau_cmd
    return A


def discrete_loop_matrix(inertia, period, kp, kv_joint, ki_joint, computation_delay=1):
    """Closed-loop matrix of one joint: this law driving a rigid inertia J q'' = tau.

    State x_k = [q_k, v_k, q_{k-1}, I_{k-1}, tau pipeline (computation_delay entries)],
    the plant discretized exactly under zero-order hold. References are zero (the
    response to references enters linearly and does not change stability).
    Returns A with x_{k+1} = A x_k; the loop is stable iff max |eig(A)| < 1.
    """
    T, J = period, inertia
    Ad = np.array([[1.0, T], [0.0, 1.0]])
    Bd = np.array([T * T / (2 * J), T / J])
    return _sampled_loop(Ad, Bd, period, kp, kv_joint, ki_joint, computation_delay)


def two_mass_loop_matrix(motor_inertia, link_inertia, stiffness, damping, period, kp,
                         kv_joint, ki_joint, computation_delay=1):
    """Closed-loop matrix of one joint whose encoder sees a motor driving its link through
    an elastic gear (systems/drivetrain.py, engaged: no dead zone), joint side:

        J_m th_m'' = tau - k (th_m - q) - d (th_m' - q'),   J_l q'' = k (th_m - q) + d (...)

    State x_k = [th_m, w_m, q, qd, th_m_{k-1}, I_{k-1}, tau pipeline], the plant
    discretized exactly under zero-order hold, the law of `discrete_loop_matrix` on the
    motor encoder. A stiff gear (k -> inf) gives `discrete_loop_matrix` on J_m + J_l.
    """
    from scipy.linalg import expm

    Jm, Jl, k, dmp = motor_inertia, link_inertia, stiffness, damping
    aug = np.zeros((5, 5))
    aug[:4, :4] = [[0.0, 1.0, 0.0, 0.0],
                   [-k / Jm, -dmp / Jm, k / Jm, dmp / Jm],
                   [0.0, 0.0, 0.0, 1.0],
                   [k / Jl, dmp / Jl, -k / Jl, -dmp / Jl]]
    aug[1, 4] = 1.0 / Jm
    E = expm(aug * period)
    return _sampled_loop(E[:4, :4], E[:4, 4], period, kp, kv_joint, ki_joint,
                         computation_delay)


def loop_spectral_radius(inertia, period, kp, kv_joint, ki_joint, computation_delay=1):
    """max |eig| of `discrete_loop_matrix`: the sampled loop is stable iff it is < 1."""
    A = discrete_loop_matrix(inertia, period, kp, kv_joint, ki_joint, computation_delay)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def gain_margin(radius_at, factor_max=1e4):
    """The factor f >= 1 at which the spectral radius radius_at(f) first reaches 1: the
    gain margin of a loop whose gains are scaled by f. 0 if radius_at(1) >= 1 (unstable
    as it is), factor_max if still stable there. The crossing is bracketed by doubling f
    and found with scipy.optimize.brentq (to 1e-12 relative)."""
    from scipy.optimize import brentq

    if radius_at(1.0) >= 1.0:
        return 0.0
    lo, hi = 1.0, 2.0
    while radius_at(hi) < 1.0:
        if hi >= factor_max:
            return float(factor_max)
        lo, hi = hi, min(2.0 * hi, factor_max)
    return float(brentq(lambda f: radius_at(f) - 1.0, lo, hi, xtol=1e-12 * hi, rtol=1e-12))


def loop_gain_margin(inertia, period, kp, kv_joint, ki_joint, computation_delay=1):
    """Factor by which Kv' and Ki' can grow together before the loop goes unstable."""
    return gain_margin(lambda f: loop_spectral_radius(inertia, period, kp, f * kv_joint,
                                                      f * ki_joint, computation_delay))


def velocity_demand(kp, q_ref, qd_ref, q_position, qd_hat):
    """u of eq 6.2: Kp (q_ref - q_hat) + (qd_ref - qd_hat), elementwise over any shape
    (one sample of n joints, or a logged run of N samples)."""
    return kp * (q_ref - q_position) + (qd_ref - qd_hat)


def drive_law_step(kp, q_ref, qd_ref, q_position, qd_hat, integral_prev, period, kv_joint,
                   ki_joint, tau_ff, torque_limit):
    """One sample of eq 6.2 on every joint: the velocity demand u (`velocity_demand`),
    the integral and the torque.

    integral = integral_prev + T u;  tau = Kv' u + Ki' integral + tau_ff, clipped to
    +-torque_limit, the integral kept at integral_prev on the joints that saturate
    (anti-windup). Returns (tau, integral) as lists. Joint-side gains (`joint_side_gains`).

    Joint by joint in Python floats: the same IEEE operations in the same order as numpy's
    elementwise ones (the same bits), and for six joints a third of the time numpy's
    per-call overhead takes (measured: 5 us against 18 us a sample).
    """
    tau, integral = [], []
    for kp_j, r, rd, q, qd, i_prev, kv_j, ki_j, ff, limit in zip(
            kp.tolist(), q_ref.tolist(), qd_ref.tolist(), q_position.tolist(), qd_hat.tolist(),
            integral_prev.tolist(), kv_joint.tolist(), ki_joint.tolist(), tau_ff.tolist(),
            torque_limit.tolist(), strict=True):
        u = velocity_demand(kp_j, r, rd, q, qd)
        i_now = i_prev + period * u
        t = kv_j * u + ki_j * i_now + ff
        if abs(t) > limit:  # saturated: clipped, the integral frozen
            i_now = i_prev
            t = limit if t > 0 else -limit
        tau.append(t)
        integral.append(i_now)
    return tau, integral


class AxisComputer(LeafSystem):
    """Discrete cascade PID with torque feedforward, one loop per joint (module docstring).

    Inputs: q_ref, qd_ref, tau_ff (joint side, SI), motor_position (the motor shaft angle
    expressed on the joint side: q for a rigid joint), optional kp, kv, ki (Table 2.1
    units), link_position (link encoders; read only for the joints of
    config.link_position_feedback). Outputs: torque (joint side, N m), and the signals
    ExtCtrl logs at sample k: encoder_position, velocity_estimate, and `log` = [q_ref,
    qd_ref, tau_ff (as received), encoder_position, velocity_estimate, torque command]
    (6n numbers, see LOG_FIELDS).

    State (in the Context): `memory` = [reference delay line (D + d rows of [q_ref,
    qd_ref, tau_ff], oldest first), encoder at k-1, integral, torque pipeline (d rows,
    oldest first)], `torque` (the applied torque) and `log`; torque and log are
    state output ports (no Python at the plant's steps). At the Simulator's
    initialization the delay line and the pipeline fill with the first inputs and the
    encoder history with the first reading, so the loop starts at rest instead of
    seeing a step from zero (`initialize` sets the same state by hand, for a context
    used without a Simulator).
    """

    def __init__(self, config: AxisComputerConfig, gear_ratio, torque_limit):
        super().__init__()
        config = copy.deepcopy(config)  # the running system never reads the caller's lists
        n = len(gear_ratio)
        self.n = n
        self._config = config
        self._N = np.asarray(gear_ratio, float).copy()
        self._tau_max = np.asarray(torque_limit, float).copy()
        self._T = float(config.period)
        counts = config.encoder_counts_per_rev
        self._resolution = (2 * np.pi / (counts * self._N)) if counts else None
        for name in ("kp", "kv", "ki", "hidden_ki"):
            if len(getattr(config, name)) != n:
                raise ValueError(f"axis computer: {name} has {len(getattr(config, name))}"
                                 f" entries for {n} joints")
        self._link_joints = np.zeros(n, bool)
        for j in config.link_position_feedback:
            if not (isinstance(j, int | np.integer) and 1 <= j <= n):
                raise ValueError(f"axis computer: link_position_feedback joint {j!r} is "
                                 f"not a joint number 1..{n}")
            self._link_joints[j - 1] = True
        self._any_link = bool(self._link_joints.any())
        D = float(config.reference_delay_samples)
        self._d = int(config.computation_delay_samples)
        if not (np.isfinite(D) and D >= 0) or self._d < 0:
            raise ValueError("axis computer: delays must be >= 0 samples")
        # A fractional D = ceil(D) - phi reads the delay line phi of the way from its
        # oldest row towards the next (linear interpolation between samples).
        self._D = int(np.ceil(D - 1e-12))
        self._phi = float(self._D - D) if self._D - D > 1e-12 else 0.0
        self._kp = np.asarray(config.kp, float).copy()
        self._kv_j, self._ki_j = joint_side_gains(config.kv, config.ki, config.hidden_ki,
                                                  self._N)
        self._hidden_ki = np.asarray(config.hidden_ki, float).copy()

        self.q_ref = self.DeclareVectorInputPort("q_ref", n)
        self.qd_ref = self.DeclareVectorInputPort("qd_ref", n)
        self.tau_ff = self.DeclareVectorInputPort("tau_ff", n)
        self.motor_position = self.DeclareVectorInputPort("motor_position", n)
        self.kp_in = self.DeclareVectorInputPort("kp", n)
        self.kv_in = self.DeclareVectorInputPort("kv", n)
        self.ki_in = self.DeclareVectorInputPort("ki", n)
        self.link_position = self.DeclareVectorInputPort("link_position", n)

        # Layout of the memory group (flat slices, fixed at construction).
        m, rows = 3 * n, self._D + self._d
        self._m, self._rows = m, rows
        self._refbuf = slice(0, m * rows)
        self._q_prev = slice(m * rows, m * rows + n)
        self._integral = slice(m * rows + n, m * rows + 2 * n)
        self._pipeline = slice(m * rows + 2 * n, m * rows + 2 * n + n * self._d)
        self._memory_index = self.DeclareDiscreteState(m * rows + 2 * n + n * self._d)
        self._torque_index = self.DeclareDiscreteState(n)
        self._log_index = self.DeclareDiscreteState(6 * n)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize_from_inputs)
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, 0.0, self._update)
        self.torque = self.DeclareStateOutputPort("torque", self._torque_index)
        self.log = self.DeclareStateOutputPort("log", self._log_index)
        deps = {self.discrete_state_ticket(self._log_index)}
        self.encoder_position = self.DeclareVectorOutputPort(
            "encoder_position", n, self._calc_encoder, deps)
        self.velocity_estimate = self.DeclareVectorOutputPort(
            "velocity_estimate", n, self._calc_velocity, deps)

    @property
    def config(self) -> AxisComputerConfig:
        """A copy of the configuration the system was built with."""
        return copy.deepcopy(self._config)

    # -- helpers ---------------------------------------------------------------
    def _gains(self, context):
        has = (self.kp_in.HasValue(context), self.kv_in.HasValue(context),
               self.ki_in.HasValue(context))
        if not any(has):
            return self._kp, self._kv_j, self._ki_j
        c = self._config
        kp = self.kp_in.Eval(context) if has[0] else self._kp
        kv = self.kv_in.Eval(context) if has[1] else c.kv
        ki = self.ki_in.Eval(context) if has[2] else c.ki
        kv_j, ki_j = joint_side_gains(kv, ki, self._hidden_ki, self._N)
        return np.asarray(kp, float), kv_j, ki_j

    def quantize(self, q):
        if self._resolution is None:
            return np.asarray(q, float)
        return np.rint(q / self._resolution) * self._resolution  # = np.round, faster

    def _quantize_into(self, q, out):
        """out[:] = quantize(q) with no new array (the same operations, in place)."""
        if self._resolution is None:
            out[:] = q
            return
        np.divide(q, self._resolution, out=out)
        np.rint(out, out=out)
        out *= self._resolution

    def _write(self, discrete_state, memory, torque, log):
        discrete_state.get_mutable_value(self._memory_index)[:] = memory
        discrete_state.get_mutable_value(self._torque_index)[:] = torque
        discrete_state.get_mutable_value(self._log_index)[:] = log

    def _start_state(self, received, q_hat):
        """(memory, torque, log) of a loop at rest: delay line and pipeline hold
        `received`, the encoder history holds q_hat."""
        n = self.n
        memory = np.zeros(self._pipeline.stop)
        memory[self._refbuf] = np.tile(received, self._rows)
        memory[self._q_prev] = q_hat
        tau0 = received[2 * n:]
        memory[self._pipeline] = np.tile(tau0, self._d)
        log = np.concatenate([received, q_hat, np.zeros(n), tau0])
        return memory, tau0.copy(), log

    def _received(self, context):
        return np.concatenate([self.q_ref.Eval(context), self.qd_ref.Eval(context),
                               self.tau_ff.Eval(context)])

    def _initialize_from_inputs(self, context, discrete_state):
        received = self._received(context)
        self._write(discrete_state, *self._start_state(
            received, self.quantize(self.motor_position.Eval(context))))

    # -- the law -----------------------------------------------------------------
    def _update(self, context, discrete_state):
        # In place on the update's discrete values, which Drake fills with the current
        # state before calling: one get_mutable_value per state group, the received
        # signals and the measurement written straight into the log.
        n, m, rows, d = self.n, self._m, self._rows, self._d
        memory = discrete_state.get_mutable_value(self._memory_index)
        log = discrete_state.get_mutable_value(self._log_index)
        log[:n] = self.q_ref.Eval(context)
        log[n:2 * n] = self.qd_ref.Eval(context)
        log[2 * n:m] = self.tau_ff.Eval(context)
        received, q_hat, qd_hat = log[:m], log[m:m + n], log[m + n:m + 2 * n]
        self._quantize_into(self.motor_position.Eval(context), q_hat)
        # Rows k-L..k with L = D + d (the delay line then this sample). The feedback
        # compares q(t_k) with row k-L and the feedforward of row k-D leaves the torque
        # pipeline at k+d: both belong to the same instant of the motion, so a
        # model-exact feedforward meets no feedback fight, and the robot lags the
        # reference by L samples.
        buf = memory[self._refbuf]
        if self._phi:
            full, phi = np.concatenate([buf, received]), self._phi
            oldest = (1 - phi) * full[:m] + phi * full[m:2 * m]
            tau_ff = ((1 - phi) * full[d * m:(d + 1) * m]
                      + phi * full[(d + 1) * m:(d + 2) * m])[2 * n:]
        else:
            oldest = buf[:m].copy() if rows else received
            tau_ff = buf[d * m + 2 * n:(d + 1) * m].copy() if d < rows else received[2 * n:]
        if rows:
            buf[:-m] = buf[m:]
            buf[-m:] = received
        q_ref, qd_ref = oldest[:n], oldest[n:2 * n]
        kp, kv, ki = self._gains(context)
        np.subtract(q_hat, memory[self._q_prev], out=qd_hat)
        qd_hat /= self._T
        q_pos = q_hat
        if self._any_link:
            q_pos = np.where(self._link_joints,
                             self.quantize(self.link_position.Eval(context)), q_hat)
        tau, memory[self._integral] = drive_law_step(kp, q_ref, qd_ref, q_pos, qd_hat,
                                                     memory[self._integral], self._T, kv, ki,
                                                     tau_ff, self._tau_max)
        memory[self._q_prev] = q_hat
        log[m + 2 * n:] = tau
        torque = discrete_state.get_mutable_value(self._torque_index)
        if d > 0:
            pipe = memory[self._pipeline]
            torque[:] = pipe[:n]
            pipe[:-n] = pipe[n:]
            pipe[-n:] = tau
        else:
            torque[:] = tau

    def _calc_encoder(self, context, output: BasicVector):
        log = context.get_discrete_state(self._log_index).get_value()
        output.SetFromVector(log[3 * self.n:4 * self.n])

    def _calc_velocity(self, context, output: BasicVector):
        log = context.get_discrete_state(self._log_index).get_value()
        output.SetFromVector(log[4 * self.n:5 * self.n])

    def initialize(self, context, q0, tau_ff0=None, q_ref0=None):
        """Start at rest at q0, as after ExtCtrl's switch to "obtain": delay line and
        torque pipeline hold the first references (q_ref0, default q0), the encoder
        history holds q0 (the motor encoders). In a Simulator the initialization event
        sets this state again from the inputs at t = 0 (the same values when the
        reference source starts where the robot stands)."""
        n = self.n
        q0 = np.asarray(q0, float)
        tau0 = np.zeros(n) if tau_ff0 is None else np.asarray(tau_ff0, float)
        ref0 = q0 if q_ref0 is None else np.asarray(q_ref0, float)
        received = np.concatenate([ref0, np.zeros(n), tau0])
        memory, torque, log = self._start_state(received, self.quantize(q0))
        context.get_mutable_discrete_state(self._memory_index).SetFromVector(memory)
        context.get_mutable_discrete_state(self._torque_index).SetFromVector(torque)
        context.get_mutable_discrete_state(self._log_index).SetFromVector(log)

    def integral_state(self, context):
        x = context.get_discrete_state(self._memory_index).get_value()
        return x[self._integral].copy()


def make_axis_computer(config: AxisComputerConfig, gear_ratio, torque_limit):
    """The AxisComputer system (kept for callers of the factory)."""
    return AxisComputer(config, gear_ratio, torque_limit)


LOG_FIELDS = ("q_ref", "qd_ref", "tau_ff", "q", "qd_hat", "tau")  # blocks of the log port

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
    meet the robot where the (pipelined) feedforward has taken it;
  * torque limits (joint side), with the integrator frozen while saturated.
Gains can change while running: optional input ports kp, kv, ki (Table 2.1 units)
override the configured gains each sample (the orbital controller schedules them).

Dual-loop drives (the KUKA KR300's axes 1-3, whose drives log their following error
against secondary encoders on the links): for the joints in `link_position_feedback`
the position term uses the link_position input (the link encoder) instead of the motor
encoder, u = Kp (q_ref - q_link_hat) + (qd_ref - qd_hat); the velocity estimate stays
the motor encoder's difference. For a rigid joint both encoders read the same.
"""

import dataclasses as dc

import numpy as np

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
    reference_delay_samples: int = 2
    computation_delay_samples: int = 1
    # 1-based joints whose position loop closes on the link encoder (input link_position).
    link_position_feedback: list[int] = dc.field(default_factory=list)


def joint_side_gains(kv, ki, hidden_ki, gear_ratio):
    """Table 2.1 units -> joint-side Kv' [N m s/rad] and effective Ki' [N m/rad]."""
    n = np.asarray(gear_ratio, float)
    ki_eff = np.maximum(np.asarray(ki, float), np.asarray(hidden_ki, float))
    return n * np.asarray(kv, float), n * ki_eff


def discrete_loop_matrix(inertia, period, kp, kv_joint, ki_joint, computation_delay=1):
    """Closed-loop matrix of one joint: this law driving a rigid inertia J q'' = tau.

    State x_k = [q_k, v_k, q_{k-1}, I_{k-1}, tau pipeline (computation_delay entries)],
    the plant discretized exactly under zero-order hold. References are zero (the
    response to references enters linearly and does not change stability).
    Returns A with x_{k+1} = A x_k; the loop is stable iff max |eig(A)| < 1.
    """
    T, J, d = period, inertia, computation_delay
    # Controller at sample k: u = -kp q - (q - q_prev)/T ; I = I_prev + T u ;
    # tau_cmd = kv u + ki I.  Express u and tau_cmd as rows over x.
    nx = 4 + d
    u = np.zeros(nx)
    u[0] = -kp - 1.0 / T
    u[2] = 1.0 / T
    integ = T * u.copy()
    integ[3] += 1.0
    tau_cmd = kv_joint * u + ki_joint * integ
    tau_applied = tau_cmd if d == 0 else np.eye(nx)[4]  # oldest entry of the pipeline
    A = np.zeros((nx, nx))
    A[0] = np.eye(nx)[0] + T * np.eye(nx)[1] + (T * T / (2 * J)) * tau_applied
    A[1] = np.eye(nx)[1] + (T / J) * tau_applied
    A[2] = np.eye(nx)[0]
    A[3] = integ
    if d > 0:
        # pipeline: entry 4 is applied now; entries shift; the newest gets tau_cmd.
        for i in range(4, 4 + d - 1):
            A[i] = np.eye(nx)[i + 1]
        A[4 + d - 1] = tau_cmd
    return A


def loop_spectral_radius(inertia, period, kp, kv_joint, ki_joint, computation_delay=1):
    A = discrete_loop_matrix(inertia, period, kp, kv_joint, ki_joint, computation_delay)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def loop_gain_margin(inertia, period, kp, kv_joint, ki_joint, computation_delay=1):
    """Factor by which Kv' and Ki' can grow together before the loop goes unstable."""
    lo, hi = 1.0, 1.0
    if loop_spectral_radius(inertia, period, kp, kv_joint, ki_joint, computation_delay) >= 1:
        return 0.0
    while loop_spectral_radius(inertia, period, kp, hi * kv_joint, hi * ki_joint,
                               computation_delay) < 1 and hi < 1e4:
        lo, hi = hi, hi * 2
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        r = loop_spectral_radius(inertia, period, kp, mid * kv_joint, mid * ki_joint,
                                 computation_delay)
        lo, hi = (mid, hi) if r < 1 else (lo, mid)
    return lo


def make_axis_computer(config: AxisComputerConfig, gear_ratio, torque_limit):
    """Build the LeafSystem (pydrake imported here so importing the module stays cheap)."""
    from pydrake.systems.framework import BasicVector, LeafSystem

    class AxisComputer(LeafSystem):
        """Discrete cascade PID with torque feedforward, one loop per joint.

        Inputs: q_ref, qd_ref, tau_ff (joint side, SI), motor_position (the motor
        shaft angle expressed on the joint side: q for a rigid joint), optional kp,
        kv, ki (Table 2.1 units), link_position (link encoders; read only for the
        joints of config.link_position_feedback). Outputs: torque (joint side, N m),
        and the signals ExtCtrl logs at sample k: encoder_position, velocity_estimate, and `log`
        = [q_ref, qd_ref, tau_ff (as received), encoder_position, velocity_estimate,
        torque command] (6n numbers, see LOG_FIELDS).
        """

        def __init__(self):
            super().__init__()
            n = len(gear_ratio)
            self.n = n
            self.config = config
            self._N = np.asarray(gear_ratio, float)
            self._tau_max = np.asarray(torque_limit, float)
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
            self._D = int(config.reference_delay_samples)
            self._d = int(config.computation_delay_samples)
            if self._D < 0 or self._d < 0:
                raise ValueError("axis computer: delays must be >= 0 samples")

            self.q_ref = self.DeclareVectorInputPort("q_ref", n)
            self.qd_ref = self.DeclareVectorInputPort("qd_ref", n)
            self.tau_ff = self.DeclareVectorInputPort("tau_ff", n)
            self.motor_position = self.DeclareVectorInputPort("motor_position", n)
            self.kp_in = self.DeclareVectorInputPort("kp", n)
            self.kv_in = self.DeclareVectorInputPort("kv", n)
            self.ki_in = self.DeclareVectorInputPort("ki", n)
            self.link_position = self.DeclareVectorInputPort("link_position", n)

            # Discrete state layout (all in one vector so a run can be copied/reset):
            #   ref buffer: D rows of [q_ref, qd_ref, tau_ff] (oldest first)
            #   q_prev (encoder at k-1), integral, started flag (per joint, 0/1),
            #   torque pipeline: d rows (oldest first), log row (5n)
            self._layout = {}
            offset = 0
            layout = (("refbuf", 3 * n * (self._D + self._d)), ("q_prev", n), ("integral", n),
                      ("started", 1), ("pipeline", n * self._d), ("log", 6 * n), ("torque", n))
            for key, size in layout:
                self._layout[key] = slice(offset, offset + size)
                offset += size
            self._state_index = self.DeclareDiscreteState(offset)
            self.DeclarePeriodicDiscreteUpdateEvent(self._T, 0.0, self._update)
            self.torque = self.DeclareVectorOutputPort("torque", n, self._calc_torque,
                                                       {self.discrete_state_ticket(
                                                           self._state_index)})
            self.log = self.DeclareVectorOutputPort("log", 6 * n, self._calc_log,
                                                    {self.discrete_state_ticket(
                                                        self._state_index)})
            self.encoder_position = self.DeclareVectorOutputPort(
                "encoder_position", n, self._calc_encoder,
                {self.discrete_state_ticket(self._state_index)})

            self.velocity_estimate = self.DeclareVectorOutputPort(
                "velocity_estimate", n, self._calc_velocity,
                {self.discrete_state_ticket(self._state_index)})

        # -- helpers ---------------------------------------------------------------
        def _gains(self, context):
            c = self.config
            kp = self.kp_in.Eval(context) if self.kp_in.HasValue(context) else c.kp
            kv = self.kv_in.Eval(context) if self.kv_in.HasValue(context) else c.kv
            ki = self.ki_in.Eval(context) if self.ki_in.HasValue(context) else c.ki
            kv_j, ki_j = joint_side_gains(kv, ki, c.hidden_ki, self._N)
            return np.asarray(kp, float), kv_j, ki_j

        def quantize(self, q):
            if self._resolution is None:
                return np.asarray(q, float)
            return np.round(q / self._resolution) * self._resolution

        # -- the law -----------------------------------------------------------------
        def _update(self, context, discrete_state):
            n, L = self.n, self._layout
            x = context.get_discrete_state(self._state_index).get_value().copy()
            received = np.concatenate([self.q_ref.Eval(context), self.qd_ref.Eval(context),
                                       self.tau_ff.Eval(context)])
            q_hat = self.quantize(self.motor_position.Eval(context))
            if x[L["started"]][0] == 0.0:
                # First sample: fill the delay line and the velocity history so the
                # loop starts at rest instead of seeing a step from zero.
                x[L["refbuf"]] = np.tile(received, self._D + self._d)
                x[L["q_prev"]] = q_hat
                x[L["pipeline"]] = np.tile(received[2 * n:], self._d)
                x[L["started"]] = 1.0
            # Rows k-L..k with L = D + d. The feedback compares q(t_k) with row k-L and
            # the feedforward of row k-D leaves the torque pipeline at k+d: both belong
            # to the same instant of the motion, so a model-exact feedforward meets no
            # feedback fight, and the robot lags the reference by L samples.
            full = np.vstack([x[L["refbuf"]].reshape(self._D + self._d, 3 * n),
                              received[None, :]])
            x[L["refbuf"]] = full[1:].ravel()
            q_ref, qd_ref = full[0, :n], full[0, n:2 * n]
            tau_ff = full[self._d, 2 * n:]
            kp, kv, ki = self._gains(context)
            qd_hat = (q_hat - x[L["q_prev"]]) / self._T
            q_pos = q_hat
            if self._link_joints.any():
                q_pos = np.where(self._link_joints,
                                 self.quantize(self.link_position.Eval(context)), q_hat)
            u = kp * (q_ref - q_pos) + (qd_ref - qd_hat)
            integral = x[L["integral"]] + self._T * u
            tau = kv * u + ki * integral + tau_ff
            saturated = np.abs(tau) > self._tau_max
            # Anti-windup: keep the old integral where the drive saturates.
            integral = np.where(saturated, x[L["integral"]], integral)
            tau = np.clip(tau, -self._tau_max, self._tau_max)
            x[L["q_prev"]] = q_hat
            x[L["integral"]] = integral
            if self._d > 0:
                pipe = x[L["pipeline"]].reshape(self._d, n)
                applied = pipe[0].copy()
                x[L["pipeline"]] = np.vstack([pipe[1:], tau[None, :]]).ravel()
            else:
                applied = tau
            x[L["torque"]] = applied
            x[L["log"]] = np.concatenate([received, q_hat, qd_hat, tau])
            discrete_state.get_mutable_vector(self._state_index).SetFromVector(x)

        def _calc_torque(self, context, output: BasicVector):
            x = context.get_discrete_state(self._state_index).get_value()
            output.SetFromVector(x[self._layout["torque"]])

        def _calc_log(self, context, output: BasicVector):
            x = context.get_discrete_state(self._state_index).get_value()
            output.SetFromVector(x[self._layout["log"]])

        def _calc_encoder(self, context, output: BasicVector):
            x = context.get_discrete_state(self._state_index).get_value()
            output.SetFromVector(x[self._layout["log"]][3 * self.n:4 * self.n])

        def _calc_velocity(self, context, output: BasicVector):
            x = context.get_discrete_state(self._state_index).get_value()
            output.SetFromVector(x[self._layout["log"]][4 * self.n:5 * self.n])

        def initialize(self, context, q0, tau_ff0=None, q_ref0=None):
            """Start at rest at q0, as after ExtCtrl's switch to "obtain": delay line and
            torque pipeline hold the first references (q_ref0, default q0), the encoder
            history holds q0 (the motor encoders)."""
            n, L = self.n, self._layout
            q0 = np.asarray(q0, float)
            tau0 = np.zeros(n) if tau_ff0 is None else np.asarray(tau_ff0, float)
            ref0 = q0 if q_ref0 is None else np.asarray(q_ref0, float)
            x = np.zeros(context.get_discrete_state(self._state_index).size())
            received = np.concatenate([ref0, np.zeros(n), tau0])
            x[L["refbuf"]] = np.tile(received, self._D + self._d)
            x[L["q_prev"]] = self.quantize(q0)
            x[L["pipeline"]] = np.tile(tau0, self._d)
            x[L["torque"]] = tau0
            x[L["log"]] = np.concatenate([received, self.quantize(q0), np.zeros(n), tau0])
            x[L["started"]] = 1.0
            context.get_mutable_discrete_state(self._state_index).SetFromVector(x)

        def integral_state(self, context):
            x = context.get_discrete_state(self._state_index).get_value()
            return x[self._layout["integral"]].copy()

    AxisComputer.__qualname__ = "AxisComputer"  # reads well in rendered diagrams
    return AxisComputer()


LOG_FIELDS = ("q_ref", "qd_ref", "tau_ff", "q", "qd_hat", "tau")  # blocks of the log port

"""The axis computer alone: law, delays, encoder, hidden integrator, stability margin."""

import numpy as np
import pytest

from cornerlab.models.robot_params import default_robot
from cornerlab.systems.axis_computer import (
    ABB_SAMPLE_PERIOD,
    TABLE_2_1_KI,
    TABLE_2_1_KV,
    AxisComputerConfig,
    joint_side_gains,
    loop_gain_margin,
    loop_spectral_radius,
    make_axis_computer,
)

T = ABB_SAMPLE_PERIOD
N = np.array([j.gear_ratio for j in default_robot().joints])
TAU_MAX = np.array([j.torque_limit for j in default_robot().joints])
J = np.array([8.0, 12.0, 3.0, 0.2, 0.2, 0.05])  # joint inertias of a test "robot", kg m^2


def reference_law(cfg, q_ref, qd_ref, tau_ff, steps, inertia=J, disturbance=None):
    """Independent re-implementation: eq 6.2 per joint driving J q'' = tau exactly
    discretized under zero-order hold (the closed-form response of the discrete loop)."""
    n = len(inertia)
    D, d = cfg.reference_delay_samples, cfg.computation_delay_samples
    L = D + d
    kv, ki = joint_side_gains(cfg.kv, cfg.ki, cfg.hidden_ki, N[:n])
    kp = np.asarray(cfg.kp)[:n]
    q, v, q_prev, integ = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    pending = [np.zeros(n)] * d
    out = []
    dist = np.zeros(n) if disturbance is None else disturbance
    for k in range(steps):
        row = max(k - L, 0)
        ff_row = max(k - D, 0)
        qd_hat = (q - q_prev) / cfg.period
        u = kp * (q_ref[row] - q) + (qd_ref[row] - qd_hat)
        integ = integ + cfg.period * u
        tau = np.clip(kv * u + ki * integ + tau_ff[ff_row], -TAU_MAX[:n], TAU_MAX[:n])
        out.append(q.copy())
        pending.append(tau)
        applied = pending.pop(0) + dist
        q_prev = q
        q, v = (q + cfg.period * v + cfg.period**2 / (2 * inertia) * applied,
                v + cfg.period / inertia * applied)
    return np.array(out)


def simulate_with_inertia(cfg, q_ref, qd_ref, tau_ff, steps, inertia=J, disturbance=None):
    """The LeafSystem in a Drake diagram driving continuous double integrators."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import (
        Adder,
        ConstantVectorSource,
        LinearSystem,
        LogVectorOutput,
    )

    from cornerlab.systems.reference_player import make_reference_player

    n = len(inertia)
    builder = DiagramBuilder()
    axis = builder.AddSystem(make_axis_computer(cfg, N[:n], TAU_MAX[:n]))
    player = builder.AddSystem(make_reference_player(cfg.period, q_ref, qd_ref, tau_ff))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, n)), np.zeros((n, n))]])
    B = np.vstack([np.zeros((n, n)), np.diag(1.0 / inertia)])
    C = np.hstack([np.eye(n), np.zeros((n, n))])
    arm = builder.AddSystem(LinearSystem(A, B, C, np.zeros((n, n))))
    total = builder.AddSystem(Adder(2, n))
    dist = builder.AddSystem(ConstantVectorSource(np.zeros(n) if disturbance is None
                                                  else disturbance))
    for port in ("q_ref", "qd_ref", "tau_ff"):
        builder.Connect(player.GetOutputPort(port), axis.GetInputPort(port))
    builder.Connect(axis.torque, total.get_input_port(0))
    builder.Connect(dist.get_output_port(), total.get_input_port(1))
    builder.Connect(total.get_output_port(), arm.get_input_port())
    builder.Connect(arm.get_output_port(), axis.motor_position)
    logger = LogVectorOutput(axis.log, builder, cfg.period)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.get_mutable_integrator().set_target_accuracy(1e-12)
    sim.AdvanceTo(steps * cfg.period)
    # The record stamped t_{k+1} holds sample k (see diagrams/simulate.py).
    data = logger.FindLog(sim.get_context()).data()
    return data[3 * n:4 * n, 1:steps + 1].T


def exact_config(**kw):
    cfg = AxisComputerConfig(encoder_counts_per_rev=0)
    for k, v in kw.items():
        setattr(cfg, k, v)
    return cfg


def test_step_response_matches_closed_form_discrete_cascade():
    # Tolerance 1e-9 rad: both sides are exact up to the integrator's 1e-12 accuracy.
    steps = 400
    cfg = exact_config()
    q_ref = np.zeros((steps, 6))
    q_ref[10:] = [1e-3, -2e-3, 3e-3, 1e-2, -1e-2, 2e-2]  # a step on every joint
    zero = np.zeros_like(q_ref)
    expected = reference_law(cfg, q_ref, zero, zero, steps)
    got = simulate_with_inertia(cfg, q_ref, zero, zero, steps)
    np.testing.assert_allclose(got, expected, atol=1e-9)
    # And the physics: the loop settles on the new reference (integral action).
    np.testing.assert_allclose(got[-1], q_ref[-1], rtol=0.02)
    assert np.all(np.abs(got[:10]) < 1e-15), "nothing moves before the step"


def test_hidden_integrator_acts_with_ki_zero():
    # A constant torque disturbance on a free inertia: with Ki = 0 and no hidden
    # integrator the error settles at tau_d / (Kv' Kp) (closed form of the P-P cascade);
    # with the hidden integrator it is integrated away although Ki = 0.
    steps = 3000  # 12 s
    dist = np.array([5.0, 5.0, 2.0, 0.5, 0.5, 0.2])
    zero = np.zeros((steps, 6))
    pd_only = exact_config(ki=[0.0] * 6, hidden_ki=[0.0] * 6)
    pd_hidden = exact_config(ki=[0.0] * 6)
    q_plain = reference_law(pd_only, zero, zero, zero, steps, disturbance=dist)
    q_hidden = reference_law(pd_hidden, zero, zero, zero, steps, disturbance=dist)
    kv, _ = joint_side_gains(pd_only.kv, pd_only.ki, pd_only.hidden_ki, N)
    e_ss = dist / (kv * np.asarray(pd_only.kp))
    np.testing.assert_allclose(q_plain[-1], e_ss, rtol=1e-3)
    assert np.all(np.abs(q_hidden[-1]) < 0.05 * np.abs(e_ss)), q_hidden[-1] / e_ss
    # The Drake system shows the same (short horizon, 1e-9 rad).
    got = simulate_with_inertia(pd_hidden, zero[:500], zero[:500], zero[:500], 500,
                                disturbance=dist)
    np.testing.assert_allclose(got, q_hidden[:500], atol=1e-9)


def _step_system(cfg, n=6):
    dut = make_axis_computer(cfg, N[:n], TAU_MAX[:n])
    context = dut.CreateDefaultContext()
    return dut, context


def _advance(dut, context, q_ref, qd_ref, tau_ff, q_motor):
    dut.q_ref.FixValue(context, q_ref)
    dut.qd_ref.FixValue(context, qd_ref)
    dut.tau_ff.FixValue(context, tau_ff)
    dut.motor_position.FixValue(context, q_motor)
    new = dut.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(new)


@pytest.mark.parametrize("D,d", [(0, 0), (2, 1), (3, 1), (1, 2)])
def test_delay_is_exactly_n_samples(D, d):
    cfg = exact_config(reference_delay_samples=D, computation_delay_samples=d)
    dut, context = _step_system(cfg)
    zero = np.zeros(6)
    first_change = None
    for k in range(12):
        ref = np.full(6, 1e-3) if k >= 4 else zero
        _advance(dut, context, ref, zero, zero, zero)
        tau = dut.torque.Eval(context)
        if first_change is None and np.any(tau != 0):
            first_change = k
    # The position reference is compared D + d samples late (where the pipelined
    # feedforward has taken the robot) and the resulting torque leaves d samples later.
    assert first_change == 4 + D + 2 * d, f"torque reacts at sample {first_change}"
    # The feedforward path: tau_ff reaches the drive exactly D + d samples late, the
    # lag of measured position behind the reference (thesis sec 4.1.2: 3-4 samples).
    dut, context = _step_system(cfg)
    for k in range(12):
        ff = np.full(6, 1.0) if k >= 4 else zero
        _advance(dut, context, zero, zero, ff, zero)
        if dut.torque.Eval(context)[0] != 0:
            assert k == 4 + D + d
            break


def test_velocity_estimate_is_the_encoder_difference():
    cfg = AxisComputerConfig()  # quantized encoders
    dut, context = _step_system(cfg)
    zero = np.zeros(6)
    resolution = 2 * np.pi / (cfg.encoder_counts_per_rev * N)
    prev = None
    for k in range(20):
        q_true = 1e-3 * k**2 * np.linspace(0.5, 1.5, 6) + 1e-7 * np.sin(k)
        _advance(dut, context, zero, zero, zero, q_true)
        q_hat = dut.encoder_position.Eval(context)
        # Encoders quantize on the motor side: a whole number of counts.
        counts = q_hat / resolution
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
        assert np.all(np.abs(q_hat - q_true) <= resolution / 2 + 1e-15)
        if prev is not None:
            np.testing.assert_allclose(dut.velocity_estimate.Eval(context),
                                       (q_hat - prev) / cfg.period, rtol=0, atol=1e-12)
        prev = q_hat


def test_torque_limit_and_gain_inputs():
    cfg = exact_config(reference_delay_samples=0, computation_delay_samples=0)
    dut, context = _step_system(cfg)
    zero = np.zeros(6)
    _advance(dut, context, np.full(6, 10.0), zero, zero, zero)  # a huge error
    np.testing.assert_allclose(np.abs(dut.torque.Eval(context)), TAU_MAX)
    # Scheduled gains override the configured ones (eq 6.3 schedules Kv, Kp).
    dut, context = _step_system(cfg)
    dut.kp_in.FixValue(context, np.full(6, 100.0))
    dut.kv_in.FixValue(context, np.full(6, 0.01))
    dut.ki_in.FixValue(context, np.zeros(6))
    err = np.full(6, 1e-4)
    _advance(dut, context, err, zero, zero, zero)
    kv, ki = joint_side_gains(np.full(6, 0.01), np.zeros(6), cfg.hidden_ki, N)
    u = 100.0 * err
    np.testing.assert_allclose(dut.torque.Eval(context), kv * u + ki * T * u, rtol=1e-12)


def test_default_gains_are_stable_with_margin_at_square_configurations():
    """The unit interpretation (joint-side Kv' = N Kv) against the literal SI one."""
    from cornerlab.kinematics.dynamics import RobotDynamics

    dyn = RobotDynamics.from_params()
    cfg = AxisComputerConfig()
    for q123 in ([0.0, 1.0592, 0.7031], [0.2, 0.9, 0.8], [0.0, 0.0, 0.0]):
        q = np.array([*q123, 0.0, -1.9, 0.0])
        inertia = np.diag(dyn.mass_matrix(q))
        kv, ki = joint_side_gains(cfg.kv, cfg.ki, cfg.hidden_ki, N)
        for i in range(6):
            r = loop_spectral_radius(inertia[i], T, cfg.kp[i], kv[i], ki[i])
            margin = loop_gain_margin(inertia[i], T, cfg.kp[i], kv[i], ki[i])
            assert r < 1.0, f"joint {i + 1} unstable at q = {q}: spectral radius {r}"
            # 1.5 (3.5 dB) on the wrist joints, far more on joints 1-3.
            assert margin > (5.0 if i < 3 else 1.5), f"joint {i + 1} gain margin {margin}"
        # The literal reading (Kv' = Kv in N m s/rad) is unstable on every joint.
        for i in range(6):
            r_si = loop_spectral_radius(inertia[i], T, cfg.kp[i], TABLE_2_1_KV[i],
                                        TABLE_2_1_KI[i])
            assert r_si > 1.0


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError, match="kv has 3 entries for 6 joints"):
        make_axis_computer(AxisComputerConfig(kv=[1.0, 1.0, 1.0]), N, TAU_MAX)
    with pytest.raises(ValueError, match="delays"):
        make_axis_computer(AxisComputerConfig(reference_delay_samples=-1), N, TAU_MAX)


def test_gain_margin_finds_the_crossing_in_closed_form():
    from cornerlab.systems.axis_computer import gain_margin

    # radius(f) = 0.4 f crosses 1 at f = 2.5; radius(f) = 0.99 + 0.001 (f - 1)^2 at 1 + sqrt(10).
    assert gain_margin(lambda f: 0.4 * f) == pytest.approx(2.5, rel=1e-10)
    assert gain_margin(lambda f: 0.99 + 1e-3 * (f - 1) ** 2) == pytest.approx(
        1 + np.sqrt(10), rel=1e-10)
    assert gain_margin(lambda f: 1.2 * f) == 0.0  # unstable as it is
    assert gain_margin(lambda f: 0.0 * f, factor_max=50.0) == 50.0  # never unstable


def test_loop_gain_margin_puts_the_loop_on_the_unit_circle():
    # Joint 1 of the IRB 1600 with Table 2.1's gains: at the margin the spectral radius is 1.
    cfg = AxisComputerConfig()
    kv, ki = joint_side_gains(cfg.kv, cfg.ki, cfg.hidden_ki, N)
    margin = loop_gain_margin(J[0], T, cfg.kp[0], kv[0], ki[0])
    assert margin > 1
    assert loop_spectral_radius(J[0], T, cfg.kp[0], margin * kv[0], margin * ki[0]) == \
        pytest.approx(1.0, abs=1e-9)


def test_drive_law_step_is_eq_6_2_with_anti_windup():
    from cornerlab.systems.axis_computer import drive_law_step, velocity_demand

    kp, kv, ki = np.array([20.0, 20.0]), np.array([100.0, 100.0]), np.array([50.0, 50.0])
    q_ref, qd_ref = np.array([0.01, 0.5]), np.array([0.1, 0.0])
    q, qd = np.zeros(2), np.array([0.05, 0.0])
    u = velocity_demand(kp, q_ref, qd_ref, q, qd)
    assert np.allclose(u, [20 * 0.01 + 0.05, 20 * 0.5])
    tau, integral = drive_law_step(kp, q_ref, qd_ref, q, qd, np.array([1e-3, 1e-3]), T, kv, ki,
                                   np.array([1.0, 1.0]), np.array([500.0, 500.0]))
    i0 = 1e-3 + T * u[0]
    assert tau[0] == pytest.approx(100 * u[0] + 50 * i0 + 1.0, rel=1e-14)
    assert integral[0] == pytest.approx(i0, rel=1e-14)
    # Joint 2 asks 1000+ N m: clipped to the limit and its integral frozen.
    assert tau[1] == 500.0 and integral[1] == 1e-3


def test_drive_law_step_joint_by_joint_equals_numpy_elementwise_to_the_bit():
    """The law runs joint by joint in Python floats; numpy's elementwise arithmetic in
    the same order gives the same bits, saturated (both signs) or not."""
    from cornerlab.systems.axis_computer import drive_law_step

    rng = np.random.default_rng(7)
    m = 4000
    kp, q_ref, qd_ref, q, qd = (rng.uniform(-1, 1, m) * s for s in (30, 1, 3, 1, 3))
    integral_prev, kv, ki = rng.normal(0, 1e-2, m), rng.uniform(1, 300, m), rng.uniform(0, 900, m)
    tau_ff, limit = rng.normal(0, 50, m), rng.uniform(20, 400, m)
    tau, integral = drive_law_step(kp, q_ref, qd_ref, q, qd, integral_prev, T, kv, ki, tau_ff,
                                   limit)
    u = kp * (q_ref - q) + (qd_ref - qd)
    i_now = integral_prev + T * u
    t = kv * u + ki * i_now + tau_ff
    saturated = np.abs(t) > limit
    assert 0.1 < saturated.mean() < 0.9 and (t[saturated] < 0).any() and (t[saturated] > 0).any()
    assert np.array_equal(tau, np.clip(t, -limit, limit))
    assert np.array_equal(integral, np.where(saturated, integral_prev, i_now))


def test_the_running_system_does_not_read_the_callers_config():
    cfg = exact_config(reference_delay_samples=0, computation_delay_samples=0)
    dut, context = _step_system(cfg)
    cfg.kv[0] = 1000.0  # the caller edits its config after building
    cfg.link_position_feedback.append(1)
    assert dut.config.kv[0] == exact_config().kv[0]
    assert dut.config.link_position_feedback == []
    zero = np.zeros(6)
    ref = np.full(6, 1e-3)
    _advance(dut, context, ref, zero, zero, zero)
    kv, ki = joint_side_gains(exact_config().kv, exact_config().ki, exact_config().hidden_ki, N)
    u = np.asarray(exact_config().kp) * ref
    expected = kv * u + ki * T * u  # no delays: this sample's command
    log = dut.log.Eval(context)
    assert np.allclose(log[30:36], expected, rtol=1e-12)


def test_initialization_event_starts_the_loop_at_rest():
    """In a Simulator the delay line fills with the first inputs (no step from zero)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    q0 = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -0.4])
    tau0 = np.array([1.0, -2.0, 3.0, 0.0, 0.5, 0.1])
    builder = DiagramBuilder()
    axis = builder.AddSystem(make_axis_computer(exact_config(), N, TAU_MAX))
    for port, value in (("q_ref", q0), ("qd_ref", np.zeros(6)), ("tau_ff", tau0),
                        ("motor_position", q0)):
        source = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(source.get_output_port(), axis.GetInputPort(port))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    context = axis.GetMyContextFromRoot(simulator.get_context())
    assert np.allclose(axis.torque.Eval(context), tau0, atol=0)
    simulator.AdvanceTo(20 * T)
    # At rest where it stands: no feedback torque, only the feedforward, at every sample.
    assert np.allclose(axis.torque.Eval(context), tau0, atol=1e-9)
    assert np.allclose(axis.integral_state(context), 0.0, atol=1e-12)


def test_two_mass_loop_becomes_the_rigid_loop_for_a_stiff_gear():
    """A gear 1e4x stiffer than the lab's leaves the rigid inertia J_m + J_l: same spectral
    radius; the lab's 1e5 N m/rad gear makes the nominal orbital gains unstable."""
    from cornerlab.systems.axis_computer import two_mass_loop_matrix

    T, jm, jl = ABB_SAMPLE_PERIOD, 2.88, 19.6
    kv, ki = (jm + jl) * 60.0, 216.0
    stiff = two_mass_loop_matrix(jm, jl, 1e9, 2 * 0.1 * np.sqrt(1e9 * jm), T, 15.0, kv, ki)
    assert np.max(np.abs(np.linalg.eigvals(stiff))) == pytest.approx(
        loop_spectral_radius(jm + jl, T, 15.0, kv, ki), rel=1e-9)
    lab = two_mass_loop_matrix(jm, jl, 1e5, 2 * 0.1 * np.sqrt(1e5 * jm), T, 15.0, kv, ki)
    assert np.max(np.abs(np.linalg.eigvals(lab))) > 1.0

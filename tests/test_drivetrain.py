"""Drivetrain (elastic gear with backlash) and static torque: closed forms, alone and on the
IRB 1600 plant."""

import numpy as np
import pytest

from cornerlab.models.effects import StaticTorqueParams, TransmissionParams
from cornerlab.models.robot_params import default_robot
from cornerlab.systems.axis_computer import ABB_SAMPLE_PERIOD
from cornerlab.systems.drivetrain import (
    DEFAULT_MOTOR_DAMPING_RATIO,
    DEFAULT_STIFFNESS,
    MAX_OMEGA_H,
    STIFFEST_GEAR_CAP,
    STIFFEST_MARGIN,
    connect_drivetrain,
    link_side_params,
    make_drivetrain,
)
from cornerlab.systems.static_torque import make_static_torque, static_torque

H = ABB_SAMPLE_PERIOD / 4  # the station's plant step, 1.008 ms
N_JOINTS = 6
PARAMS = default_robot()
J_M = np.array([j.gear_ratio**2 * j.rotor_inertia for j in PARAMS.joints])  # joint side


# -- the drivetrain alone --------------------------------------------------------------------
def _alone(transmissions, q=None, v=None, tau=None, sampled=False):
    # sampled=False: the discrete-update variant (same step), so that
    # EvalUniquePeriodicDiscreteUpdate steps it; test_both_event_kinds_step_alike checks
    # that the default (unrestricted-update) variant steps identically.
    dut = make_drivetrain(PARAMS, transmissions, H, plant_has_sampled_output_ports=sampled)
    context = dut.CreateDefaultContext()
    q = np.zeros(N_JOINTS) if q is None else np.asarray(q, float)
    v = np.zeros(N_JOINTS) if v is None else np.asarray(v, float)
    dut.robot_state.FixValue(context, np.concatenate([q, v]))
    dut.torque_command.FixValue(context, np.zeros(N_JOINTS) if tau is None else tau)
    return dut, context


def _step(dut, context, steps):
    for _ in range(steps):
        update = dut.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(update.get_vector().CopyToVector())
    return context.get_discrete_state_vector().CopyToVector()


def test_defaults_and_stability_figures():
    dut = make_drivetrain(PARAMS, [TransmissionParams(joint=j, backlash=1e-3) for j in (1, 2, 3)],
                          H)
    for r in dut.resolved:
        j_m = J_M[r.joint - 1]
        assert r.stiffness == DEFAULT_STIFFNESS
        # damping 0 -> damping ratio 0.1 of the motor on the spring (definition, exact).
        assert r.damping == pytest.approx(2 * DEFAULT_MOTOR_DAMPING_RATIO
                                          * np.sqrt(DEFAULT_STIFFNESS * j_m), rel=1e-12)
        assert r.motor_inertia == pytest.approx(j_m, rel=1e-12)
        assert r.motor_omega_h == pytest.approx(H * np.sqrt(r.stiffness / j_m), rel=1e-12)
        assert max(r.motor_omega_h, r.link_omega_h) <= MAX_OMEGA_H
    # The lightest link side of joints 1-3 is joint 3's forearm (< 1 kg m^2 with joint 2 free).
    assert dut.resolved[2].link_inertia_min < 1.0


def test_stiffest_gear_is_its_joints_stability_limit_times_the_margin():
    """A `stiffest` gear (a dead zone on a joint otherwise rigid): stiffness =
    min(cap, margin (MAX_OMEGA_H / h)^2 min(J_m, J_link_min)) from its own figures, so
    omega h = sqrt(margin) MAX_OMEGA_H on the limiting side unless capped; it stays
    stable with all of joints 1-3 geared that way."""
    dut = make_drivetrain(PARAMS, [TransmissionParams(joint=j, backlash=1e-3, stiffest=True)
                                   for j in (1, 2, 3)], H)
    for r in dut.resolved:
        limit = (MAX_OMEGA_H / H) ** 2 * min(r.motor_inertia, r.link_inertia_min)
        assert r.stiffness == pytest.approx(min(STIFFEST_GEAR_CAP, STIFFEST_MARGIN * limit),
                                            rel=1e-12)
        assert max(r.motor_omega_h, r.link_omega_h) <= np.sqrt(STIFFEST_MARGIN) * MAX_OMEGA_H \
            + 1e-12
    # Stiffer than the default gear on axes 1 and 2 (heavy links behind them).
    assert all(r.stiffness > DEFAULT_STIFFNESS for r in dut.resolved[:2])
    with pytest.raises(ValueError, match="stiffest and stiffness"):
        make_drivetrain(PARAMS, [TransmissionParams(joint=1, stiffness=1e5, stiffest=True)], H)



def test_a_stiffest_gears_own_margin_replaces_the_default_and_is_checked():
    """stiffest_margin m: stiffness = min(cap, m (MAX_OMEGA_H / h)^2 min(J_m, J_link_min)),
    resolved for the model at hand: with lighter outer links joint 1's link side is
    lighter, its limit drops and so does the gear at the same margin."""
    gear = TransmissionParams(joint=1, backlash=1e-3, stiffest=True, stiffest_margin=0.95)
    alone = make_drivetrain(PARAMS, [gear], H).resolved[0]
    limit = (MAX_OMEGA_H / H) ** 2 * min(alone.motor_inertia, alone.link_inertia_min)
    assert alone.stiffness == pytest.approx(min(STIFFEST_GEAR_CAP, 0.95 * limit), rel=1e-12)
    assert alone.stiffness == STIFFEST_GEAR_CAP  # axis 1 of the IRB 1600: capped (7.1e5)
    light = PARAMS.copy()
    for link in light.links[1:]:
        link.mass *= 0.2
        link.inertia = [0.2 * x for x in link.inertia]
    lighter = make_drivetrain(light, [gear], H).resolved[0]
    limit_light = (MAX_OMEGA_H / H) ** 2 * min(lighter.motor_inertia, lighter.link_inertia_min)
    assert 0.95 * limit_light < STIFFEST_GEAR_CAP
    assert lighter.stiffness == pytest.approx(0.95 * limit_light, rel=1e-12)
    assert max(lighter.motor_omega_h, lighter.link_omega_h) == pytest.approx(
        np.sqrt(0.95) * MAX_OMEGA_H, rel=1e-12)
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="joint 1: stiffest_margin must be in"):
            make_drivetrain(PARAMS, [TransmissionParams(
                joint=1, backlash=1e-3, stiffest=True, stiffest_margin=bad)], H)

@pytest.mark.parametrize("transmission, words", [
    (TransmissionParams(joint=6, backlash=1e-3), "joint 6"),  # 2e-4 kg m^2 flange on 1e5
    (TransmissionParams(joint=3, stiffness=1e6), "joint 3"),
    (TransmissionParams(joint=3, stiffness=2e4, damping=5e3), "unstable"),  # damping too big
    (TransmissionParams(joint=7), "joint 7"),
    (TransmissionParams(joint=2, backlash=-1e-3), "backlash"),
])
def test_refuses_unstable_or_invalid(transmission, words):
    with pytest.raises(ValueError, match=words):
        make_drivetrain(PARAMS, [transmission], H)


def test_refuses_missing_motor_inertia_and_duplicates():
    tr = [TransmissionParams(joint=3, stiffness=2e4)]
    with pytest.raises(ValueError, match="rotor_inertia"):
        make_drivetrain(link_side_params(PARAMS, tr), tr, H)
    with pytest.raises(ValueError, match="twice"):
        make_drivetrain(PARAMS, tr + tr, H)


def test_constant_torque_against_fixed_link_settles_at_deflection():
    k, b, tau = 3e4, 2e-3, 40.0
    q = np.array([0.1, 0.2, -0.3, 0.0, 0.4, 0.0])
    command = np.zeros(N_JOINTS)
    command[2] = tau
    dut, context = _alone([TransmissionParams(joint=3, stiffness=k, backlash=b)], q=q, tau=command)
    dut.initialize(context, q)
    # Default damping (zeta 0.1 on the fixed link): the error decays as exp(-zeta w t),
    # w h = 0.15, 3000 steps -> e^-45: settled to rounding.
    theta, omega = _step(dut, context, 3000)
    assert theta - q[2] == pytest.approx(tau / k + b / 2, rel=1e-9), "deflection tau/k + b/2"
    assert omega == pytest.approx(0.0, abs=1e-9)
    force = dut.generalized_force.Eval(context)
    assert force[2] == pytest.approx(tau, rel=1e-9) and np.all(np.delete(force, 2) == 0)


def test_dead_zone_transmits_nothing_and_motor_accelerates_freely():
    b, tau = 4e-3, 10.0
    q = np.array([0.0, 0.0, -0.2, 0.0, 0.0, 0.0])
    v = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    command = np.zeros(N_JOINTS)
    command[2] = tau
    dut, context = _alone([TransmissionParams(joint=3, backlash=b)], q=q, v=v, tau=command)
    # Inside the dead zone with a relative velocity: no spring, no damper (exact zero).
    dut.set_motor_state(context, q[2] + 0.4 * b, 0.0)
    assert np.all(dut.generalized_force.Eval(context) == 0.0)
    # From the centre at the link's speed the motor gains tau/J_m per second: after j
    # semi-implicit Euler steps omega = v + j h a, theta = theta0 + j h v + h^2 a j(j+1)/2
    # (exact for the scheme; the link input is held, so the gap closes at a only).
    theta0 = q[2]
    dut.set_motor_state(context, theta0, v[2])
    a = tau / J_M[2]
    for j in range(1, 6):
        theta, omega = _step(dut, context, 1)
        assert omega == pytest.approx(v[2] + j * H * a, rel=1e-12)
        assert theta == pytest.approx(theta0 + j * H * v[2] + H**2 * a * j * (j + 1) / 2,
                                      rel=1e-12)
        assert abs(theta - q[2]) < b / 2  # still in the dead zone (the closed form holds)


def test_teeth_push_but_never_pull():
    from cornerlab.systems.drivetrain import transmission_torque

    # Engaged by 1e-5 rad but separating fast: spring 1 N m, damper -50 N m.
    # With backlash the contact force stops at 0; a backlash-free shaft pulls.
    k, d = 1e5, 100.0
    assert transmission_torque(1e-3 + 1e-5, -0.5, k, d, 2e-3) == 0.0
    assert transmission_torque(-1e-3 - 1e-5, 0.5, k, d, 2e-3) == 0.0
    assert transmission_torque(1e-5, -0.5, k, d, 0.0) == pytest.approx(1.0 - 50.0, rel=1e-12)
    assert transmission_torque(1e-3 + 1e-5, 0.1, k, d, 2e-3) == pytest.approx(11.0, rel=1e-12)


def test_the_systems_scalar_law_is_the_array_law_bit_for_bit():
    """gear_torques (what the system steps with, in Python floats) against
    transmission_torque (numpy) on 2000 random deflections spanning the dead zone, with and
    without backlash, and on the edges: x = 0, x = +-b/2 exactly (in the dead zone: not
    engaged), separating teeth."""
    from cornerlab.systems.drivetrain import gear_torques, transmission_torque

    rng = np.random.default_rng(5)
    for b in (0.0, 1e-3):
        k, d = 3e4, 40.0
        x = np.concatenate([rng.uniform(-3e-3, 3e-3, 2000), [0.0, 0.5 * b, -0.5 * b]])
        xdot = np.concatenate([rng.normal(0.0, 0.5, 2000), [0.3, -0.2, 0.2]])
        expected = transmission_torque(x, xdot, k, d, b)
        # As the system reads them: motor state [theta_m; omega_m], plant state [q; v],
        # one gear on joint 2 of three (q = 0.1, v = -0.3 there).
        q, v = 0.1, -0.3
        got = [gear_torques([(1, k, d, b)], [q + xi, v + xdi],
                            [0.0, q, 0.0, 0.0, v, 0.0], 1, 3)[0]
               for xi, xdi in zip(x, xdot, strict=True)]
        # (q + x) - q is not always x in floating point: compare on what the system sees.
        seen_x = (q + x) - q
        seen_xdot = (v + xdot) - v
        np.testing.assert_array_equal(got, transmission_torque(seen_x, seen_xdot, k, d, b))
        assert np.allclose(got, expected, rtol=1e-9, atol=1e-9 * k * 3e-3)


def test_rigid_joints_pass_through_and_report_q():
    q = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6])
    command = np.array([11.0, -22.0, 33.0, -4.0, 5.0, -6.0])
    dut, context = _alone([TransmissionParams(joint=2, stiffness=5e4, backlash=1e-3)], q=q,
                          tau=command)
    tau0 = np.array([0.0, 120.0, 0.0, 0.0, 0.0, 0.0])
    dut.initialize(context, q, tau0)
    actuation = dut.actuation.Eval(context)
    assert np.array_equal(np.delete(actuation, 1), np.delete(command, 1)) and actuation[1] == 0
    motor = dut.motor_position.Eval(context)
    assert np.array_equal(np.delete(motor, 1), np.delete(q, 1))
    # Pre-loaded: theta_m = q + tau0/k + b/2 carries exactly tau0 (equilibrium at rest).
    assert motor[1] == pytest.approx(q[1] + 120.0 / 5e4 + 0.5e-3, rel=1e-12)
    assert dut.generalized_force.Eval(context)[1] == pytest.approx(120.0, rel=1e-12)


def test_both_event_kinds_step_alike():
    from pydrake.systems.analysis import Simulator

    q = np.array([0.0, 0.1, -0.2, 0.0, 0.0, 0.0])
    command = np.array([0.0, 30.0, -20.0, 0.0, 0.0, 0.0])
    tr = [TransmissionParams(joint=2, stiffness=4e4, backlash=1e-3),
          TransmissionParams(joint=3, stiffness=2e4, damping=3.0, backlash=5e-4)]
    paths = []
    for sampled in (False, True):
        dut, context = _alone(tr, q=q, tau=command, sampled=sampled)
        dut.initialize(context, q, np.array([0.0, -10.0, 5.0, 0.0, 0.0, 0.0]))
        simulator = Simulator(dut, context)
        path = []
        for j in range(1, 40):
            simulator.AdvanceTo(j * H)
            path.append(dut.motor_state.Eval(context).copy())
        paths.append(np.array(path))
    assert np.abs(paths[0][-1] - paths[0][0]).max() > 1e-4  # it did move
    np.testing.assert_array_equal(paths[0], paths[1])  # same arithmetic, bit for bit


# -- on the IRB 1600 plant (gravity off) ----------------------------------------------------
Q0 = np.array([0.0, 0.3, -0.3, 0.0, 0.5, 0.0])


def _robot_diagram(transmissions, sampled=True):
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from cornerlab.models.robot_plant import add_robot

    params = PARAMS.copy()
    params.gravity = 0.0
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", MultibodyPlant(H))
    plant.SetUseSampledOutputPorts(sampled)
    add_robot(plant, link_side_params(params, transmissions))
    plant.Finalize()
    drivetrain = builder.AddSystem(make_drivetrain(params, transmissions, H,
                                                   plant_has_sampled_output_ports=sampled))
    force = connect_drivetrain(builder, plant, drivetrain)
    builder.Connect(force, plant.get_applied_generalized_force_input_port())
    command = builder.ExportInput(drivetrain.torque_command, "torque_command")
    logs = {"state": LogVectorOutput(plant.get_state_output_port(), builder, H),
            "motor": LogVectorOutput(drivetrain.motor_state, builder, H),
            "force": LogVectorOutput(drivetrain.generalized_force, builder, H)}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, Q0)
    link_compliance = np.linalg.inv(plant.CalcMassMatrix(plant_context))

    def read(name):
        log = logs[name].FindLog(context)
        return log.sample_times(), log.data()

    return (simulator, diagram.get_input_port(command), plant, drivetrain, link_compliance,
            read)


def _crossings(t, y):
    """Times where y changes sign (linear interpolation)."""
    s = np.flatnonzero(np.sign(y[1:]) != np.sign(y[:-1]))
    return t[s] - y[s] * (t[s + 1] - t[s]) / (y[s + 1] - y[s])


def test_elastic_joint_oscillates_at_two_inertia_frequency():
    k, d, tau = 2e4, 5.0, 5.0
    sim, command, plant, drivetrain, w, read = _robot_diagram(
        [TransmissionParams(joint=3, stiffness=k, damping=d)])
    context = sim.get_mutable_context()
    drivetrain.initialize(drivetrain.GetMyMutableContextFromRoot(context), Q0)
    step = np.zeros(N_JOINTS)
    step[2] = tau
    command.FixValue(context, step)
    sim.AdvanceTo(0.3)
    t, state = read("state")
    _, motor = read("motor")
    # Relative coordinate x = theta_m - q3: x'' + d G x' + k G x = tau/J_m with
    # G = 1/J_m + 1/J_link, J_link = 1/(M^-1)_33 (the other joints are free).
    g = 1 / J_M[2] + w[2, 2]
    omega = np.sqrt(k * g)
    sigma = d * g / 2
    omega_d = np.sqrt(omega**2 - sigma**2)
    xdot = motor[1] - state[6 + 2]
    # Zero crossings of x' (its mean is the slow drift of the Coriolis load, ~6 % of the
    # amplitude): an even number of half periods cancels that bias.
    tc = _crossings(t, xdot)
    tc = tc[: 1 + 2 * ((len(tc) - 1) // 2)]
    assert len(tc) >= 9
    period = 2 * (tc[-1] - tc[0]) / (len(tc) - 1)
    assert period == pytest.approx(2 * np.pi / omega, rel=0.03), "period within 3 %"
    # Damping: |x'| peaks decay as exp(-sigma t), sigma = d G / 2 (within 10 %).
    peaks = [np.max(np.abs(xdot[(t > a) & (t < b)])) for a, b in zip(tc[:-1], tc[1:],
                                                                      strict=True)]
    mids = 0.5 * (tc[:-1] + tc[1:])
    slope = np.polyfit(mids, np.log(peaks), 1)[0]
    assert -slope == pytest.approx(sigma, rel=0.10), "decay rate d G / 2 within 10 %"
    assert omega_d / omega > 0.999  # light damping: the undamped frequency is the target


def _mechanical_energy(plant, k, t, state, motor):
    """Links (with the rigid joints' reflected rotor inertia: 1/2 v' M v, which
    CalcKineticEnergy would miss), joint 3's motor and its spring."""
    context = plant.CreateDefaultContext()
    energy = []
    for i in range(len(t)):
        plant.SetPositionsAndVelocities(context, state[:, i])
        v = state[N_JOINTS:, i]
        x = motor[0, i] - state[2, i]
        energy.append(0.5 * v @ plant.CalcMassMatrix(context) @ v
                      + 0.5 * J_M[2] * motor[1, i] ** 2 + 0.5 * k * x**2)
    return np.array(energy)


@pytest.mark.parametrize("damping, sampled", [(1e-9, True), (1e-9, False), (5.0, True)])
def test_free_vibration_energy_decays_with_damping(damping, sampled):
    k, tau0 = 2e4, 20.0
    sim, command, plant, drivetrain, w, read = _robot_diagram(
        [TransmissionParams(joint=3, stiffness=k, damping=damping)], sampled=sampled)
    context = sim.get_mutable_context()
    preload = np.zeros(N_JOINTS)
    preload[2] = tau0
    # A pre-loaded gear, released with no motor torque: no external work.
    drivetrain.initialize(drivetrain.GetMyMutableContextFromRoot(context), Q0, preload)
    command.FixValue(context, np.zeros(N_JOINTS))
    g = 1 / J_M[2] + w[2, 2]
    period = 2 * np.pi / np.sqrt(k * g)
    sim.AdvanceTo(8.5 * period)
    t, state = read("state")
    _, motor = read("motor")
    energy = _mechanical_energy(plant, k, t, state, motor)
    assert energy[0] == pytest.approx(0.5 * tau0**2 / k, rel=1e-12)
    # Average over one period (the explicit scheme's sampled energy wobbles by ~omega h/2
    # within a period; its average does not drift): first and last period.
    first = np.mean(energy[t < period])
    last = np.mean(energy[t > t[-1] - period])
    elapsed = t[-1] - period
    sigma = damping * g / 2
    ratio = last / first
    if damping > 1:
        assert ratio == pytest.approx(np.exp(-2 * sigma * elapsed), rel=0.10), (
            "energy decays as exp(-d G t) within 10 %")
        assert ratio < 0.5
    else:
        # Undamped, the explicit scheme conserves energy (symplectic): within 2 %. A
        # drivetrain stepping in the wrong event kind for the plant loses ~70 % here.
        assert ratio == pytest.approx(1.0, rel=0.02), "undamped: energy conserved within 2 %"


def test_backlash_dead_time_after_torque_reversal():
    b, tau = 2e-3, 5.0
    sim, command, plant, drivetrain, w, read = _robot_diagram(
        [TransmissionParams(joint=3, backlash=b)])
    context = sim.get_mutable_context()
    # Motor touching the link's tooth (no load), both at rest; push, then reverse.
    drivetrain.set_motor_state(drivetrain.GetMyMutableContextFromRoot(context), Q0[2] + b / 2,
                               0.0)
    push = np.zeros(N_JOINTS)
    push[2] = tau
    command.FixValue(context, push)
    reversal_step = 150
    sim.AdvanceTo(reversal_step * H)
    command.FixValue(context, -push)
    sim.AdvanceTo((reversal_step + 80) * H)
    t, force = read("force")
    tau_link = force[2]
    t_rev = reversal_step * H
    assert np.all(tau_link[(t > 0.5 * t_rev) & (t <= t_rev)] > 0), "pushing before the reversal"
    after = t > t_rev + 0.5 * H
    t_react = t[after][np.argmax(tau_link[after] < 0)]
    dead_time = t_react - t_rev
    expected = np.sqrt(2 * b * J_M[2] / tau)  # crossing the gap b at tau / J_m
    assert dead_time == pytest.approx(expected, rel=0.10), "dead time within 10 %"
    gap = after & (t < t_react)
    assert np.all(tau_link[gap][5:] == 0.0), "nothing transmitted while crossing the gap"


# -- static torque ---------------------------------------------------------------------------
BALANCER = [StaticTorqueParams(joint=2, sin_amplitude=150.0, cos_amplitude=-20.0, offset=5.0),
            StaticTorqueParams(joint=2, offset=-1.0),
            StaticTorqueParams(joint=3, cos_amplitude=12.0)]


@pytest.mark.parametrize("q", [np.zeros(6), np.array([0.3, np.pi / 2, -np.pi / 3, 1, 0, 2]),
                               np.array([-1.0, -0.7, 0.5, 0.0, 0.2, -0.1])])
def test_static_torque_closed_form_and_system(q):
    tau = static_torque(BALANCER, q, N_JOINTS)
    expected = np.zeros(N_JOINTS)
    expected[1] = 150.0 * np.sin(q[1]) - 20.0 * np.cos(q[1]) + 4.0
    expected[2] = 12.0 * np.cos(q[2])
    np.testing.assert_allclose(tau, expected, rtol=1e-14, atol=1e-12)
    dut = make_static_torque(N_JOINTS, BALANCER)
    context = dut.CreateDefaultContext()
    dut.robot_state.FixValue(context, np.concatenate([q, np.ones(N_JOINTS)]))
    np.testing.assert_array_equal(dut.generalized_force.Eval(context), tau)


def test_static_torque_effect_feeds_the_plant_state():
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import DiagramBuilder

    from cornerlab.models.robot_plant import add_robot
    from cornerlab.systems.static_torque import static_torque_effect

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(H))
    robot = add_robot(plant, PARAMS.copy())
    plant.Finalize()
    port = static_torque_effect(BALANCER)(builder, plant, robot)
    builder.ExportOutput(port, "force")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    q = np.array([0.2, 0.9, -0.4, 0.0, 0.3, 0.0])
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q)
    np.testing.assert_array_equal(diagram.GetOutputPort("force").Eval(context),
                                  static_torque(BALANCER, q, N_JOINTS))


def test_static_torque_refuses_bad_joint():
    with pytest.raises(ValueError, match="joint 0"):
        static_torque([StaticTorqueParams(joint=0)], np.zeros(6), 6)

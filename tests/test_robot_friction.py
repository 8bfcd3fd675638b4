"""The robot's friction (systems/robot_friction.py) against its closed form, and its wiring."""

import copy

import numpy as np
import pytest

from cornerlab.models.robot_params import JointFriction, default_robot
from cornerlab.systems.robot_friction import (
    friction_torque,
    joint_friction_torque,
    make_robot_friction,
    presliding_friction_torque,
)

F = JointFriction(coulomb_pos=1.2, coulomb_neg=0.9, static_pos=1.6, static_neg=1.3,
                  stribeck_velocity_pos=0.1, stribeck_velocity_neg=0.15, viscous_pos=2.0,
                  viscous_neg=1.5, smoothing_velocity=0.005)


def branch(v, fc, fs, vs, b):
    """One direction's formula far from zero velocity, where tanh(v / v_eps) = +-1."""
    return np.sign(v) * (fc + (fs - fc) * np.exp(-(v / vs) ** 2)) + b * v


def test_far_from_zero_each_direction_follows_its_own_branch():
    # |v| >= 0.1 = 20 v_eps: tanh = 1 - 4e-18, so the closed form holds to 1e-12 N m.
    v = np.array([0.1, 0.3, 0.9])
    assert np.allclose(joint_friction_torque(F, v), branch(v, 1.2, 1.6, 0.1, 2.0), atol=1e-12)
    assert np.allclose(joint_friction_torque(F, -v), branch(-v, 0.9, 1.3, 0.15, 1.5), atol=1e-12)


def test_direction_dependent_and_stribeck_bump():
    v = np.array([0.05, 0.3, 0.9])
    pos, neg = joint_friction_torque(F, v), joint_friction_torque(F, -v)
    assert np.all(pos > 0) and np.all(neg < 0)
    assert np.all(np.abs(pos + neg) > 0.1)  # not odd: the + side is stronger by > 0.1 N m
    # Stribeck: friction falls from the static level before viscous friction takes over.
    assert joint_friction_torque(F, 0.03) > joint_friction_torque(F, 0.2)
    assert joint_friction_torque(F, 0.2) < joint_friction_torque(F, 0.9)


def test_smooth_through_zero():
    # tau(0) = 0 exactly. Slope at 0: w'(0) (f+(0) - f-(0)) = 0 since both branches are 0
    # there, and w(0) = 1/2, f_s'(0) = Fs_s / v_eps + b_s, so
    # tau'(0) = (Fs+ + Fs-) / (2 v_eps) + (b+ + b-) / 2 (central difference, rel 1e-5).
    assert joint_friction_torque(F, 0.0) == 0.0
    h = 1e-7
    slope = (joint_friction_torque(F, h) - joint_friction_torque(F, -h)) / (2 * h)
    expected = (1.6 + 1.3) / (2 * 0.005) + (2.0 + 1.5) / 2
    assert slope == pytest.approx(expected, rel=1e-5)
    # No jump anywhere: on a fine grid every increment stays within 10 % of tau'(0) dv
    # (the blend of the unequal branches steepens the curve slightly beside 0).
    v = np.linspace(-0.05, 0.05, 200001)
    tau = joint_friction_torque(F, v)
    assert np.max(np.abs(np.diff(tau))) < 1.1 * expected * (v[1] - v[0])


def test_vectorized_over_joints_matches_per_joint():
    robot = default_robot()
    v = np.array([[0.2, -0.1, 0.0, 0.5, -0.5, 0.01]])
    per_joint = [joint_friction_torque(f, v[0, i]) for i, f in enumerate(robot.friction)]
    assert np.allclose(friction_torque(robot.friction, v)[0], per_joint, atol=1e-15)
    with pytest.raises(ValueError, match="6 joints"):
        friction_torque(robot.friction, np.zeros(5))


def test_leaf_system_outputs_minus_friction():
    robot = default_robot()
    system = make_robot_friction(robot.friction, list(range(6)), 12)
    context = system.CreateDefaultContext()
    v = np.array([0.3, -0.2, 0.05, 0.0, 1.0, -1.0])
    system.robot_state.FixValue(context, np.concatenate([np.zeros(6), v]))
    out = system.generalized_force.Eval(context)
    assert np.allclose(out, -friction_torque(robot.friction, v), atol=1e-15)


def test_nominal_robot_has_friction_and_the_station_adds_it():
    from cornerlab.diagrams.station import build_station

    robot = default_robot()
    assert len(robot.friction) == 6
    station = build_station(robot)
    assert station.diagram.HasSubsystemNamed("robot_friction")
    frictionless = copy.deepcopy(robot)
    frictionless.friction = []
    station = build_station(frictionless)
    assert not station.diagram.HasSubsystemNamed("robot_friction")


def test_validation_names_the_joint():
    robot = default_robot()
    bad = copy.deepcopy(robot)
    bad.friction[1].coulomb_neg = -0.1
    with pytest.raises(ValueError, match=r"joint 2 \(joint_2\) friction: coulomb_neg"):
        bad.validate()
    bad = copy.deepcopy(robot)
    bad.friction[4].smoothing_velocity = 0.0
    with pytest.raises(ValueError, match=r"joint 5 .*smoothing_velocity"):
        bad.validate()
    bad = copy.deepcopy(robot)
    bad.friction = bad.friction[:3]
    with pytest.raises(ValueError, match="3 entries for 6 joints"):
        bad.validate()


# ---------------------------------------------------------------------------------------
# pre-sliding (JointFriction.presliding_displacement)
# ---------------------------------------------------------------------------------------
H = 0.001008  # the station's plant step (s)


def _presliding_system(x_p, joint=2):
    robot = default_robot()
    robot.friction[joint].presliding_displacement = x_p
    return robot, make_robot_friction(robot.friction, list(range(6)), 12, H)


def _step(system, context, v):
    """One plant step at joint velocities v: the force applied in it, then the update."""
    system.robot_state.FixValue(context, np.concatenate([np.zeros(6), v]))
    force = system.generalized_force.Eval(context).copy()
    updated = system.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(updated.get_vector(0).CopyToVector())
    return force


def test_presliding_at_constant_velocity_is_the_exponential_approach_to_the_map():
    # dD/dq = (tau_dry(v) - D) / x_p at constant v from D = 0: D(q) = tau_dry (1 - e^(-q/x_p))
    # with q = v t, exactly (the update is the ODE's exact solution over a step), and the
    # viscous part b+ v at once: F = b+ v + tau_dry (1 - e^(-q/x_p)), to 1e-12.
    x_p, v3 = 1e-4, 0.05  # 50 v_eps: tanh = 1 to 1e-43, the + branch alone
    robot, system = _presliding_system(x_p)
    context = system.CreateDefaultContext()
    v = np.array([0.0, 0.0, v3, 0.0, 0.0, 0.0])
    f3 = robot.friction[2]
    viscous = f3.viscous_pos * v3
    dry = joint_friction_torque(f3, v3) - viscous
    assert dry == pytest.approx(f3.coulomb_pos + (f3.static_pos - f3.coulomb_pos)
                                * np.exp(-(v3 / f3.stribeck_velocity_pos) ** 2), abs=1e-12)
    for k in range(1, 31):
        force = _step(system, context, v)
        assert -force[2] == pytest.approx(viscous + dry * (1 - np.exp(-k * v3 * H / x_p)),
                                          abs=1e-12)
        # The other joints keep the map (no pre-sliding there).
        assert force[0] == 0.0 and force[5] == 0.0
    assert context.get_discrete_state_vector().GetAtIndex(0) == pytest.approx(
        -force[2] - viscous, abs=1e-15)


def test_presliding_is_a_spring_of_stiffness_two_coulomb_over_x_p_at_a_reversal():
    # Sliding at +v (dry part D = its map level L+), then reversing at -w: over a
    # displacement d, D(d) = -L- + (L+ + L-) e^(-d/x_p) (closed form of the ODE; L- the dry
    # level at -w), a spring of stiffness (L+ + L-) / x_p at first, not the map's jump.
    # F = D - b- w, to 1e-12.
    x_p, v_up, w = 1e-4, 0.2, 0.05
    robot, system = _presliding_system(x_p)
    context = system.CreateDefaultContext()
    f3 = robot.friction[2]
    for _ in range(200):  # 40 mrad of sliding: D is the map's to e^-400
        _step(system, context, np.array([0, 0, v_up, 0, 0, 0.0]))
    level_up = joint_friction_torque(f3, v_up) - f3.viscous_pos * v_up
    level_down = -joint_friction_torque(f3, -w) - f3.viscous_neg * w
    for k in range(1, 6):
        force = _step(system, context, np.array([0, 0, -w, 0, 0, 0.0]))
        d = k * w * H
        assert -force[2] == pytest.approx(-level_down + (level_up + level_down)
                                          * np.exp(-d / x_p) - f3.viscous_neg * w, abs=1e-12)
    # After 0.25 mrad (2.5 x_p) the dry part still holds 8 % of L+ + L- above -L-: without
    # pre-sliding it would have been at -L- in the first step.
    assert -force[2] + f3.viscous_neg * w + level_down > 0.05 * (level_up + level_down)


def test_presliding_history_function_equals_the_system_and_vanishes_at_x_p_zero():
    rng = np.random.default_rng(3)
    v3 = np.cumsum(rng.normal(0, 0.002, 400))  # a wandering velocity through zero
    robot, system = _presliding_system(5e-5)
    context = system.CreateDefaultContext()
    forces = [-_step(system, context, np.array([0, 0, x, 0, 0, 0.0]))[2] for x in v3]
    assert np.allclose(forces, presliding_friction_torque(robot.friction[2], v3, H),
                       atol=1e-12)
    plain = default_robot().friction[2]
    assert np.array_equal(presliding_friction_torque(plain, v3, H),
                          joint_friction_torque(plain, v3))


def test_presliding_needs_a_discrete_plant_and_a_valid_displacement():
    robot = default_robot()
    robot.friction[1].presliding_displacement = 1e-4
    with pytest.raises(ValueError, match="joint 2 has pre-sliding.*discrete plant"):
        make_robot_friction(robot.friction, list(range(6)), 12)
    robot.friction[1].presliding_displacement = -1e-4
    with pytest.raises(ValueError, match=r"joint 2 \(joint_2\) friction: presliding"):
        robot.validate()


def test_presliding_round_trips_through_a_robot_file_and_the_station_steps_it(tmp_path):
    from cornerlab.diagrams.station import build_station
    from cornerlab.models.robot_params import load_robot, save_robot

    robot = default_robot()
    robot.friction[0].presliding_displacement = 1.5e-4
    save_robot(robot, tmp_path / "presliding.yaml")
    loaded = load_robot(tmp_path / "presliding.yaml")
    assert loaded == robot
    station = build_station(loaded)
    friction = station.diagram.GetSubsystemByName("robot_friction")
    context = friction.CreateDefaultContext()
    # One state (joint 1's dry part), stepped with the plant (1.008 ms).
    assert context.num_discrete_state_groups() == 1
    assert context.get_discrete_state_vector().size() == 1
    bad = tmp_path / "bad.yaml"
    bad.write_text((tmp_path / "presliding.yaml").read_text().replace(
        "presliding_displacement: 0.00015", "presliding_displacement: 0.05"))
    with pytest.raises(ValueError, match=r"joint 1 .*presliding_displacement must be in"):
        load_robot(bad)

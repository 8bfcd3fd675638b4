"""Rigid-body dynamics: the plant's M, C v, G, inverse dynamics against Newton-Euler.

Independent check: kinematics/newton_euler.py (thesis sec 3.2, numpy only, own DH
transform, wrist lumped with the parallel-axis theorem) against Drake's plant through
kinematics/dynamics.py. Relative errors are max|a - b| / max|b| over the vector/matrix.
"""

import numpy as np
import pytest

from cornerlab.kinematics.dynamics import RobotDynamics, arm3
from cornerlab.kinematics.newton_euler import composite_body, rne_3dof, rne_6dof
from cornerlab.models.robot_params import default_robot

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def params():
    return default_robot()


@pytest.fixture(scope="module")
def dyn(params):
    return RobotDynamics.from_params(params)


def variant(params):
    """Exercises sign = -1, encoder zero offsets and another tool (all paths of eq 3.1)."""
    p = params.copy()
    p.joints[1].sign = -1.0
    p.joints[4].sign = -1.0
    for j, off in zip(p.joints, [0.01, -0.02, 0.03, -0.01, 0.02, 0.05], strict=True):
        j.zero_offset = off
    p.tool.mass, p.tool.com = 1.5, [0.01, -0.02, 0.08]
    p.tool.inertia = [4e-3, 3e-3, 2e-3, 1e-4, -2e-4, 3e-4]
    return p


def rel_err(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b))


def random_states(params, n, seed, qdd_max=10.0):
    """(q, qd, qdd) inside the position and velocity limits, |qdd| <= qdd_max rad/s^2."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([j.position_limits for j in params.joints]).T
    vmax = np.array([j.velocity_limit for j in params.joints])
    for _ in range(n):
        yield (rng.uniform(lo, hi), rng.uniform(-vmax, vmax),
               rng.uniform(-qdd_max, qdd_max, params.num_joints))


def test_mass_matrix_symmetric_positive_definite(params, dyn):
    # M = M_links + diag(N^2 J_m) with M_links >= 0, so lambda_min(M) >= min N^2 J_m
    # (a stronger bound than > 0; 1e-9 slack for eigenvalue round-off).
    refl = np.array([j.gear_ratio**2 * j.rotor_inertia for j in params.joints])
    np.testing.assert_allclose(dyn.reflected_inertia, refl, rtol=1e-15)
    for q, _, _ in random_states(params, 200, seed=1):
        M = dyn.mass_matrix(q)
        assert rel_err(M, M.T) <= 1e-12, f"M not symmetric at q={q}"
        lam_min = np.linalg.eigvalsh(M).min()
        assert lam_min >= refl.min() * (1 - 1e-9), f"lambda_min {lam_min} at q={q}"


def test_gravity_is_gradient_of_potential_energy(params, dyn):
    # Central difference, h = 1e-6 rad. Round-off: each V evaluation is good to a few
    # eps * V_scale, V_scale = g * (all masses) * 2 m (reach bound), so the quotient
    # errs by <= ~eps * V_scale / h; 10x that for safety = 7.8e-6 N m. Truncation
    # h^2/6 |V'''| <= h^2/6 * V_scale ~ 6e-10 N m. Against |G| ~ 1e2 N m that is a
    # ~1e-7 relative check.
    h = 1e-6
    mass = params.base_mass + sum(lk.mass for lk in params.links) + params.tool.mass
    v_scale = params.gravity * mass * 2.0
    tol = 10 * EPS * v_scale / h + h**2 / 6 * v_scale
    for q, _, _ in random_states(params, 20, seed=2):
        G = dyn.gravity(q)
        fd = np.array([(dyn.potential_energy(q + h * e) - dyn.potential_energy(q - h * e))
                       / (2 * h) for e in np.eye(6)])
        assert np.max(np.abs(G - fd)) <= tol, f"G {G} vs dV/dq {fd} (tol {tol:.1e} N m)"
        assert np.max(np.abs(G)) > 10.0  # the check is not vacuous


def test_gravity_has_no_moment_about_vertical_joint_1(params, dyn):
    # Joint 1's axis is the base z axis, parallel to gravity: G_1 = 0 at every q, only
    # round-off (|terms| ~ 1e2 N m * eps) remains; 1e-10 N m.
    assert abs(dyn.gravity(np.zeros(6))[0]) <= 1e-10
    G0 = dyn.gravity(np.zeros(6))
    assert abs(G0[1]) > 10.0  # the arm at zero does load joint 2
    for q, _, _ in random_states(params, 20, seed=3):
        assert abs(dyn.gravity(q)[0]) <= 1e-10


def test_inverse_dynamics_is_eq_3_54(params, dyn):
    # tau = M qdd + C qd + G assembled from the parts (plant-internal consistency, 1e-10).
    for q, v, vd in random_states(params, 20, seed=4):
        tau = dyn.inverse_dynamics(q, v, vd)
        parts = dyn.mass_matrix(q) @ vd + dyn.bias(q, v) + dyn.gravity(q)
        assert rel_err(parts, tau) <= 1e-10


def test_rne_6dof_matches_plant(params, dyn):
    # Independent implementations, both exact in exact arithmetic: 1e-9 relative.
    for q, v, vd in random_states(params, 50, seed=5):
        assert rel_err(rne_6dof(params, q, v, vd), dyn.inverse_dynamics(q, v, vd)) <= 1e-9


def test_rne_6dof_matches_plant_for_variant_robot(params):
    p = variant(params)
    dyn_v = RobotDynamics.from_params(p)
    for q, v, vd in random_states(p, 20, seed=6):
        assert rel_err(rne_6dof(p, q, v, vd), dyn_v.inverse_dynamics(q, v, vd)) <= 1e-9


def test_rne_3dof_matches_6dof_plant_and_welded_arm3(params, dyn):
    # Wrist held at q456 (qd456 = qdd456 = 0): the 6-DOF plant's tau[0:3], and the plant
    # with joints 4-6 welded, both equal Newton-Euler with the wrist lumped into link 3.
    rng = np.random.default_rng(7)
    for k in range(5):
        q456 = np.array([rng.uniform(*params.joints[i].position_limits) for i in (3, 4, 5)])
        dyn3 = arm3(params, q456)
        for q, v, vd in random_states(params, 10, seed=100 + k):
            q6, v6, vd6 = np.r_[q[:3], q456], np.r_[v[:3], 0, 0, 0], np.r_[vd[:3], 0, 0, 0]
            ref = rne_3dof(params, q[:3], v[:3], vd[:3], q456)
            assert rel_err(dyn.inverse_dynamics(q6, v6, vd6)[:3], ref) <= 1e-9
            assert rel_err(dyn3.inverse_dynamics(q[:3], v[:3], vd[:3]), ref) <= 1e-9


def test_rne_3dof_matches_arm3_for_variant_robot(params):
    p = variant(params)
    q456 = (0.4, -0.7, 1.1)
    dyn3 = arm3(p, q456)
    for q, v, vd in random_states(p, 10, seed=8):
        ref = rne_3dof(p, q[:3], v[:3], vd[:3], q456)
        assert rel_err(dyn3.inverse_dynamics(q[:3], v[:3], vd[:3]), ref) <= 1e-9


def test_arm3_terms_are_blocks_of_the_6dof_terms(params, dyn):
    # With the wrist locked and qd456 = 0, M3, C3 v, G3 are the joint 1-3 blocks (1e-12).
    q456 = np.array([0.5, 1.0, -2.0])
    dyn3 = arm3(params, q456)
    for q, v, _ in random_states(params, 10, seed=9):
        q6, v6 = np.r_[q[:3], q456], np.r_[v[:3], 0, 0, 0]
        assert rel_err(dyn3.M3(q[:3]), dyn.mass_matrix(q6)[:3, :3]) <= 1e-12
        assert rel_err(dyn3.G3(q[:3]), dyn.gravity(q6)[:3]) <= 1e-12
        assert rel_err(dyn3.C3v(q[:3], v[:3]), dyn.bias(q6, v6)[:3]) <= 1e-12


def test_kinetic_energy_from_mass_matrix(params, dyn):
    # 0.5 v^T M v against Drake's own kinetic energy (which includes the rotors), 1e-12.
    for q, v, _ in random_states(params, 20, seed=10):
        ke = dyn.kinetic_energy(q, v)
        assert abs(0.5 * v @ dyn.mass_matrix(q) @ v - ke) <= 1e-12 * ke


def test_bias_is_quadratic_in_velocity(params, dyn):
    # C(q, v) v is a quadratic form in v: exact scaling up to round-off (1e-10); and it
    # is the velocity part of the inverse dynamics.
    for q, v, _ in random_states(params, 20, seed=11):
        c = dyn.bias(q, v)
        assert rel_err(dyn.bias(q, 2 * v), 4 * c) <= 1e-10
        assert rel_err(dyn.bias(q, -v), c) <= 1e-10
        assert rel_err(dyn.inverse_dynamics(q, v, np.zeros(6)) - dyn.gravity(q), c) <= 1e-10
    assert np.max(np.abs(dyn.bias(q, np.zeros(6)))) == 0.0


def test_composite_body_closed_forms():
    # Two point masses m at x = +-L: mass 2m, com 0, I = diag(0, 2 m L^2, 2 m L^2).
    m, L, I0 = 1.5, 0.3, np.zeros((3, 3))
    mass, com, inertia = composite_body([(m, [L, 0, 0], I0, np.eye(3), np.zeros(3)),
                                         (m, [0, 0, 0], I0, np.eye(3), np.array([-L, 0, 0]))])
    assert mass == 2 * m
    np.testing.assert_allclose(com, 0.0, atol=1e-15)
    np.testing.assert_allclose(inertia, np.diag([0, 2 * m * L**2, 2 * m * L**2]), atol=1e-15)
    # A body rotated 90 deg about z swaps its x and y moments.
    Rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    _, _, inertia = composite_body([(2.0, [0, 0, 0], np.diag([1.0, 2, 3]), Rz, np.zeros(3))])
    np.testing.assert_allclose(inertia, np.diag([2.0, 1, 3]), atol=1e-15)


def test_bad_input_names_the_argument(params, dyn):
    with pytest.raises(ValueError, match="q: expected shape"):
        dyn.mass_matrix(np.zeros(5))
    with pytest.raises(ValueError, match="vdot"):
        dyn.inverse_dynamics(np.zeros(6), np.zeros(6), [0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="qd123"):
        rne_3dof(params, np.zeros(3), np.zeros(4), np.zeros(3))
    with pytest.raises(ValueError, match="q5 .* joint 5"):
        arm3(params, (0.0, 3.0, 0.0))

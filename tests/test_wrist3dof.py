"""The 3-DOF wrist-centre model (thesis secs 4.2, 5.3) and its exact path derivatives."""

import numpy as np
import pytest

from cornerlab.kinematics.joint_checks import limit_violations
from cornerlab.kinematics.wrist3dof import (
    CirclePath,
    LinePath,
    inverse_3dof,
    wrist_center_hessian,
    wrist_center_jacobian,
    wrist_center_position,
)
from cornerlab.models.robot_params import default_robot
from cornerlab.models.robot_plant import make_robot_plant

SQUARE_START = np.array([0.45, 0.0, 0.13])  # eqs 5.31-5.33
TOL_POS = 1e-12  # m: rounding only


def variant_robot():
    """Other lengths, reversed joint 2, encoder zero errors (all enter the 3-DOF map)."""
    p = default_robot()
    p.name = "variant"
    p.joints[0].d, p.joints[0].a, p.joints[1].a, p.joints[3].d = 0.5, 0.17, 0.5, 0.63
    p.joints[1].sign = -1.0
    for i, z in enumerate([0.01, -0.02, 0.015]):
        p.joints[i].zero_offset = z
    return p


def thesis_inverse_as_printed(x, y, z, a1=0.15, d1=0.4865, a2=0.475, a3=0.6):
    """Eqs 5.34-5.41 verbatim (atan, asin)."""
    q1 = np.arctan(y / x)
    h = np.sqrt(x**2 + y**2) - a1
    l = np.sqrt((d1 - z) ** 2 + h**2)
    theta_m = np.arccos((a3**2 + a2**2 - l**2) / (2 * a2 * a3))
    theta_f = np.arctan((d1 - z) / h)
    theta_b = np.arcsin(a3 * np.sin(theta_m) / l) - theta_f
    return np.array([q1, np.pi / 2 - theta_b, np.pi / 2 - theta_m])


def test_square_start_inverse_is_the_thesis_branch_within_limits():
    params = default_robot()
    q = inverse_3dof(params, SQUARE_START)
    assert limit_violations(params, q) == []
    np.testing.assert_allclose(q, thesis_inverse_as_printed(*SQUARE_START), atol=1e-12)
    np.testing.assert_allclose(wrist_center_position(params, q), SQUARE_START, atol=TOL_POS, rtol=0)


@pytest.mark.parametrize("make_params", [default_robot, variant_robot])
def test_inverse_3dof_round_trips_every_branch_vectorized(make_params):
    params = make_params()
    rng = np.random.default_rng(4)
    q_true = rng.uniform(-np.pi, np.pi, size=(400, 3))
    targets = wrist_center_position(params, q_true)
    for shoulder in ("front", "back"):
        for elbow in ("up", "down"):
            try_mask = np.ones(len(targets), bool)
            # Keep the targets this shoulder reaches (the annulus differs front and back).
            for i, p in enumerate(targets):
                try:
                    inverse_3dof(params, p, elbow=elbow, shoulder=shoulder)
                except ValueError:
                    try_mask[i] = False
            assert try_mask.sum() > 100
            q = inverse_3dof(params, targets[try_mask], elbow=elbow, shoulder=shoulder)
            assert q.shape == (try_mask.sum(), 3)
            err = np.abs(wrist_center_position(params, q) - targets[try_mask]).max()
            assert err < TOL_POS, f"{shoulder}/{elbow}: {err:.2e} m"


def test_obtuse_shoulder_case_fixed():
    """Close to the shoulder (l < sqrt(a3^2 - a2^2) = 0.367 m) eq 5.39's asin fails; ours not."""
    params = default_robot()
    target = np.array([0.15 + 0.2, 0.0, 0.4865 - 0.1])  # l = 0.224 m
    q = inverse_3dof(params, target)
    np.testing.assert_allclose(wrist_center_position(params, q), target, atol=TOL_POS, rtol=0)
    printed = wrist_center_position(params, thesis_inverse_as_printed(*target))
    assert np.linalg.norm(printed - target) > 0.01  # the printed formula misses by > 1 cm


@pytest.mark.parametrize("make_params", [default_robot, variant_robot])
def test_position_equals_plant_wrist_center_for_any_wrist(make_params):
    params = make_params()
    model = make_robot_plant(params)
    context = model.plant.CreateDefaultContext()
    rng = np.random.default_rng(9)
    qs = rng.uniform(-np.pi, np.pi, size=(100, 6))  # q4..q6 arbitrary
    ours = wrist_center_position(params, qs[:, :3])
    for q, p in zip(qs, ours, strict=True):
        model.plant.SetPositions(context, model.instance, q)
        p_plant = model.wrist_center_frame.CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(p, p_plant, atol=TOL_POS, rtol=0, err_msg=f"q = {q}")


@pytest.mark.parametrize("make_params", [default_robot, variant_robot])
def test_jacobian_and_hessian_vs_complex_step(make_params):
    """Complex step, h = 1e-30: derivative exact to rounding, so tolerance 1e-12."""
    params = make_params()
    rng = np.random.default_rng(2)
    h = 1e-30
    for q in rng.uniform(-np.pi, np.pi, size=(40, 3)):
        J = wrist_center_jacobian(params, q)
        H = wrist_center_hessian(params, q)
        for j in range(3):
            dq = np.zeros(3, complex)
            dq[j] = 1j * h
            np.testing.assert_allclose(J[:, j], wrist_center_position(params, q + dq).imag / h,
                                       atol=1e-12, rtol=0)
            # Complex step of the analytic Jacobian (itself checked above).
            np.testing.assert_allclose(H[:, :, j], wrist_center_jacobian(params, q + dq).imag / h,
                                       atol=1e-12, rtol=0)
        np.testing.assert_allclose(H, np.swapaxes(H, 1, 2), atol=0)  # symmetric in i, j
    qs = rng.uniform(-1, 1, size=(5, 3))
    assert wrist_center_jacobian(params, qs).shape == (5, 3, 3)
    assert wrist_center_hessian(params, qs).shape == (5, 3, 3, 3)
    np.testing.assert_allclose(wrist_center_hessian(params, qs)[2],
                               wrist_center_hessian(params, qs[2]))


def five_point(f, x, h):
    """Central 5-point derivative, truncation error h^4 f^(5) / 30."""
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


# Path derivative tolerances: with h = 1e-3 the 5-point truncation error is ~1e-11
# for dphi and ~1e-10 for ddphi here (q'' and q''' of order 10-100 per m^k); 1e-8
# leaves margin and is still 4+ orders below the derivatives' size.
H_FD = 1e-3
TOL_FD = 1e-8


def square_sides(params):
    # The thesis square: 10 cm sides in the x-y plane from (0.45, 0, 0.13), eqs 5.30-5.33.
    corners = SQUARE_START + np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]])
    return [LinePath(params, corners[k], corners[(k + 1) % 4] - corners[k]) for k in range(4)]


@pytest.mark.parametrize("make_params", [default_robot, variant_robot])
def test_line_path_exact_derivatives(make_params):
    params = make_params()
    theta = np.linspace(0.0, 0.1, 41)
    for path in square_sides(params):
        np.testing.assert_allclose(np.linalg.norm(path.u), 1.0, atol=1e-15)
        q = path.phi(theta)
        assert q.shape == (41, 3)
        np.testing.assert_allclose(wrist_center_position(params, q),
                                   path.p0 + theta[:, None] * path.u, atol=TOL_POS, rtol=0)
        dq, ddq = path.dphi(theta), path.ddphi(theta)
        np.testing.assert_allclose(dq, five_point(path.phi, theta, H_FD), atol=TOL_FD, rtol=0)
        np.testing.assert_allclose(ddq, five_point(path.dphi, theta, H_FD), atol=TOL_FD, rtol=0)
        # dphi = J^-1 u by a general linear solve (independent of the closed-form K^-1).
        J = wrist_center_jacobian(params, q)
        u = np.broadcast_to(path.u, (41, 3))[..., None]
        np.testing.assert_allclose(dq, np.linalg.solve(J, u)[..., 0], atol=1e-12, rtol=0)
        # Scalars give the same numbers as the vector call.
        q_s, dq_s, ddq_s = path.evaluate(theta[7])
        np.testing.assert_allclose(np.stack([q_s, dq_s, ddq_s]), np.stack([q[7], dq[7], ddq[7]]),
                                   atol=1e-15, rtol=0)
        assert limit_violations(params, q[0]) == []


def test_circle_path_exact_derivatives():
    params = default_robot()
    path = CirclePath(params, xc=0.6, zc=0.13, radius=0.15)  # eq 4.24
    theta = np.linspace(0.0, 2 * np.pi, 73)
    q = path.phi(theta)
    expected = np.stack(
        [0.6 + 0.15 * np.cos(theta), 0.15 * np.sin(theta), np.full_like(theta, 0.13)], -1
    )
    np.testing.assert_allclose(wrist_center_position(params, q), expected, atol=TOL_POS, rtol=0)
    np.testing.assert_allclose(path.dphi(theta), five_point(path.phi, theta, H_FD),
                               atol=TOL_FD, rtol=0)
    np.testing.assert_allclose(path.ddphi(theta), five_point(path.dphi, theta, H_FD),
                               atol=TOL_FD, rtol=0)
    # Implicit differentiation written with the Hessian: J ddq = p'' - H(dq, dq), to 1e-10.
    q, dq, ddq = path.evaluate(theta)
    rhs = path.acceleration(theta) - np.einsum("nkij,ni,nj->nk",
                                               wrist_center_hessian(params, q), dq, dq)
    np.testing.assert_allclose(np.einsum("nkj,nj->nk", wrist_center_jacobian(params, q), ddq),
                               rhs, atol=1e-10, rtol=0)


def test_path_errors():
    params = default_robot()
    with pytest.raises(ValueError, match="non-zero direction"):
        LinePath(params, SQUARE_START, [0, 0, 0])
    with pytest.raises(ValueError, match="elbow must be"):
        LinePath(params, SQUARE_START, [1, 0, 0], elbow="sideways")
    # Fully stretched arm (distance a2 + d4 from the joint-2 axis): J is singular.
    stretched = LinePath(params, [0.15 + 1.075, 0.0, 0.4865], [0, 0, 1])
    stretched.phi(0.0)  # the position itself is reachable
    with pytest.raises(ValueError, match="singularity"):
        stretched.dphi(0.0)
    with pytest.raises(ValueError, match=r"sample 1\).*unreachable.*distance 1\.1\d+ m"):
        LinePath(params, [0.15 + 1.0, 0.0, 0.4865], [1, 0, 0]).phi([0.0, 0.1])
    with pytest.raises(ValueError, match="3 entries"):
        wrist_center_position(params, [0.1, 0.2])

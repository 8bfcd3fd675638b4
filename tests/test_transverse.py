"""Transverse linearization A = D1 + D2 (thesis eqs 5.14-5.24) against the nonlinear loop."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cornerlab.kinematics.dynamics import arm3
from cornerlab.models.robot_params import default_robot
from cornerlab.optimization.transverse import (
    TransverseGains,
    simulate_ideal_loop,
    table_5_1_perturbations,
    transverse_coordinates,
    transverse_initial_state,
    transverse_matrix,
    transverse_matrix_thesis,
    transverse_terms,
)
from cornerlab.planning.orbital_motion import PolynomialGenerator, SideMotion, bell_alphas
from cornerlab.planning.square import SquareConfig
from cornerlab.systems.orbital_gains import THESIS_KD, THESIS_KP_AC
from cornerlab.systems.theta_projection import SideProjection

SQUARE = SquareConfig()
THESIS_GAINS = TransverseGains.from_axis_form(THESIS_KP_AC, THESIS_KD)


@pytest.fixture(scope="module")
def side():
    params = default_robot()
    p0, u = SQUARE.sides()[1]
    motion = SideMotion(params, p0, u, PolynomialGenerator(bell_alphas(0.1)))
    return params, motion, SideProjection(params, p0, u)


def test_table_5_1_perturbations_are_under_the_path_repeatability():
    """Table 5.1 read in mm: every point within the data sheet's 0.13 mm."""
    assert np.linalg.norm(table_5_1_perturbations(), axis=1).max() < 0.13e-3


def test_closed_form_equals_least_squares_d2_on_transverse_states(side):
    """The closed-form A and D1 + lstsq(D2 T = C) act the same on consistent (dy, dw)
    (dP dy = 0); both are checked on the Table 5.1 states (relative 1e-10)."""
    _, motion, projection = side
    theta = np.linspace(0.0, 0.1, 9)
    ms = motion.evaluate(theta)
    terms = transverse_terms(motion.path, projection, theta)
    A = transverse_matrix(terms, ms.h, ms.dh, THESIS_GAINS)
    A_ls = transverse_matrix_thesis(terms, ms.h, ms.dh, THESIS_GAINS)
    for k in range(len(theta)):
        x = transverse_initial_state(terms, table_5_1_perturbations(), k)
        np.testing.assert_allclose(x @ A_ls[k].T, x @ A[k].T, rtol=1e-10,
                                   atol=1e-10 * np.abs(x @ A[k].T).max())
        # Consistent states: the along-path component of dy is removed.
        np.testing.assert_allclose(x[:, :3] @ terms.dP[k], 0.0, atol=1e-15)


def test_linearization_predicts_the_nonlinear_closed_loop(side):
    """Eq 5.11 on the 3-DOF arm (its M3, C3v, G3 on both sides), perturbed by Table 5.1
    point 4 at theta = 0.01 m and run to 0.09 m, with the thesis gains (their slow,
    lightly damped transverse modes keep the perturbation alive along the whole side).
    The linear system dx/dtheta = A x / h, compared at the perturbed run's own theta,
    stays within 5 % of the perturbation's peak on every coordinate (the issue's bound)."""
    params, motion, projection = side
    dynamics = arm3(params, SQUARE.wrist_angles)
    th0, th1 = 0.01, 0.09
    terms0 = transverse_terms(motion.path, projection, [th0])
    x0 = transverse_initial_state(terms0, table_5_1_perturbations()[3], 0)
    ms0 = motion.evaluate(np.array([th0]))
    t_end = 1.6
    t, q, qd, theta = simulate_ideal_loop(dynamics, motion, projection, THESIS_GAINS,
                                          ms0.phi[0] + x0[:3], ms0.velocity[0] + x0[3:],
                                          t_end, t_eval=np.linspace(0, t_end, 161),
                                          rtol=1e-9, atol=1e-12)
    keep = theta <= th1
    assert keep.sum() > 100 and theta[keep][-1] > 0.085  # most of the side was travelled
    _, y, w = transverse_coordinates(motion, projection, q[keep], qd[keep])

    def rhs(th, x):
        tm = transverse_terms(motion.path, projection, [th])
        h, dh = motion.generator.speed(np.array([th]))
        return transverse_matrix(tm, h, dh, THESIS_GAINS)[0] @ x / h[0]

    lin = solve_ivp(rhs, (th0, theta[keep][-1]), x0, dense_output=True, rtol=1e-9,
                    atol=1e-15).sol(theta[keep]).T
    nonlinear = np.c_[y, w]
    rel = np.abs(nonlinear - lin).max(axis=0) / np.abs(lin).max(axis=0)
    assert rel.max() < 0.05, f"relative error per coordinate {rel}"
    # The check can fail: an A without the h-terms (D2 = 0 but the identity block) misses.
    naive = solve_ivp(lambda th, x: (np.block([[np.zeros((3, 3)), np.eye(3)],
                                               [-np.diag(THESIS_GAINS.kp),
                                                -np.diag(THESIS_GAINS.kd)]]) @ x)
                      / motion.generator.h(th), (th0, theta[keep][-1]), x0,
                      dense_output=True, rtol=1e-9, atol=1e-15).sol(theta[keep]).T
    rel_naive = np.abs(nonlinear - naive).max(axis=0) / np.abs(naive).max(axis=0)
    assert rel_naive.max() > 0.05

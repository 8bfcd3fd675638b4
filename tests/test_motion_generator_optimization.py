"""The motion generator optimization (thesis sec 5.4): cost, exact gradient, constraints."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cornerlab.models.robot_params import default_robot
from cornerlab.optimization.motion_generator import (
    OptimizeConfig,
    bernstein_basis,
    build_side_problem,
    check_constraints,
    cost_and_gradient,
    distinct_minima,
    initial_guesses,
    solve_side,
)
from cornerlab.optimization.transverse import (
    table_5_1_perturbations,
    transverse_initial_state,
    transverse_matrix,
    transverse_terms,
)
from cornerlab.planning.orbital_motion import PolynomialGenerator, SideMotion, bell_alphas
from cornerlab.planning.square import SquareConfig
from cornerlab.systems.theta_projection import SideProjection

# A coarser grid than the default keeps the solve in the test to a few seconds; the RK4
# cells stay under 0.2 s, inside the stability range of the 12 rad/s transverse mode.
FAST = OptimizeConfig(grid_ratio=1.08, grid_step=5e-4, constraint_points=101,
                      max_iterations=40)


@pytest.fixture(scope="module")
def params():
    return default_robot()


@pytest.fixture(scope="module")
def problem(params):
    return build_side_problem(params, OptimizeConfig(), 1)


def test_gradient_is_exact_for_the_discretized_cost(problem):
    """Forward sensitivities vs central differences with steps 1e-8 of each alpha's scale
    (the cost is very sensitive near the end of the side where h -> 0, so larger steps
    see its curvature): relative 1e-5."""
    a = bell_alphas(0.05)
    _, g = cost_and_gradient(problem, a)
    scale = 0.05 / 0.1 ** np.arange(8)
    scale[0] = 1e-5
    for i in (0, 1, 3, 7):
        e = 1e-8 * scale[i]
        ap, am = a.copy(), a.copy()
        ap[i] += e
        am[i] -= e
        fd = (cost_and_gradient(problem, ap, False)[0] - cost_and_gradient(problem, am, False)[0])
        fd /= 2 * e
        assert g[i] == pytest.approx(fd, rel=1e-5), f"alpha_{i}"


def test_discretized_cost_matches_an_adaptive_integration_in_time(params, problem):
    """The grid-in-theta cost against LSODA in time (d theta/dt = h, dx/dt = A x,
    d cost/dt = sum |J dy|^2) for the thesis-like bell: within 0.5 %."""
    a = bell_alphas(0.05)
    cost, _ = cost_and_gradient(problem, a, gradient=False)
    p0, u = SquareConfig().sides()[1]
    motion = SideMotion(params, p0, u, PolynomialGenerator(a))
    projection = SideProjection(params, p0, u)
    terms0 = transverse_terms(motion.path, projection, [0.0])
    X0 = transverse_initial_state(terms0, table_5_1_perturbations(), 0)
    from cornerlab.optimization.motion_generator import design_gains

    gains = design_gains(OptimizeConfig())

    def rhs(_t, z):
        th = z[0]
        tm = transverse_terms(motion.path, projection, [th])
        h, dh = motion.generator.speed(np.array([th]))
        A = transverse_matrix(tm, h, dh, gains)[0]
        X = z[1:61].reshape(10, 6)
        e = X[:, :3] @ tm.J[0].T
        return np.r_[h[0], (X @ A.T).ravel(), np.sum(e * e)]

    def done(_t, z):
        return z[0] - (0.1 - 2e-6)

    done.terminal = True
    sol = solve_ivp(rhs, (0, 100), np.r_[0.0, X0.ravel(), 0.0], method="LSODA", rtol=1e-8,
                    atol=1e-16, events=done)
    assert cost == pytest.approx(sol.y[-1, -1], rel=5e-3)


def test_bernstein_basis_maps_coefficients_to_the_polynomial():
    """alpha = T beta: h(theta) = beta_0 1e-5 B_0(x) + sum_k beta_k 0.05 B_k(x), x = theta/L
    (B_k the degree-7 Bernstein polynomials), to rounding (1e-12 m/s)."""
    from math import comb

    c = OptimizeConfig()
    T = bernstein_basis(c)
    beta = np.array([0.3, 1.0, -0.5, 2.0, 0.7, 1.1, 0.2, 0.0])
    theta = np.linspace(0.0, c.side, 11)
    x = theta / c.side
    scale = np.r_[1e-5, np.full(7, 0.05)]
    expected = sum(scale[k] * beta[k] * comb(7, k) * x**k * (1 - x) ** (7 - k)
                   for k in range(8))
    got = np.polynomial.polynomial.polyval(theta, T @ beta)
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_initial_guesses_are_feasible_and_distinct(params):
    guesses = initial_guesses(OptimizeConfig(), 8)
    assert len(guesses) == 8
    for k, g in enumerate(guesses):
        assert check_constraints(params, OptimizeConfig(), 0, g) == [], f"guess {k}"
    theta = np.linspace(0, 0.1, 101)
    groups = distinct_minima([{"alphas": g, "cost": 1.0, "start": k}
                              for k, g in enumerate(guesses)], theta, 2e-4)
    assert len(groups) == 8


def test_distinct_minima_groups_equal_profiles():
    a = bell_alphas(0.05)
    b = bell_alphas(0.06)
    results = [{"alphas": a, "cost": 2.0, "start": 0}, {"alphas": b, "cost": 1.0, "start": 1},
               {"alphas": a + 1e-9, "cost": 2.0 + 1e-9, "start": 2}]
    groups = distinct_minima(results, np.linspace(0, 0.1, 101), 2e-4)
    assert [sorted(g["starts"]) for g in groups] == [[1], [0, 2]]  # best first


def test_one_side_optimum_meets_every_constraint_densely_and_beats_the_guess(params):
    """IPOPT from the thesis-like bell (side 1): every constraint holds on a 20001-point
    grid against the limits themselves (not the 99 % used on the constraint grid), and
    the cost is below the initial guess's."""
    problem = build_side_problem(params, FAST, 0)
    guess = initial_guesses(FAST, 1)[0]
    result = solve_side(problem, guess)
    assert check_constraints(params, FAST, 0, result["alphas"]) == []
    assert result["cost"] < 0.95 * result["initial_cost"]


def test_bfgs_stopped_and_resumed_with_sr1_reaches_the_sr1_minimum(params):
    """Side 4 from the thesis-like bell, where BFGS crawls (the acceleration rows): BFGS
    alone is not converged in 120 iterations; 20 BFGS iterations resumed with SR1 converge
    within them to the minimum SR1 reaches from the start (cost within 1e-6 relative, h
    within 1e-6 m/s), and meet every constraint densely. IPOPT's path depends on the
    processor's last bits: the resumed solve converged within 60 iterations on the
    machines of 2026-12-16..21 and needed 81-100 on an AMD EPYC on 2026-12-22 (BFGS alone
    was not converged at 150 on either)."""
    import dataclasses as dc

    def solve(bfgs_iterations):
        config = dc.replace(FAST, max_iterations=120, bfgs_iterations=bfgs_iterations)
        problem = build_side_problem(params, config, 3)
        return solve_side(problem, initial_guesses(config, 1)[0])

    bfgs, switched, sr1 = solve(120), solve(20), solve(0)  # solve(120): BFGS throughout
    assert not bfgs["converged"] and switched["converged"] and sr1["converged"]
    assert switched["cost"] == pytest.approx(sr1["cost"], rel=1e-6)
    assert switched["cost"] < bfgs["cost"]
    theta = np.linspace(0.0, FAST.side, 1001)
    h = [np.polynomial.polynomial.polyval(theta, r["alphas"]) for r in (switched, sr1)]
    np.testing.assert_allclose(h[0], h[1], atol=1e-6)
    assert check_constraints(params, FAST, 3, switched["alphas"]) == []


def test_path_measure_gradient_is_exact_and_thesis_as_posed_drops_the_acceleration_limit(
        params):
    """The cost per unit path (the thesis' printed cost is missing): its gradient is exact
    like the time measure's; `thesis_as_posed` is the thesis' gains, eqs 5.44-5.50 and no
    sec 8.2 acceleration limit; an unknown measure is refused."""
    from cornerlab.optimization.side_problem import thesis_as_posed

    config = thesis_as_posed("path")
    assert (config.design_gains, config.use_acceleration_limits, config.cost_measure) == (
        "thesis", False, "path")
    assert config.alpha0_bounds == [1e-8, 1e-5] and config.h_min_mid == 0.0025
    problem = build_side_problem(params, config, 1)
    a = bell_alphas(0.05)
    c, g = cost_and_gradient(problem, a)
    time_cost = cost_and_gradient(build_side_problem(params, thesis_as_posed(), 1), a,
                                  False)[0]
    assert 0 < c < time_cost  # m^3 vs m^2 s at speeds below 1 m/s
    scale = 0.05 / 0.1 ** np.arange(8)
    scale[0] = 1e-5
    for i in (0, 3, 7):
        e = 1e-8 * scale[i]
        ap, am = a.copy(), a.copy()
        ap[i] += e
        am[i] -= e
        fd = (cost_and_gradient(problem, ap, False)[0]
              - cost_and_gradient(problem, am, False)[0]) / (2 * e)
        assert g[i] == pytest.approx(fd, rel=1e-5), f"alpha_{i}"
    with pytest.raises(ValueError, match="cost_measure"):
        build_side_problem(params, OptimizeConfig(cost_measure="distance"), 1)

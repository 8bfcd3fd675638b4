"""One side's solve: the initial guesses, IPOPT through MathematicalProgram on the Bernstein
coefficients, and the dense-grid refinement (optimization/motion_generator.py has the
whole problem statement)."""

from __future__ import annotations

import time

import numpy as np

from cornerlab.optimization.side_problem import (
    OptimizeConfig,
    SideProblem,
    acceleration_values_and_jacobian,
    cost_and_gradient,
    dense_violations,
    linear_constraint_rows,
)
from cornerlab.planning.orbital_motion import NUM_ALPHAS


# -- initial guesses ------------------------------------------------------------------------------
def initial_guesses(config: OptimizeConfig, count: int) -> list[np.ndarray]:
    """Start 0 is the thesis-like bell (a sine of peak `peak_speed_guess`, fitted); the others
    are skewed cubic bells with other peak speeds and peak positions (deterministic). All
    satisfy the constraints, so IPOPT starts feasible."""
    from cornerlab.planning.orbital_motion import bell_alphas

    guesses = [bell_alphas(config.peak_speed_guess, config.side)]
    for peak in (0.03, 0.08, 0.05, 0.12, 0.02, 0.2):
        for skew in (0.0, -0.5, 0.5):
            if len(guesses) < count and not (peak == config.peak_speed_guess and skew == 0.0):
                guesses.append(cubic_bell_alphas(peak, skew, config.side))
    return guesses[:count]


def cubic_bell_alphas(peak_speed, skew=0.0, side_length=0.1, h0=1e-6):
    """h = h0 (1 - x) + c x (1 - x) (1 + skew (2x - 1)), x = theta / L, |skew| < 1, scaled so
    that max h = peak_speed: positive inside, h(0) = h0, h(L) = 0, a cubic in theta.
    skew < 0 puts the peak early, > 0 late."""
    if not -1 < skew < 1:
        raise ValueError(f"cubic bell: skew must be in (-1, 1), got {skew}")
    L = side_length
    # In x: x (1 - x) (1 + skew (2x - 1)) = (1 - skew) x + 3 skew x^2 - 2 skew x^3 - x^2 ...
    shape = np.polynomial.polynomial.polymul([0.0, 1.0, -1.0], [1.0 - skew, 2.0 * skew])
    x = np.linspace(0.0, 1.0, 2001)
    c = (peak_speed - h0) / np.polynomial.polynomial.polyval(x, shape).max()
    coeffs_x = np.zeros(NUM_ALPHAS)
    coeffs_x[:len(shape)] += c * shape
    coeffs_x[:2] += [h0, -h0]
    return coeffs_x / L ** np.arange(NUM_ALPHAS)


# -- one solve ---------------------------------------------------------------------------
def ipopt_outcome(result) -> tuple[str, bool]:
    """(IPOPT's status in Drake's words, converged) of an IpoptSolver result. Converged means
    Solve_Succeeded or Solved_To_Acceptable_Level, the two returns Drake maps to
    SolutionResult.kSolutionFound; the label is IpoptSolverDetails.ConvertStatusToString(),
    never a hand table (Ipopt's enum differs between versions)."""
    from pydrake.solvers import SolutionResult

    return (result.get_solver_details().ConvertStatusToString(),
            result.get_solution_result() == SolutionResult.kSolutionFound)


def bernstein_basis(config: OptimizeConfig) -> np.ndarray:
    """T with alpha = T beta. beta_0 = h(0) / alpha0_max; beta_k (k >= 1): the Bernstein
    coefficients of h on x = theta / L in units of 0.05 m/s. The monomial coefficients of
    a degree-7 polynomial on [0, 0.1] m span 12 orders of magnitude and are strongly
    correlated; the Bernstein ones are O(1) and well conditioned (h(0) = beta_0 alpha0_max,
    h(L) = 0.05 beta_7), which is what IPOPT's quasi-Newton steps need."""
    from math import comb

    P = np.polynomial.polynomial
    n = NUM_ALPHAS - 1
    T = np.zeros((NUM_ALPHAS, NUM_ALPHAS))
    for k in range(NUM_ALPHAS):
        coeff_x = comb(n, k) * P.polymul(np.eye(NUM_ALPHAS)[k][:k + 1],
                                         P.polypow([1.0, -1.0], n - k))
        scale = config.alpha0_bounds[1] if k == 0 else 0.05
        T[:len(coeff_x), k] = scale * coeff_x / config.side ** np.arange(len(coeff_x))
    return T


def solve_side(problem: SideProblem, alphas_guess, refinements: int = 3) -> dict:
    """IPOPT from one initial guess; returns a dict (alphas, cost, status, ...).

    The speed and acceleration limits hold on the constraint grid; where the dense check
    finds the solution at or over a limit between grid points, that theta joins the grid
    and IPOPT resumes from the solution (up to ``refinements`` times).
    """
    config = problem.config
    guess = np.asarray(alphas_guess, float).copy()
    guess[0] = np.clip(guess[0], *config.alpha0_bounds)
    initial_cost = cost_and_gradient(problem, guess, gradient=False)[0]
    points = problem.c_theta
    total = {"wall_seconds": 0.0, "cost_evaluations": 0}
    for _ in range(refinements + 1):
        out = _solve_once(problem, guess, points, initial_cost)
        total["wall_seconds"] += out["wall_seconds"]
        total["cost_evaluations"] += out["cost_evaluations"]
        extra = dense_violations(problem, out["alphas"])
        if extra.size == 0:
            break
        points = np.union1d(points, extra)
        guess = out["alphas"]
    out.update(total, initial_cost=float(initial_cost), constraint_points=int(len(points)))
    return out


def _solve_once(problem: SideProblem, guess, points, initial_cost) -> dict:
    from pydrake.autodiffutils import (
        AutoDiffXd,
        ExtractGradient,
        ExtractValue,
        InitializeAutoDiff,
    )
    from pydrake.solvers import (
        IpoptSolver,
        MathematicalProgram,
        SolutionResult,
        SolverOptions,
    )

    solver = IpoptSolver()
    if not solver.available():
        raise RuntimeError("IPOPT is not available in this pydrake build")
    config = problem.config
    T = bernstein_basis(config)
    cost_scale = 1.0 / initial_cost
    prog = MathematicalProgram()
    beta = prog.NewContinuousVariables(NUM_ALPHAS, "beta")
    lo0, hi0 = config.alpha0_bounds
    prog.AddBoundingBoxConstraint(lo0 / T[0, 0], hi0 / T[0, 0], beta[0])
    A, lb, ub = linear_constraint_rows(problem, points)
    As = A @ T
    size = np.abs(As).max(axis=1)
    # Rows that are identically 0 (a joint that does not move along this side: its speed
    # row phi'_j h vanishes) hold for every beta; IPOPT need not carry them.
    empty = size == 0.0
    if np.any(empty & ((lb > 0) | (ub < 0))):
        raise ValueError("optimize: a constraint row 0 <= ... excludes 0 (bad limits)")
    keep = ~empty
    row_scale = 1.0 / size[keep]
    prog.AddLinearConstraint(As[keep] * row_scale[:, None], lb[keep] * row_scale,
                             ub[keep] * row_scale, beta)
    evaluations = {"cost": 0}

    def cost(b):
        evaluations["cost"] += 1
        if b.dtype == float:
            try:
                return cost_scale * cost_and_gradient(problem, T @ b, gradient=False)[0]
            except ValueError:
                return np.inf
        value = ExtractValue(b).ravel()
        D = ExtractGradient(b)
        try:
            c, g = cost_and_gradient(problem, T @ value)
        except ValueError:
            return AutoDiffXd(np.inf, np.zeros(D.shape[1]))
        return AutoDiffXd(cost_scale * c, (cost_scale * g @ T) @ D)

    prog.AddCost(cost, beta)
    if config.use_acceleration_limits:
        dphi, ddphi = problem.path_derivatives(points)
        qdd = np.tile(problem.qdd_max[:3], len(points))
        bound = config.limit_fraction * np.ones_like(qdd)

        def acceleration(b):
            if b.dtype == float:
                return acceleration_values_and_jacobian(T @ b, points, dphi, ddphi)[0] / qdd
            value = ExtractValue(b).ravel()
            D = ExtractGradient(b)
            v, jac = acceleration_values_and_jacobian(T @ value, points, dphi, ddphi)
            jac = ((jac / qdd[:, None]) @ T) @ D
            return InitializeAutoDiff(v / qdd, jac).ravel()

        prog.AddConstraint(acceleration, -bound, bound, beta)
    def options(update: str, iterations: int):
        options = SolverOptions()
        for key, value in (("tol", config.tolerance), ("max_iter", iterations),
                           ("bound_relax_factor", 0.0), ("print_level", 0),
                           ("acceptable_tol", 1e-5), ("limited_memory_update_type", update)):
            options.SetOption(solver.solver_id(), key, value)
        return options

    # IPOPT's limited-memory BFGS (Drake's default) cannot represent the indefinite
    # curvature the quadratic acceleration rows add to the Lagrangian: with them it crawled
    # to the 300-iteration limit from 12 of the 32 default starts (every start of side 4),
    # without them side 4 converges in 49 evaluations. A start not converged after
    # `bfgs_iterations` resumes from where it stopped with SR1, which can represent it (all
    # of side 4 then converge, to a cost 4.5 % below BFGS's best); starts BFGS solves keep
    # its path.
    bfgs = min(config.bfgs_iterations, config.max_iterations)
    t0 = time.perf_counter()
    result = solver.Solve(prog, np.linalg.solve(T, guess), options("bfgs", bfgs))
    if (result.get_solution_result() == SolutionResult.kIterationLimit
            and config.max_iterations > bfgs):
        result = solver.Solve(prog, result.GetSolution(beta),
                              options("sr1", config.max_iterations - bfgs))
    wall = time.perf_counter() - t0
    alphas = T @ result.GetSolution(beta)
    alphas[0] = np.clip(alphas[0], lo0, hi0)
    try:
        c = cost_and_gradient(problem, alphas, gradient=False)[0]
    except ValueError:
        c = float("nan")
    status, converged = ipopt_outcome(result)
    return {"alphas": alphas, "cost": float(c), "converged": converged,
            "status": status, "wall_seconds": wall,
            "cost_evaluations": evaluations["cost"]}



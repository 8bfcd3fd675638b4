r"""The motion generator optimization of thesis sec 5.4, with MathematicalProgram and IPOPT.

Per side, the decision variables are alpha_0..alpha_7 of h(theta) = sum alpha_i theta^i.

Cost. The 10 wrist-centre perturbations of Table 5.1 (mm, each under the 0.13 mm path
repeatability) are taken to joint space by the inverse kinematics at the side's start
(dq = J^-1 dp, optimization/transverse.transverse_initial_state), and propagated by the
transverse linearization dx/dt = A(theta) x (optimization/transverse.py). With
dt = dtheta / h(theta) the propagation and the cost are integrals over theta:

    dx/dtheta = A(theta) x / h(theta),
    cost = sum_j  integral_0^theta_end |J dy_j|^2 dtheta / h      (m^2 s),

the time integral of the squared path error (|J dy| is the wrist centre's distance
to the line). theta runs from 0 to theta_end = L - end_tolerance (2 um), on a grid that
is geometric towards both ends (ratio `grid_ratio`) and uniform in between: near
theta = 0, h ~ alpha_0 + alpha_1 theta, and near L, h ~ |h'(L)| (L - theta), so each
cell lasts about (ratio - 1) / h' seconds whatever alpha_0 -- the start "almost at
rest" (alpha_0 down to 1e-8 m/s, several seconds at the corner) and the exponential
stop are resolved in time, and the divergent time to reach L itself is never needed.
The ODE is integrated by RK4 on that grid (each cell's RK4 step is linear in x: its
transition matrix, built for all cells at once); the cost by the trapezoid rule.

Exact gradients: A depends on alpha only through h and h' (the closed form in
optimization/transverse.py: A = A0 + h A1 + h^2 A2 + h h' A3 + h' A4), so the forward
sensitivities dx/dalpha are propagated through the same RK4 steps; the gradient is
exact for the discretized cost (tests compare it with finite differences).

Which gains the linearization uses. A depends on Kp, Kd of eq 5.11. With the gains the
controller runs (systems/orbital_gains.py: Kd = 60 1/s) a Table 5.1 perturbation
dies within 0.1 s while the robot is still at the corner (h(0) <= 1e-5 m/s), and the
cost changes by less than 1e-6 (relative) over every admissible h: there is nothing to
optimize. The default `design_gains = "thesis"` therefore poses the thesis' own problem
(eqs 7.1-7.2 read as eq 5.11's Kd and Kd^-1 Kp), whose slow, lightly damped transverse
dynamics keep the perturbations alive along the whole side; "controller" uses the
controller's gains.

Constraints (eqs 5.44-5.50 and the thesis' nonlinear constraints):
  * 1e-8 <= alpha_0 <= 1e-5 (eq 5.44), h(L) = 0 (eqs 5.48-5.50);
  * h'(0) >= `start_slope` and h'(L) <= -`stop_slope` (eq 5.28 with a margin, and its
    mirror at the stop: the corner is left and reached exponentially at a rate of at
    least 0.5 1/s. Besides bounding the time at the corners this keeps each grid cell
    under (ratio - 1) / 0.5 = 0.1 s, which the RK4 steps need for the thesis gains'
    12 rad/s transverse mode);
  * h >= 0.0025 m/s on 0.01 < theta < 0.09 (thesis' constraint function);
  * h >= `stop_slope` (L - theta) on theta > 0.09 and h >= 1e-8 on theta < 0.01, on the
    constraint grid and on every quadrature node there (h > 0 wherever 1/h is used);
  * joint speeds |phi'(theta) h| <= `limit_fraction` qd_max (Table 2.2) on a grid,
    and -- optional, sec 8.2 -- joint accelerations |phi'' h^2 + phi' h' h| <=
    `limit_fraction` qdd_max; both are checked afterwards on a dense grid
    (`check_constraints`) against the limits themselves.
All are linear in alpha except the acceleration limits (analytic gradients).

Decision variables: IPOPT works on the Bernstein coefficients of h (``bernstein_basis``,
alpha = T beta), which are O(1) and well conditioned where the monomial alphas span 12
orders of magnitude; the file stores the alphas. IPOPT's quasi-Newton Hessian is BFGS, and
SR1 for a start BFGS has not solved in `bfgs_iterations` (the acceleration rows make the
Lagrangian's curvature indefinite). Where the dense check finds a speed or
acceleration limit exceeded between constraint-grid points, that theta is added to the
grid and IPOPT resumes (``solve_side``).

Multi-start (sec 8.2): several smooth bell-shaped initial guesses (peak speed and
peak position varied), solved as cases on the Dask engine (sweeps/engine.py); the
distinct local minima (converged, feasible on the dense grid, profiles differing by more than
`distinct_tolerance` m/s somewhere) are reported with their cost, the other starts as
"not_converged".

The code is in three modules: `side_problem` (the data of one side, the cost and its
gradient, the constraints), `side_solve` (the initial guesses and one side's IPOPT
solve) and `multi_start` (the sweep over sides and starts, `cornerlab optimize`). This
module keeps the names importable from one place.
"""

from cornerlab.optimization.multi_start import (  # noqa: F401 - the public names
    distinct_minima,
    optimize_square,
    profile_summary,
    run_optimize,
    solve_start,
)
from cornerlab.optimization.side_problem import (  # noqa: F401
    MAX_RATE_STEP,
    OptimizeConfig,
    SideProblem,
    build_side_problem,
    check_constraints,
    cost_and_gradient,
    design_gains,
    fastest_transverse_rate,
    joint_accelerations,
    thesis_as_posed,
)
from cornerlab.optimization.side_solve import (  # noqa: F401
    bernstein_basis,
    cubic_bell_alphas,
    initial_guesses,
    ipopt_outcome,
    solve_side,
)

"""One side of the motion-generator optimization: its data, cost, gradient and constraints.

The problem of thesis sec 5.4 (see optimization/motion_generator.py for the whole
statement): `build_side_problem` precomputes the transverse linearization on the side's
theta grid once (it does not depend on the decision variables), `cost_and_gradient`
evaluates the cost and its exact gradient for any h, the constraint functions give the
linear rows and the acceleration limits, `check_constraints` checks a solution densely.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from cornerlab.planning.orbital_motion import DEFAULT_END_TOLERANCE, NUM_ALPHAS

# Largest |lambda| dt per RK4 cell (lambda: the fastest mode of the ideal transverse loop):
# 1.25 keeps the defaults' grid for the thesis gains (12.1 rad/s) and refines it 2.5x for
# the controller's (30 1/s); RK4 is stable to 2.8.
MAX_RATE_STEP = 1.25
COST_MEASURES = ("time", "path")


@dc.dataclass
class OptimizeConfig:
    robot_model: str = "irb1600"
    start: list[float] = dc.field(default_factory=lambda: [0.45, 0.0, 0.13])
    side: float = 0.1
    directions: list[list[float]] = dc.field(
        default_factory=lambda: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0],
                                 [0.0, -1.0, 0.0]])
    design_gains: str = "thesis"  # "thesis" (eqs 7.1-7.2) or "controller"
    end_tolerance: float = DEFAULT_END_TOLERANCE
    grid_ratio: float = 1.05  # geometric grid towards both ends
    grid_step: float = 2.5e-4  # m, uniform grid in the middle
    constraint_points: int = 201  # grid of the speed / acceleration constraints
    alpha0_bounds: list[float] = dc.field(default_factory=lambda: [1e-8, 1e-5])  # eq 5.44
    h_min_mid: float = 0.0025  # m/s on (0.01, 0.09)
    mid_range: list[float] = dc.field(default_factory=lambda: [0.01, 0.09])  # m
    start_slope: float = 0.5  # 1/s, h'(0) >= this
    stop_slope: float = 0.5  # 1/s, h >= this * (L - theta) after mid_range, h'(L) <= -this
    limit_fraction: float = 0.99  # of the joint limits, on the constraint grid
    use_acceleration_limits: bool = True  # sec 8.2
    # rad/s^2: the envelope of the ABB MoveL ramps' peak joint accelerations on this square
    # (1.45, 0.34, 1.08 rad/s^2 on joints 1-3), rounded up; wrist joints are held.
    joint_acceleration_limits: list[float] = dc.field(
        default_factory=lambda: [1.5, 1.5, 1.5, 3.0, 3.0, 3.0])
    max_iterations: int = 300  # IPOPT iterations per solve, both quasi-Newton phases
    # IPOPT iterations with BFGS; a start not converged by then resumes with SR1 for the
    # rest of max_iterations (side_solve; 0: SR1 throughout)
    bfgs_iterations: int = 150
    tolerance: float = 1e-7  # IPOPT tol on the scaled problem
    distinct_tolerance: float = 2e-4  # m/s: two minima differ if their h differ by more
    peak_speed_guess: float = 0.05  # m/s, the single-start (thesis-like) initial guess
    # The cost's measure (the thesis does not print its cost: the equation after "The
    # problem to be optimized is:" is missing): "time", the time integral of the squared
    # wrist-centre deviation (dt = dtheta / h, m^2 s); "path", the same per unit path
    # (dtheta, m^3), where going slower buys decay per metre (docs/fidelity.md sec 3).
    cost_measure: str = "time"


def thesis_as_posed(cost_measure: str = "time", **overrides) -> OptimizeConfig:
    """Sec 5.4 as the thesis posed it (issue 16): its gains (eqs 7.1-7.2), the 10
    perturbations of Table 5.1, eqs 5.44-5.50, h >= 0.0025 m/s on (0.01, 0.09) and Table
    2.2's joint speeds -- and no joint-acceleration limit, which the thesis names as
    further work (sec 8.2: "constraints on the joint acceleration could be implemented").
    The cost's measure is not printed in the thesis: `cost_measure` ("time" or "path")."""
    return OptimizeConfig(**{"design_gains": "thesis", "use_acceleration_limits": False,
                             "cost_measure": cost_measure, **overrides})


# -- the problem data of one side ---------------------------------------------------------
def _grid(config: OptimizeConfig, fastest_rate: float) -> np.ndarray:
    """The theta grid; ratio and step are tightened so that every RK4 cell lasts at most
    MAX_RATE_STEP / fastest_rate seconds (a cell lasts about (ratio - 1) / slope near the
    corners and step / h in the middle, with slope >= start/stop_slope, h >= h_min_mid)."""
    slope = min(config.start_slope, config.stop_slope)
    dt = MAX_RATE_STEP / fastest_rate
    L = config.side
    r = 1.0 + min(config.grid_ratio - 1.0, slope * dt)
    step = min(config.grid_step, config.h_min_mid * dt)
    theta_end = L - config.end_tolerance
    # Geometric from 1e-10 m up to where the cells reach `step`, likewise back from the end.
    g_start = 1e-10 * r ** np.arange(int(np.ceil(np.log(step / (r - 1) / 1e-10) / np.log(r))))
    g_end = config.end_tolerance * (r ** np.arange(
        int(np.ceil(np.log(step / (r - 1) / config.end_tolerance) / np.log(r)))) - 1.0)
    a, b = g_start[-1], theta_end - g_end[-1]
    mid = np.linspace(a, b, max(2, int(np.ceil((b - a) / step)) + 1))
    grid = np.unique(np.r_[0.0, g_start, mid, theta_end - g_end[::-1]])
    return grid[(grid >= 0) & (grid <= theta_end)]


def design_gains(config: OptimizeConfig):
    from cornerlab.optimization.transverse import TransverseGains
    from cornerlab.systems.orbital_controller import OrbitalControllerConfig
    from cornerlab.systems.orbital_gains import THESIS_KD, THESIS_KP_AC

    if config.design_gains == "thesis":
        return TransverseGains.from_axis_form(THESIS_KP_AC, THESIS_KD)
    if config.design_gains == "controller":
        c = OrbitalControllerConfig()
        return TransverseGains.from_axis_form(c.kp_ac, c.kd)
    raise ValueError(f"optimize: design_gains must be 'thesis' or 'controller', got "
                     f"{config.design_gains!r}")


def fastest_transverse_rate(gains) -> float:
    """max |s| over the roots of s^2 + Kd s + Kp (the ideal loop's D1 modes), 1/s."""
    return float(max(np.abs(np.roots([1.0, kd, kp])).max()
                     for kp, kd in zip(gains.kp, gains.kd, strict=True)))


@dc.dataclass
class SideProblem:
    """Everything the cost and the constraints of one side need (pure numpy, picklable)."""

    side: int
    side_length: float
    theta: np.ndarray  # (N+1,) nodes
    theta_mid: np.ndarray  # (N,)
    A_parts: np.ndarray  # (5, 2N+1, 6, 6): A0..A4 at nodes (even) and midpoints (odd)
    J: np.ndarray  # (N+1, 3, 3) wrist Jacobian at the nodes
    x0: np.ndarray  # (6, P) initial transverse states (columns = perturbations)
    powers: np.ndarray  # (2N+1, 8) theta^i at all points
    dpowers: np.ndarray  # (2N+1, 8) i theta^(i-1)
    c_theta: np.ndarray  # the base grid of the speed / acceleration constraints
    qd_max: np.ndarray  # (6,)
    qdd_max: np.ndarray  # (6,)
    config: OptimizeConfig
    params: object  # RobotParams (the belief), for phi at added constraint points
    p0: np.ndarray
    u: np.ndarray

    def path_derivatives(self, theta):
        """phi', phi'' (M, 3) at theta."""
        from cornerlab.kinematics.wrist3dof import LinePath

        _, dphi, ddphi = LinePath(self.params, self.p0, self.u).evaluate(
            np.asarray(theta, float), order=2)
        return dphi, ddphi


def build_side_problem(params, config: OptimizeConfig, side: int) -> SideProblem:
    from cornerlab.kinematics.wrist3dof import LinePath
    from cornerlab.optimization.transverse import (
        table_5_1_perturbations,
        transverse_initial_state,
        transverse_terms,
    )
    from cornerlab.planning.square import SquareConfig
    from cornerlab.systems.theta_projection import SideProjection

    square = SquareConfig(start=list(config.start), side=config.side,
                          directions=[list(d) for d in config.directions])
    p0, u = square.sides()[side]
    path = LinePath(params, p0, u)
    projection = SideProjection(params, p0, u)
    if config.cost_measure not in COST_MEASURES:
        raise ValueError(f"optimize: cost_measure must be one of {COST_MEASURES}, got "
                         f"{config.cost_measure!r}")
    gains = design_gains(config)
    theta = _grid(config, fastest_transverse_rate(gains))
    theta_mid = 0.5 * (theta[1:] + theta[:-1])
    points = np.empty(2 * len(theta) - 1)
    points[0::2], points[1::2] = theta, theta_mid
    terms = transverse_terms(path, projection, points)
    m = len(points)
    A = np.zeros((5, m, 6, 6))
    A[0, :, :3, 3:] = terms.Pi
    A[0, :, 3:, :3] = -np.diag(gains.kp)
    A[0, :, 3:, 3:] = -np.diag(gains.kd)
    A[1, :, :3, :3] = -terms.dphi[:, :, None] * terms.s[:, None, :]
    A[1, :, 3:, 3:] = -terms.ddphi[:, :, None] * terms.dP[:, None, :]
    A[2, :, 3:, :3] = -terms.ddphi[:, :, None] * terms.s[:, None, :]
    A[3, :, 3:, :3] = -terms.dphi[:, :, None] * terms.s[:, None, :]
    A[4, :, 3:, 3:] = -terms.dphi[:, :, None] * terms.dP[:, None, :]
    x0 = transverse_initial_state(terms, table_5_1_perturbations(), 0).T
    i = np.arange(NUM_ALPHAS)
    powers = points[:, None] ** i
    dpowers = np.zeros_like(powers)
    dpowers[:, 1:] = i[1:] * points[:, None] ** (i[1:] - 1)
    c_theta = np.linspace(0.0, config.side, config.constraint_points)
    qd_max = np.array([j.velocity_limit for j in params.joints], float)
    qdd_max = np.asarray(config.joint_acceleration_limits, float)
    if qdd_max.shape != (params.num_joints,) or np.any(qdd_max <= 0):
        raise ValueError(f"optimize: joint_acceleration_limits must be {params.num_joints} "
                         f"values > 0 (rad/s^2), got {config.joint_acceleration_limits!r}")
    return SideProblem(side, config.side, theta, theta_mid, A, terms.J[0::2], x0, powers,
                       dpowers, c_theta, qd_max, qdd_max, config, params, np.asarray(p0),
                       np.asarray(u))


# -- cost and gradient --------------------------------------------------------------------------
def cost_and_gradient(problem: SideProblem, alphas, gradient=True):
    """The discretized cost (m^2 s) and its exact gradient wrt alpha (module docstring of
    optimization/motion_generator.py).

    Each RK4 cell is linear in X: X_{k+1} = Phi_k X_k with Phi_k the cell's RK4 transition
    matrix, built for all cells at once (batched 6x6 products), so the only sequential work
    is the chain of 6x6 products. The gradient is the adjoint of that chain (one backward
    pass), taken back through the RK4 stages to B at the grid points and through
    B(h, h') to alpha (reverse mode): exact for the discretized cost, as the forward
    sensitivities were, at a fraction of their cost.
    """
    a = np.asarray(alphas, float)
    h = problem.powers @ a
    dh = problem.dpowers @ a
    if np.any(h <= 0):
        k = int(np.argmax(h <= 0))
        raise ValueError(f"cost: h = {h[k]:.3g} m/s <= 0 at theta = "
                         f"{problem.powers[k, 1]:.6g} m")
    if not np.all(np.isfinite(h)) or not np.all(np.isfinite(dh)):
        raise ValueError("cost: non-finite h")
    A = problem.A_parts
    inv_h = 1.0 / h
    B = (A[0] * inv_h[:, None, None] + A[1] + A[2] * h[:, None, None]
         + A[3] * dh[:, None, None] + A[4] * (dh * inv_h)[:, None, None])
    theta = problem.theta
    w = np.zeros(len(theta))  # trapezoid weights in theta
    d = np.diff(theta)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    with np.errstate(over="ignore", invalid="ignore"):
        phi, stages = _rk4_transitions(B, d)
        X = _chain(phi, problem.x0)  # (N+1, 6, P)
        E = problem.J @ X[:, :3]  # (N+1, 3, P) wrist-centre deviations
        e2 = np.einsum("kip,kip->k", E, E)
        node_h = h[0::2]
        per_time = problem.config.cost_measure == "time"
        weight = w / node_h if per_time else w
        cost = float(np.sum(weight * e2))
        grad = np.zeros(NUM_ALPHAS)
        if gradient:
            # Explicit dependence through 1/h at the nodes (the time measure only).
            if per_time:
                grad = -np.einsum("k,ki->i", w * e2 / node_h**2, problem.powers[0::2])
            # Adjoint of the chain: lam_k = dc/dX_k + Phi_k^T lam_{k+1}; then
            # dc/dPhi_k = lam_{k+1} X_k^T, taken back through the RK4 stages to B at
            # the grid points, and through B(h, h') to alpha.
            G = np.zeros_like(X)
            G[:, :3] = 2.0 * weight[:, None, None] * (
                np.swapaxes(problem.J, 1, 2) @ E)
            lam = _adjoint(phi, G)
            Q = lam[1:] @ np.swapaxes(X[:-1], 1, 2)  # (N, 6, 6)
            B_bar = _rk4_transitions_adjoint(B, stages, d, Q)  # (2N+1, 6, 6)
            dB_dh = (-A[0] * (inv_h**2)[:, None, None] + A[2]
                     - A[4] * (dh * inv_h**2)[:, None, None])
            dB_ddh = A[3] + A[4] * inv_h[:, None, None]
            h_bar = np.einsum("pab,pab->p", B_bar, dB_dh)
            dh_bar = np.einsum("pab,pab->p", B_bar, dB_ddh)
            grad = grad + h_bar @ problem.powers + dh_bar @ problem.dpowers
    if not np.isfinite(cost) or not np.all(np.isfinite(grad)):
        raise ValueError("cost: the propagation diverged (a grid cell too long for the "
                         "transverse dynamics: h too small there)")
    return cost, grad


def _rk4_transitions(B, d):
    """Phi_k (N, 6, 6) of the RK4 step over cell k with B at its start (B[2k]), middle
    (B[2k+1]) and end (B[2k+2]), and the stage matrices (M1..M4) for the derivatives."""
    B0, Bm, B1 = B[0:-1:2], B[1::2], B[2::2]
    s = d[:, None, None]
    eye = np.eye(B.shape[-1])
    M1 = B0
    M2 = Bm @ (eye + 0.5 * s * M1)
    M3 = Bm @ (eye + 0.5 * s * M2)
    M4 = B1 @ (eye + s * M3)
    return eye + s / 6.0 * (M1 + 2.0 * M2 + 2.0 * M3 + M4), (M1, M2, M3)


def _rk4_transitions_adjoint(B, stages, d, Q):
    """Reverse mode through `_rk4_transitions`: given Phi_bar_k = Q_k (the cost's
    derivative wrt each cell's transition matrix), the derivative wrt B at every grid
    point (2N+1, 6, 6) (B[2k] is shared by cells k-1 and k)."""
    M1, M2, M3 = stages
    Bm, B1 = B[1::2], B[2::2]
    s = d[:, None, None]
    eye = np.eye(B.shape[-1])
    T = np.swapaxes
    P1, P2, P3 = eye + 0.5 * s * M1, eye + 0.5 * s * M2, eye + s * M3
    M4_bar = s / 6.0 * Q
    B1_bar = M4_bar @ T(P3, 1, 2)
    M3_bar = s / 3.0 * Q + s * (T(B1, 1, 2) @ M4_bar)
    M2_bar = s / 3.0 * Q + 0.5 * s * (T(Bm, 1, 2) @ M3_bar)
    Bm_bar = M3_bar @ T(P2, 1, 2) + M2_bar @ T(P1, 1, 2)
    B0_bar = s / 6.0 * Q + 0.5 * s * (T(Bm, 1, 2) @ M2_bar)
    B_bar = np.zeros_like(B)
    B_bar[0:-1:2] += B0_bar
    B_bar[1::2] = Bm_bar
    B_bar[2::2] += B1_bar
    return B_bar


def _chain(phi, x0):
    """X_0 = x0, X_{k+1} = Phi_k X_k: (N+1, 6, P)."""
    X = np.empty((len(phi) + 1,) + x0.shape)
    X[0] = x0
    for k in range(len(phi)):
        X[k + 1] = phi[k] @ X[k]
    return X


def _adjoint(phi, G):
    """lam_N = G_N, lam_k = G_k + Phi_k^T lam_{k+1}: (N+1, 6, P)."""
    lam = np.empty_like(G)
    lam[-1] = G[-1]
    for k in range(len(phi) - 1, -1, -1):
        lam[k] = G[k] + phi[k].T @ lam[k + 1]
    return lam


# -- constraints ----------------------------------------------------------------------------------
def linear_constraint_rows(problem: SideProblem, points=None):
    """(A, lb, ub) of every linear constraint in alpha (module docstring); the joint
    speeds on ``points`` (default: the base constraint grid)."""
    c = problem.config
    L = problem.side_length
    i = np.arange(NUM_ALPHAS)
    rows, lbs, ubs = [], [], []

    def add(row, lb, ub):
        row = np.atleast_2d(row)
        rows.append(row)
        lbs.append(np.broadcast_to(np.asarray(lb, float), (len(row),)))
        ubs.append(np.broadcast_to(np.asarray(ub, float), (len(row),)))

    add(L ** i, 0.0, 0.0)  # h(L) = 0, eqs 5.48-5.50
    add(np.eye(NUM_ALPHAS)[1], c.start_slope, np.inf)  # h'(0) = alpha_1
    dL = np.zeros(NUM_ALPHAS)
    dL[1:] = i[1:] * L ** (i[1:] - 1)
    add(dL, -np.inf, -c.stop_slope)  # h'(L)
    th = np.union1d(problem.c_theta, problem.theta)
    V = th[:, None] ** i
    lo_mid, hi_mid = c.mid_range
    mid = (th > lo_mid) & (th < hi_mid)
    add(V[mid], c.h_min_mid, np.inf)
    early = th <= lo_mid
    add(V[early], c.alpha0_bounds[0], np.inf)
    late = (th >= hi_mid) & (th < L)
    add(V[late], c.stop_slope * (L - th[late]), np.inf)
    # Joint speeds: phi'_j(theta) h(theta) within the limits (wrist rows are 0).
    points = problem.c_theta if points is None else np.asarray(points, float)
    Vc = points[:, None] ** i
    dphi, _ = problem.path_derivatives(points)
    for j in range(3):
        add(dphi[:, j:j + 1] * Vc, -c.limit_fraction * problem.qd_max[j],
            c.limit_fraction * problem.qd_max[j])
    return np.vstack(rows), np.concatenate(lbs), np.concatenate(ubs)


def joint_accelerations(alphas, theta, dphi, ddphi):
    """a(theta) = phi'' h^2 + phi' h' h (eq 5.12), (M, 3)."""
    a = np.asarray(alphas, float)
    th = np.asarray(theta, float)
    h = np.polynomial.polynomial.polyval(th, a)
    dh = np.polynomial.polynomial.polyval(th, a[1:] * np.arange(1, NUM_ALPHAS))
    return ddphi * (h * h)[:, None] + dphi * (dh * h)[:, None]


def acceleration_values_and_jacobian(a, th, dphi, ddphi):
    i = np.arange(NUM_ALPHAS)
    V = th[:, None] ** i
    dV = np.zeros_like(V)
    dV[:, 1:] = i[1:] * th[:, None] ** (i[1:] - 1)
    h, dh = V @ a, dV @ a
    values = ddphi * (h * h)[:, None] + dphi * (dh * h)[:, None]  # (M, 3)
    jac = (ddphi[:, :, None] * (2 * h)[:, None, None] * V[:, None, :]
           + dphi[:, :, None] * (dh[:, None, None] * V[:, None, :]
                                 + h[:, None, None] * dV[:, None, :]))
    return values.ravel(), jac.reshape(-1, NUM_ALPHAS)


def check_constraints(params, config: OptimizeConfig, side: int, alphas, points: int = 20001):
    """Every constraint on a dense grid against the limits themselves; returns a list of
    violation messages (empty when all hold)."""
    from cornerlab.kinematics.wrist3dof import LinePath
    from cornerlab.planning.square import SquareConfig

    a = np.asarray(alphas, float)
    L = config.side
    square = SquareConfig(start=list(config.start), side=L,
                          directions=[list(d) for d in config.directions])
    p0, u = square.sides()[side]
    path = LinePath(params, p0, u)
    th = np.linspace(0.0, L, points)
    h = np.polynomial.polynomial.polyval(th, a)
    out = []
    lo0, hi0 = config.alpha0_bounds
    if not lo0 <= a[0] <= hi0:
        out.append(f"alpha_0 = {a[0]:.3g} outside [{lo0}, {hi0}] (eq 5.44)")
    if abs(h[-1]) > 1e-9:
        out.append(f"h(L) = {h[-1]:.3g} m/s, not 0 (eq 5.29)")
    if a[1] < config.start_slope - 1e-9:
        out.append(f"h'(0) = {a[1]:.3g} 1/s below {config.start_slope}")
    dh_end = float(np.sum(a[1:] * np.arange(1, NUM_ALPHAS) * L ** np.arange(NUM_ALPHAS - 1)))
    if dh_end > -config.stop_slope + 1e-9:
        out.append(f"h'(L) = {dh_end:.3g} 1/s above {-config.stop_slope}")
    mid = (th > config.mid_range[0]) & (th < config.mid_range[1])
    if np.any(h[mid] < config.h_min_mid - 1e-9):
        out.append(f"h = {h[mid].min():.4g} m/s below {config.h_min_mid} inside "
                   f"{config.mid_range}")
    if np.any(h[:-1] <= 0):
        out.append(f"h <= 0 at theta = {th[:-1][h[:-1] <= 0][0]:.5f} m")
    _, dphi, _ = path.evaluate(th, order=2)
    qd = np.abs(dphi * h[:, None])
    qd_max = np.array([j.velocity_limit for j in params.joints[:3]])
    for j in range(3):
        if qd[:, j].max() > qd_max[j]:
            out.append(f"joint {j + 1} speed {qd[:, j].max():.4f} rad/s above its limit "
                       f"{qd_max[j]} rad/s (Table 2.2)")
    if config.use_acceleration_limits:
        _, dphi_d, ddphi_d = path.evaluate(th, order=2)
        acc = np.abs(joint_accelerations(a, th, dphi_d, ddphi_d))
        qdd_max = np.asarray(config.joint_acceleration_limits, float)[:3]
        for j in range(3):
            if acc[:, j].max() > qdd_max[j]:
                out.append(f"joint {j + 1} acceleration {acc[:, j].max():.4f} rad/s^2 above "
                           f"{qdd_max[j]} rad/s^2")
    return out


def dense_violations(problem: SideProblem, alphas, points: int = 4001):
    """theta of the worst dense-grid excess of each violated speed/acceleration limit."""
    th = np.linspace(0.0, problem.side_length, points)
    dphi, ddphi = problem.path_derivatives(th)
    h = np.polynomial.polynomial.polyval(th, alphas)
    excess = [np.abs(dphi * h[:, None]) / problem.qd_max[:3] - 1.0]
    if problem.config.use_acceleration_limits:
        excess.append(np.abs(joint_accelerations(alphas, th, dphi, ddphi))
                      / problem.qdd_max[:3] - 1.0)
    out = []
    for e in excess:
        for j in range(3):
            if e[:, j].max() > -1e-4:  # within 0.01 % of the limit or beyond
                out.append(th[int(np.argmax(e[:, j]))])
    return np.array(out)



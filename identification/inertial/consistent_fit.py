"""Physically consistent identification of a robot's rigid-body parameters from runs.

Model of the applied joint torque (joint side, N m), linear in the unknowns x:

    tau = W(q, qd, qdd) alpha + diag(Ir) qdd + F(qd) phi + S(q) s

* alpha: every body's 10 lumped inertial parameters (identification/inertial/regressor.py);
* Ir: the drives' reflected inertia N^2 J_m;
* phi: per joint [Coulomb level for qd > 0, for qd < 0, viscous for qd > 0, for qd < 0],
  with the belief's Stribeck shape and zero-crossing width (systems/robot_friction.py);
* s: optional balancer torques [sin q_j, cos q_j] on chosen joints (systems/static_torque.py).

The fit (``fit_inertial_parameters``) is maximum a posteriori with physical constraints:

    min  sum_rows ((tau - A x) / sigma_joint)^2 + w sum_k ((x_k - x0_k) / sigma_prior_k)^2
    s.t. J(alpha_b) >= 0 (PSD) for every body b  (the 4x4 pseudo-inertia, Wensing et al.),
         mass_b within [lo, hi] x belief mass,  Ir >= 0,  phi >= 0,

a MathematicalProgram with a quadratic cost and linear-matrix-inequality constraints,
solved by Clarabel (SCS if Clarabel is absent), both shipped in pip drake. sigma_prior
states the prior's weight: per mass a fraction of the belief's, per first moment the
belief's mass times a length, per inertia a fraction of the belief's trace about Bo.

Beside it, plain least squares (no prior, no constraints: the data's minimum-norm step from
the belief), and the count of its physically impossible results. The base parameters (the
combinations the data identify, regressor.base_parameters of the stacked rows) carry a
covariance: the Gauss-Markov one scaled by the residual's integrated autocorrelation (the
filtered derivatives make neighbouring samples' errors correlated).
"""

import dataclasses as dc

import numpy as np

from cornerlab.identification.inertial.regressor import (
    PARAM_NAMES,
    InertialRegressor,
    base_parameters,
    pseudo_inertia,
)

FRICTION_NAMES = ("coulomb_pos", "coulomb_neg", "viscous_pos", "viscous_neg")


@dc.dataclass
class InertialFitConfig:
    prior_mass_relative: float = 0.25  # sigma of each body's mass, fraction of the belief's
    prior_com: float = 0.05  # m: sigma of each first moment = belief mass x this length
    prior_inertia_relative: float = 0.5  # sigma of each inertia entry, x trace(I_Bo) / 2
    prior_rotor_relative: float = 0.5  # sigma of N^2 J_m, fraction of the belief's
    # sigma of each friction level (N m; N m s/rad for viscous) and of each balancer
    # amplitude (N m), as fractions of the joint's torque limit: the prior scales with the
    # drive (an IRB 1600 axis 2: 70 N m and 350 N m; a KR300 axis 2: 1337 and 6686 N m).
    prior_friction_fraction: float = 0.1
    prior_static_torque_fraction: float = 0.5
    prior_weight: float = 1.0  # multiplies the whole prior term
    mass_bounds_relative: list[float] = dc.field(default_factory=lambda: [0.3, 3.0])
    tool_mass_max: float = 20.0  # kg: upper bound of the tool body's mass
    friction: bool = True
    rotor_inertia: bool = True
    static_torque_joints: list[int] = dc.field(default_factory=list)
    subsample: int = 2  # every k-th sample of a run (neighbours carry little new information)
    # Savitzky-Golay window (samples) of the encoder derivatives: 7 (28 ms), not the
    # diagnosis' 15 (a cubic over 60 ms biases qdd at the excitation's speeds). Chosen by
    # the smallest in-sample least-squares torque residual on the twin's sine run (the
    # fitting data; 5..21 tried), then used unchanged on every robot.
    derivative_window: int = 7
    base_rel_tol: float = 1e-6  # rank tolerance of the base parameters (scaled columns)
    solver: str = "clarabel"  # or "scs"


def check_config(c: InertialFitConfig) -> None:
    """ValueError naming the field of an InertialFitConfig that cannot work."""
    for field in ("prior_mass_relative", "prior_com", "prior_inertia_relative",
                  "prior_rotor_relative", "prior_friction_fraction",
                  "prior_static_torque_fraction", "prior_weight", "tool_mass_max"):
        value = getattr(c, field)
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"inertial fit config: {field} must be a finite number > 0, "
                             f"got {value}")
    lo_hi = list(c.mass_bounds_relative)
    if len(lo_hi) != 2 or not 0 < lo_hi[0] <= 1 <= lo_hi[1]:
        raise ValueError(f"inertial fit config: mass_bounds_relative must be [lo, hi] with "
                         f"0 < lo <= 1 <= hi, got {lo_hi}")
    if int(c.subsample) < 1:
        raise ValueError(f"inertial fit config: subsample must be >= 1, got {c.subsample}")
    if int(c.derivative_window) < 5 or int(c.derivative_window) % 2 == 0:
        raise ValueError(f"inertial fit config: derivative_window must be odd and >= 5 "
                         f"samples, got {c.derivative_window}")


@dc.dataclass
class IdentificationData:
    """Stacked rows of one or more runs: y (R,) = A (R, nx) x, row_joint (R,) 0-based."""

    A: np.ndarray
    y: np.ndarray
    row_joint: np.ndarray
    n: int

    @classmethod
    def concat(cls, parts):
        return cls(np.vstack([p.A for p in parts]), np.concatenate([p.y for p in parts]),
                   np.concatenate([p.row_joint for p in parts]), parts[0].n)


class InertialModel:
    """The unknowns x of a belief: their names, the belief's values x0, the prior's sigmas,
    and the columns A(q, qd, qdd) that multiply them."""

    def __init__(self, belief, config: InertialFitConfig | None = None):
        self.config = config or InertialFitConfig()
        check_config(self.config)
        self.belief = belief.copy()
        self.regressor = InertialRegressor(self.belief)
        self.n = self.regressor.n
        self.num_bodies = len(self.regressor.bodies)
        names, x0 = list(self.regressor.names), list(self.regressor.alpha0)
        if self.config.rotor_inertia:
            names += [f"joint_{j}.reflected_inertia" for j in range(1, self.n + 1)]
            x0 += list(self.regressor.reflected_inertia)
        self._friction_shapes = self._friction_basis()
        if self.config.friction:
            for j in range(self.n):
                names += [f"joint_{j + 1}.{f}" for f in FRICTION_NAMES]
                x0 += list(self._friction_levels(j))
        for j in self.config.static_torque_joints:
            if not 1 <= j <= self.n:
                raise ValueError(f"static_torque_joints: joint {j} is not 1..{self.n}")
            names += [f"joint_{j}.sin_amplitude", f"joint_{j}.cos_amplitude"]
            x0 += self._static_amplitudes(j)
        self.names = names
        self.x0 = np.array(x0, float)
        self.sigma_prior = self._prior_sigmas()

    @property
    def num_inertial(self) -> int:
        return 10 * self.num_bodies

    def _friction_levels(self, j):
        if not self.belief.friction:
            return [0.0] * 4
        f = self.belief.friction[j]
        return [f.coulomb_pos, f.coulomb_neg, f.viscous_pos, f.viscous_neg]

    def _static_amplitudes(self, j):
        amp = [0.0, 0.0]
        for s in self.belief.effects.static_torques:
            if s.joint == j:
                amp[0] += s.sin_amplitude
                amp[1] += s.cos_amplitude
        return amp

    def _friction_basis(self):
        """Per joint and level, a JointFriction list with that level 1 and every other 0
        (the Stribeck bump scales with its Coulomb level as in the belief)."""
        from cornerlab.models.robot_params import JointFriction

        template = self.belief.friction or [JointFriction() for _ in range(self.n)]
        basis = []
        for f in template:
            ratio_p = f.static_pos / f.coulomb_pos if f.coulomb_pos > 0 else 1.0
            ratio_n = f.static_neg / f.coulomb_neg if f.coulomb_neg > 0 else 1.0
            zero = dict.fromkeys(JointFriction.LEVELS, 0.0)
            shapes = [dict(zero, coulomb_pos=1.0, static_pos=ratio_p),
                      dict(zero, coulomb_neg=1.0, static_neg=ratio_n),
                      dict(zero, viscous_pos=1.0), dict(zero, viscous_neg=1.0)]
            basis.append([dc.replace(f, **s) for s in shapes])
        return basis

    def _prior_sigmas(self):
        c = self.config
        sig = []
        for b in range(self.num_bodies):
            a = self.regressor.alpha0[10 * b:10 * b + 10]
            m, trace = a[0], a[4] + a[5] + a[6]
            sig += [c.prior_mass_relative * m] + [m * c.prior_com] * 3
            sig += [c.prior_inertia_relative * max(0.5 * trace, 1e-6)] * 6
        if c.rotor_inertia:
            sig += list(np.maximum(c.prior_rotor_relative * self.regressor.reflected_inertia,
                                   1e-6))
        limits = np.array([j.torque_limit for j in self.belief.joints])
        if c.friction:
            sig += list(np.repeat(c.prior_friction_fraction * limits, 4))
        sig += list(np.repeat(c.prior_static_torque_fraction
                              * limits[np.asarray(c.static_torque_joints, int) - 1], 2))
        return np.array(sig, float)

    def columns(self, q, qd, qdd, progress=False) -> np.ndarray:
        """A per sample: (N, n, nx)."""
        from cornerlab.systems.robot_friction import FrictionArrays

        W = self.regressor.stack(q, qd, qdd, progress=progress)
        blocks = [W]
        N, n = q.shape
        if self.config.rotor_inertia:
            R = np.zeros((N, n, n))
            R[:, np.arange(n), np.arange(n)] = qdd
            blocks.append(R)
        if self.config.friction:
            F = np.zeros((N, n, 4 * n))
            for j in range(n):
                for k, shape in enumerate(self._friction_shapes[j]):
                    F[:, j, 4 * j + k] = FrictionArrays([shape]).torque(qd[:, j:j + 1])[:, 0]
            blocks.append(F)
        if self.config.static_torque_joints:
            S = np.zeros((N, n, 2 * len(self.config.static_torque_joints)))
            for k, j in enumerate(self.config.static_torque_joints):
                # A torque ON the joint (static_torque.py) appears on the model side negated.
                S[:, j - 1, 2 * k] = -np.sin(q[:, j - 1])
                S[:, j - 1, 2 * k + 1] = -np.cos(q[:, j - 1])
            blocks.append(S)
        return np.concatenate(blocks, axis=2)

    def data_from_signals(self, sig, computation_delay, progress=False) -> IdentificationData:
        """Rows of one run's signals (diagnosis/signals.py): the torque applied over
        [t_k, t_k+1) against the interval mean of the model columns, every k-th sample."""
        from cornerlab.diagnosis.channels import applied_torque

        A = self.columns(sig.q, sig.qd, sig.qdd, progress=progress)
        A = 0.5 * (A + np.concatenate([A[1:], A[-1:]], axis=0))
        y = applied_torque(sig, computation_delay)
        keep = np.arange(0, len(y) - 1, max(1, int(self.config.subsample)))
        A, y = A[keep], y[keep]
        return IdentificationData(A.reshape(-1, A.shape[2]), y.reshape(-1),
                                  np.tile(np.arange(self.n), len(keep)), self.n)

    def data_from_runs(self, run_dirs, progress=False) -> IdentificationData:
        window = self.config.derivative_window
        return IdentificationData.concat([self.data_from_signals(
            *load_signals(d, self.belief, window), progress=progress) for d in run_dirs])

    # -- physical validity ------------------------------------------------------------
    def body_alpha(self, x, b):
        return np.asarray(x)[10 * b:10 * b + 10]

    def violations(self, x, tol=1e-9) -> list[str]:
        """Every physically impossible part of x, as text (empty: consistent)."""
        out = []
        for b, info in enumerate(self.regressor.bodies):
            a = self.body_alpha(x, b)
            lam = np.linalg.eigvalsh(pseudo_inertia(a)).min()
            scale = max(abs(a[0]), 1e-12)
            if a[0] <= 0:
                out.append(f"{info.name}: mass {a[0]:.4g} kg <= 0")
            if lam < -tol * scale:
                out.append(f"{info.name}: pseudo-inertia eigenvalue {lam:.3g} < 0")
        for name, value in zip(self.names[self.num_inertial:], x[self.num_inertial:],
                               strict=True):
            if name.endswith(("reflected_inertia", *FRICTION_NAMES)) and value < -tol:
                out.append(f"{name} = {value:.4g} < 0")
        return out


def load_signals(run_dir, belief, derivative_window=None):
    """(signals of the whole run, its computation delay) of a run folder; velocities and
    accelerations with the given Savitzky-Golay window (None: the diagnosis' own)."""
    from cornerlab.diagnosis.drive_settings import drive_settings
    from cornerlab.diagnosis.signals import signals_from_run, smooth_derivatives
    from cornerlab.runs.run_format import read_run

    run = read_run(run_dir)
    delay = drive_settings(run, where=str(run_dir)).log_axis_config().computation_delay_samples
    sig = signals_from_run(run, belief, holdout_fraction=0.0, estimate_clock=False,
                           name=str(run_dir))
    if derivative_window is not None:
        sig.qd, sig.qdd = smooth_derivatives(sig.q, sig.period, window=int(derivative_window))
    return sig, delay


@dc.dataclass
class InertialFit:
    x: np.ndarray  # the consistent (SDP) estimate
    x_ls: np.ndarray  # plain least squares
    x0: np.ndarray  # the belief
    names: list
    sigma_joint: np.ndarray  # per joint torque noise (N m), from the plain LS residual
    base: object  # regressor.BaseParameters of the weighted rows
    base_covariance: np.ndarray  # (r, r)
    correlation_factor: float  # the covariance's inflation for correlated residuals
    solver: str
    ls_violations: list
    sdp_violations: list

    def base_values(self, x) -> np.ndarray:
        return self.base.projection @ x

    @property
    def base_sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.base_covariance))


def _integrated_autocorrelation(r, max_lag=60):
    """1 + 2 sum of the residual's autocorrelation until it first drops below 0.05."""
    r = r - r.mean()
    var = r @ r
    if var <= 0:
        return 1.0
    total = 1.0
    for k in range(1, min(max_lag, len(r) // 4)):
        rho = (r[:-k] @ r[k:]) / var
        if rho < 0.05:
            break
        total += 2.0 * rho
    return total


def _whitened(data: IdentificationData, sigma_joint):
    w = 1.0 / sigma_joint[data.row_joint]
    return data.A * w[:, None], data.y * w


def fit_inertial_parameters(model: InertialModel, data: IdentificationData) -> InertialFit:
    """The consistent MAP fit, plain least squares beside it, base-parameter covariance."""
    cfg = model.config
    x0, D = model.x0, model.sigma_prior
    # Plain least squares: the data alone (the minimum-norm step from the belief in the
    # prior's units), no constraints. Its residual sets each joint's noise level.
    r0 = data.y - data.A @ x0
    dz, *_ = np.linalg.lstsq(data.A * D, r0, rcond=1e-10)
    x_ls = x0 + D * dz
    res = data.y - data.A @ x_ls
    sigma_joint = np.array([max(np.sqrt(np.mean(res[data.row_joint == j] ** 2)), 1e-6)
                            for j in range(data.n)])
    Aw, yw = _whitened(data, sigma_joint)
    x = _solve_sdp(model, Aw, yw, cfg)
    # Base parameters of the weighted rows and their covariance.
    base = base_parameters(Aw, rel_tol=cfg.base_rel_tol)
    AB = Aw[:, base.independent]
    resw = (yw - Aw @ x_ls).reshape(-1, data.n)
    factor = float(np.mean([_integrated_autocorrelation(resw[:, j]) for j in range(data.n)]))
    dof = max(len(yw) - base.rank, 1)
    s2 = float(np.sum((yw - Aw @ x_ls) ** 2) / dof)
    cov = np.linalg.pinv(AB.T @ AB) * s2 * factor
    return InertialFit(x=x, x_ls=x_ls, x0=x0.copy(), names=list(model.names),
                       sigma_joint=sigma_joint, base=base, base_covariance=cov,
                       correlation_factor=factor, solver=cfg.solver.lower(),
                       ls_violations=model.violations(x_ls), sdp_violations=model.violations(x))


def _solve_sdp(model: InertialModel, Aw, yw, cfg):
    """min ||Aw x - yw||^2 + w ||(x - x0) / sigma||^2 s.t. pseudo-inertias PSD, bounds.
    In the prior's units z = (x - x0) / sigma, so every variable is of order one."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram, ScsSolver

    x0, D = model.x0, model.sigma_prior
    nx = len(x0)
    AD = Aw * D
    r = yw - Aw @ x0
    scale = max(float(np.linalg.norm(AD, ord=2)) ** 2, 1.0)  # keeps the Hessian near 1
    Q = 2.0 * (AD.T @ AD + cfg.prior_weight * np.eye(nx)) / scale
    b = -2.0 * (AD.T @ r) / scale
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(nx, "z")
    prog.AddQuadraticCost(Q, b, z, is_convex=True)
    lo_rel, hi_rel = cfg.mass_bounds_relative
    for k, info in enumerate(model.regressor.bodies):
        sl = slice(10 * k, 10 * k + 10)
        a0, d = x0[sl], D[sl]
        F0 = pseudo_inertia(a0)
        Fi = [pseudo_inertia(np.eye(10)[i] * d[i]) for i in range(10)]
        prog.AddLinearMatrixInequalityConstraint([F0, *Fi], z[sl])
        m0 = a0[0]
        hi = cfg.tool_mass_max if info.name == model.belief.tool.name else hi_rel * m0
        prog.AddBoundingBoxConstraint((lo_rel * m0 - m0) / d[0], (hi - m0) / d[0], z[10 * k])
    for i, name in enumerate(model.names):
        if i >= model.num_inertial and name.endswith(("reflected_inertia", *FRICTION_NAMES)):
            prog.AddBoundingBoxConstraint(-x0[i] / D[i], np.inf, z[i])
    solver = {"clarabel": ClarabelSolver, "scs": ScsSolver}.get(cfg.solver.lower())
    if solver is None:
        raise ValueError(f"inertial fit: solver {cfg.solver!r} is not clarabel or scs")
    result = solver().Solve(prog)
    if not result.is_success():
        raise RuntimeError(f"inertial fit: {cfg.solver} failed ({result.get_solution_result()})")
    return x0 + D * result.GetSolution(z)


def torque_residual(data: IdentificationData, x) -> np.ndarray:
    """(R,) torque residual of parameters x on the rows."""
    return data.y - data.A @ x


def torque_gain(data: IdentificationData, x, x0) -> dict:
    """1 - RMS(model residual) / RMS(belief residual), pooled and per joint."""
    r, r0 = torque_residual(data, x), torque_residual(data, x0)

    def rms(v):
        return float(np.sqrt(np.mean(v ** 2)))

    per_joint = {}
    for j in range(data.n):
        m = data.row_joint == j
        per_joint[str(j + 1)] = {"rms_model": rms(r[m]), "rms_belief": rms(r0[m]),
                                 "gain": 1.0 - rms(r[m]) / max(rms(r0[m]), 1e-300)}
    return {"rms_model": rms(r), "rms_belief": rms(r0),
            "gain": 1.0 - rms(r) / max(rms(r0), 1e-300), "per_joint": per_joint}


def extended_robot(model: InertialModel, x):
    """The belief with the identified masses, centres of mass, inertias, reflected
    inertias (rotor inertia = Ir / N^2), friction levels and balancer torques of x."""
    from cornerlab.identification.inertial.regressor import spatial_from_lumped
    from cornerlab.models.effects import StaticTorqueParams

    robot = model.belief.copy()
    idx = {name: i for i, name in enumerate(model.names)}
    for k, info in enumerate(model.regressor.bodies):
        mass, com, inertia = spatial_from_lumped(model.body_alpha(x, k))
        target = robot.tool if info.name == robot.tool.name and k >= robot.num_joints \
            else robot.links[k]
        target.mass, target.com = float(mass), [float(c) for c in com]
        target.inertia = [float(i) for i in inertia]
    for j, joint in enumerate(robot.joints, start=1):
        key = f"joint_{j}.reflected_inertia"
        if key in idx:
            joint.rotor_inertia = max(float(x[idx[key]]), 0.0) / joint.gear_ratio ** 2
        if f"joint_{j}.coulomb_pos" in idx and robot.friction:
            f = robot.friction[j - 1]
            for name in FRICTION_NAMES:
                old = getattr(f, name)
                new = max(float(x[idx[f"joint_{j}.{name}"]]), 0.0)
                setattr(f, name, new)
                static = name.replace("coulomb", "static")
                if name.startswith("coulomb"):
                    setattr(f, static, getattr(f, static) * (new / old) if old > 0 else new)
    if model.config.static_torque_joints:
        robot.effects.static_torques = [
            s for s in robot.effects.static_torques
            if s.joint not in model.config.static_torque_joints]
        for j in model.config.static_torque_joints:
            robot.effects.static_torques.append(StaticTorqueParams(
                joint=j, sin_amplitude=float(x[idx[f"joint_{j}.sin_amplitude"]]),
                cos_amplitude=float(x[idx[f"joint_{j}.cos_amplitude"]])))
    robot.validate()
    return robot


def body_table(model: InertialModel, x) -> list[dict]:
    """Per body: mass, centre of mass, central inertia, the pseudo-inertia's smallest
    eigenvalue, and the joint that moves it."""
    from cornerlab.identification.inertial.regressor import spatial_from_lumped

    rows = []
    for k, info in enumerate(model.regressor.bodies):
        a = model.body_alpha(x, k)
        row = {"body": info.name, "joint": info.joint,
               "alpha": dict(zip(PARAM_NAMES, (float(v) for v in a), strict=True)),
               "pseudo_inertia_min_eigenvalue": float(np.linalg.eigvalsh(pseudo_inertia(a)).min())}
        if a[0] > 0:
            m, c, inertia = spatial_from_lumped(a)
            row.update(mass=float(m), com=[float(v) for v in c],
                       inertia=[float(v) for v in inertia])
        rows.append(row)
    return rows


def fit_inertial(run_dirs, belief, config: InertialFitConfig | None = None, progress=False):
    """(extended_belief, report_dict): the consistent fit on the runs, the robot file that
    carries it, the base parameters with their sigmas and combinations, the per-body
    table, and plain least squares' physically impossible results."""
    import time

    wall0 = time.perf_counter()
    model = InertialModel(belief, config)
    data = model.data_from_runs(run_dirs, progress=progress)
    fit = fit_inertial_parameters(model, data)
    extended = extended_robot(model, fit.x)
    combos = fit.base.combinations(fit.names)
    report = {
        "runs": [str(d) for d in run_dirs], "rows": int(len(data.y)),
        "solver": fit.solver, "config": dc.asdict(model.config),
        "sigma_joint_N_m": fit.sigma_joint.tolist(),
        "correlation_factor": fit.correlation_factor,
        "base_parameters": [{"combination": c, "value": float(v), "sigma": float(s),
                             "belief": float(b0)}
                            for c, v, s, b0 in zip(combos, fit.base_values(fit.x),
                                                   fit.base_sigma, fit.base_values(fit.x0),
                                                   strict=True)],
        "bodies": body_table(model, fit.x),
        "least_squares_violations": fit.ls_violations,
        "sdp_violations": fit.sdp_violations,
        "fit_torque_gain": torque_gain(data, fit.x, fit.x0),
        "wall_seconds": time.perf_counter() - wall0,
    }
    return extended, report

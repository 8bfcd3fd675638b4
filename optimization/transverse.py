r"""Transverse linearization of the orbital inverse-dynamics loop (thesis eqs 5.8-5.24).

Closed loop: the robot M qdd + C qd + G = tau (eq 5.1) under the law of eq 5.11,

    tau = M(q) [a(theta) - Kp y - Kd w] + C(q, qd) qd + G(q),   theta = P(q),

with y = q - phi(theta), w = qd - phi'(theta) h(theta) (eq 5.8). The variations
x = (dy, dw) along the nominal motion obey dx/dt = A(t) x with (eqs 5.14-5.18)

    A = D1 + D2,   D1 = [[0, 0], [-Kp, -Kd]],   D2 T = C,
    T = [[I - phi' dP, 0], [-F1 dP, I]],
    C = [[-F1 dP - phi' F2, I - phi' dP], [-F1 F2, -F1 dP]],
    F1 = phi'' h + phi' h',   F2 = qd^T d2P - h' dP    (eqs 5.22, 5.23; qd = phi' h),

where dP, d2P are P's gradient and Hessian at q = phi(theta). T maps (dq, dqd) to
(dy, dw); C is d/dt (dy, dw) in terms of (dq, dqd). The copy of the thesis prints only
the first block row of C; the second row follows the same way from
dw/dt = qdd - F1 theta' (derivation: optimization/README.md). T has
rank 5 (the time shift of the nominal, (dq, dqd) = (phi', F1), is not transverse),
so D2 is solved by least squares (numpy.linalg.lstsq), as in the thesis.

Closed form. With Pi = I - phi' dP (a projector: dP phi' = 1), kappa = phi'^T d2P phi'
and s = phi'^T d2P - kappa dP, one exact solution of D2 T = C is

    A = [[-h phi' s,          Pi                ],
         [-Kp - h F1 s,       -Kd - F1 dP       ]],

which ``transverse_matrix`` evaluates vectorized (tests check it against the
least-squares A on the range of T). It shows how h enters: through h, h' only, and
the plant's M, C, G not at all -- an exact-model inverse-dynamics loop cancels them
(qdd = a - Kp y - Kd w). The nonlinear check (``simulate_ideal_loop``) therefore uses
the 3-DOF plant's M3, C3v, G3 on both sides of eq 5.11 and compares.

Perturbations are consistent when dP dy = 0 (P(phi(theta) + y) = theta to first
order): ``transverse_initial_state`` removes the along-path component of a joint
perturbation (dy = Pi dq), which is a mere shift of theta. The path error, the
wrist centre's distance to the line, is |J dy| (J dy is normal to u since
u^T J = dP).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

# Table 5.1: initial perturbations of the wrist centre, mm (each under the data sheet's
# 0.13 mm path repeatability; the thesis' column values are millimetres).
TABLE_5_1_MM = np.array([
    [0.01, 0.0125, 0.12],
    [-0.1, 0.012, -0.0125],
    [0.1, -0.002, 0.01],
    [0.1, 0.07, 0.01],
    [-0.07, 0.001, -0.01],
    [0.012, 0.07, 0.01],
    [-0.012, 0.07, -0.01],
    [-0.1, -0.002, -0.01],
    [0.1, 0.07, -0.01],
    [0.1, -0.01, 0.07],
])


def table_5_1_perturbations() -> np.ndarray:
    """Table 5.1 in metres, (10, 3)."""
    return TABLE_5_1_MM * 1e-3


@dc.dataclass
class TransverseGains:
    """Kp (1/s^2) and Kd (1/s) of eq 5.11, diagonal (3 entries each)."""

    kp: list[float]
    kd: list[float]

    @classmethod
    def from_axis_form(cls, kp_ac, kd) -> TransverseGains:
        """Eq 6.3: Kp,ac = Kd^-1 Kp, so Kp = Kd Kp,ac."""
        kd = np.asarray(kd, float)
        return cls(kp=list(kd * np.asarray(kp_ac, float)), kd=list(kd))


@dc.dataclass
class TransverseTerms:
    """The h-independent geometry of A along a side, leading axis = theta samples."""

    theta: np.ndarray
    dphi: np.ndarray  # (m, 3)
    ddphi: np.ndarray  # (m, 3)
    dP: np.ndarray  # (m, 3)
    d2P: np.ndarray  # (m, 3, 3)
    Pi: np.ndarray  # (m, 3, 3) I - phi' dP
    s: np.ndarray  # (m, 3) phi'^T d2P - kappa dP
    J: np.ndarray  # (m, 3, 3) wrist-centre Jacobian at phi(theta)


def transverse_terms(path, projection, theta) -> TransverseTerms:
    """Geometry of one side. ``path``: LinePath; ``projection``: SideProjection of that side."""
    from cornerlab.kinematics.wrist3dof import wrist_center_jacobian

    theta = np.atleast_1d(np.asarray(theta, float))
    phi, dphi, ddphi = path.evaluate(theta, order=2)
    dP = projection.gradient(phi)
    d2P = projection.hessian(phi)
    Pi = np.eye(3) - dphi[:, :, None] * dP[:, None, :]
    kappa = np.einsum("mi,mij,mj->m", dphi, d2P, dphi)
    s = np.einsum("mi,mij->mj", dphi, d2P) - kappa[:, None] * dP
    return TransverseTerms(theta, dphi, ddphi, dP, d2P, Pi, s,
                           wrist_center_jacobian(projection.geometry, phi))


def transverse_matrix(terms: TransverseTerms, h, dh, gains: TransverseGains) -> np.ndarray:
    """A(theta) (m, 6, 6), closed form (module docstring)."""
    h = np.asarray(h, float).reshape(-1)
    dh = np.asarray(dh, float).reshape(-1)
    m = len(terms.theta)
    F1 = terms.ddphi * h[:, None] + terms.dphi * dh[:, None]
    A = np.zeros((m, 6, 6))
    A[:, :3, :3] = -h[:, None, None] * terms.dphi[:, :, None] * terms.s[:, None, :]
    A[:, :3, 3:] = terms.Pi
    A[:, 3:, :3] = (-np.diag(gains.kp)[None] -
                    h[:, None, None] * F1[:, :, None] * terms.s[:, None, :])
    A[:, 3:, 3:] = -np.diag(gains.kd)[None] - F1[:, :, None] * terms.dP[:, None, :]
    return A


def transverse_matrix_thesis(terms: TransverseTerms, h, dh, gains: TransverseGains):
    """A = D1 + D2 with D2 T = C solved by least squares at each theta (eqs 5.14-5.24)."""
    h = np.asarray(h, float).reshape(-1)
    dh = np.asarray(dh, float).reshape(-1)
    D1 = np.zeros((6, 6))
    D1[3:, :3] = -np.diag(gains.kp)
    D1[3:, 3:] = -np.diag(gains.kd)
    out = []
    eye = np.eye(3)
    for k in range(len(terms.theta)):
        dphi, dP, d2P = terms.dphi[k], terms.dP[k][None, :], terms.d2P[k]
        F1 = (terms.ddphi[k] * h[k] + dphi * dh[k])[:, None]  # (3, 1)
        qd = dphi * h[k]
        F2 = (qd @ d2P)[None, :] - dh[k] * dP  # (1, 3)
        Pi = eye - dphi[:, None] @ dP
        T = np.block([[Pi, np.zeros((3, 3))], [-F1 @ dP, eye]])
        C = np.block([[-F1 @ dP - dphi[:, None] @ F2, Pi], [-F1 @ F2, -F1 @ dP]])
        D2 = np.linalg.lstsq(T.T, C.T, rcond=None)[0].T
        out.append(D1 + D2)
    return np.array(out)


def transverse_initial_state(terms: TransverseTerms, dp, index: int = 0) -> np.ndarray:
    """(dy, dw) of wrist-centre perturbations dp (..., 3) m at theta sample ``index``.

    dq = J^-1 dp (the inverse kinematics to first order), dy = Pi dq (along-path part
    removed), dw = 0 (Table 5.1 perturbs positions only).
    """
    dp = np.asarray(dp, float)
    dq = np.linalg.solve(terms.J[index], dp.T).T
    dy = dq @ terms.Pi[index].T
    return np.concatenate([dy, np.zeros_like(dy)], axis=-1)


def path_error(terms: TransverseTerms, x, index=None) -> np.ndarray:
    """|J dy|: the wrist centre's distance to the line (m), x (..., 6) per theta sample."""
    J = terms.J if index is None else terms.J[index]
    return np.linalg.norm(np.einsum("...ij,...j->...i", J, x[..., :3]), axis=-1)


# -- the nonlinear check ----------------------------------------------------------------------
def simulate_ideal_loop(dynamics, motion, projection, gains: TransverseGains, q0, qd0,
                        t_end, t_eval=None, plant_dynamics=None, rtol=1e-10, atol=1e-13):
    """Integrate the continuous-time closed loop (eq 5.1 with eq 5.11) on the 3-DOF arm.

    ``dynamics`` (Arm3Dynamics) is the controller's model, ``plant_dynamics`` the robot
    (default: the same, an exact model). Returns (t, q, qd, theta).
    """
    from scipy.integrate import solve_ivp

    plant = plant_dynamics or dynamics
    kp, kd = np.asarray(gains.kp, float), np.asarray(gains.kd, float)

    def rhs(_t, x):
        q, qd = x[:3], x[3:]
        theta = float(projection.theta(q))
        ms = motion.evaluate(np.array([theta]))
        y = q - ms.phi[0]
        w = qd - ms.velocity[0]
        M = dynamics.M3(q)
        tau = M @ (ms.acceleration[0] - kp * y - kd * w) + dynamics.C3v(q, qd) + dynamics.G3(q)
        qdd = np.linalg.solve(plant.M3(q), tau - plant.C3v(q, qd) - plant.G3(q))
        return np.r_[qd, qdd]

    sol = solve_ivp(rhs, (0.0, t_end), np.r_[q0, qd0], t_eval=t_eval, rtol=rtol, atol=atol,
                    method="DOP853")
    if not sol.success:
        raise RuntimeError(f"closed-loop integration failed: {sol.message}")
    q, qd = sol.y[:3].T, sol.y[3:].T
    return sol.t, q, qd, projection.theta(q)


def transverse_coordinates(motion, projection, q, qd):
    """(theta, y, w) of eq 5.8 for states q, qd (..., 3)."""
    theta = projection.theta(q)
    ms = motion.evaluate(theta)
    return theta, q - ms.phi, qd - ms.velocity

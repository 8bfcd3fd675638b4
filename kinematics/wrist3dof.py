"""The 3-DOF model of thesis sections 4.2 and 5.3: the wrist centre as a function of q1..q3.

Fig 4.25's arm has links a1, a2, a3 and offset d1; in the 6-DOF DH table (Table 3.1)
its a3 is d4 = 0.6 m (a3 of the DH table is 0: the forearm runs along z3). Position,
Jacobian and Hessian are closed forms in the DH angles (kinematics/arm_geometry.py):

    p = R_z(t1) w,  w = (rho, 0, z),  rho = a1 + a2 cos t2 - d4 sin(t2 + t3),
                                       z  = d1 - a2 sin t2 - d4 cos(t2 + t3),

with t_i = sign_i q_i + theta_offset_i + zero_offset_i, so J = R_z(t1) K diag(sign),
K = [[0, rho_2, rho_3], [rho, 0, 0], [0, z_2, z_3]] (subscripts: partial derivatives
by t2, t3) and det K = rho a2 d4 cos t3: singular on the joint-1 axis (rho = 0) and
with the arm stretched or folded (cos t3 = 0).

Paths (``LinePath`` for the square's sides, eqs 5.30-5.42; ``CirclePath`` for the
circle of eq 4.21) give q(theta) = phi(theta) by the inverse of eqs 5.34-5.41 and its
exact derivatives by implicit differentiation of p(phi(theta)) = path(theta):

    dphi  = J^-1 path'                                   (J = dp/dq at phi)
    ddphi = J^-1 (path'' - sum_ij d2p/dq_i dq_j dphi_i dphi_j).

Everything is plain numpy and vectorized: theta (or q) may be a scalar or an array.
"""

from __future__ import annotations

import math

import numpy as np

from cornerlab.kinematics.arm_geometry import (
    ELBOW_SINGULAR_TOL,
    SHOULDER_SINGULAR_TOL,
    ArmGeometry,
    arm_geometry,
    arm_inverse_theta,
    arm_position_theta,
)
from cornerlab.models.robot_params import RobotParams

_ARM = slice(0, 3)


def _geometry(params_or_geometry: RobotParams | ArmGeometry) -> ArmGeometry:
    if isinstance(params_or_geometry, ArmGeometry):
        return params_or_geometry
    return arm_geometry(params_or_geometry)


def _q123(q123, what: str = "q123") -> np.ndarray:
    """(..., 3) joint array; complex values pass (complex-step checks in the tests)."""
    q = np.asarray(q123)
    if not np.iscomplexobj(q):
        q = q.astype(float)
    if q.ndim == 0 or q.shape[-1] != 3:
        raise ValueError(f"{what} must have 3 entries (q1, q2, q3) on its last axis, got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{what} has a non-finite entry: {q!r}")
    return q


def _arm_terms(g: ArmGeometry, t2, t3):
    """rho, z and their first and second partial derivatives by t2, t3."""
    c2, s2 = np.cos(t2), np.sin(t2)
    c23, s23 = np.cos(t2 + t3), np.sin(t2 + t3)
    rho = g.a1 + g.a2 * c2 - g.d4 * s23
    z = g.d1 - g.a2 * s2 - g.d4 * c23
    rho_2, rho_3 = -g.a2 * s2 - g.d4 * c23, -g.d4 * c23
    z_2, z_3 = -g.a2 * c2 + g.d4 * s23, g.d4 * s23
    rho_22, rho_23 = -g.a2 * c2 + g.d4 * s23, g.d4 * s23  # rho_33 = rho_23
    z_22, z_23 = g.a2 * s2 + g.d4 * c23, g.d4 * c23  # z_33 = z_23
    return rho, z, (rho_2, rho_3, z_2, z_3), (rho_22, rho_23, z_22, z_23)


def wrist_center_position(params, q123) -> np.ndarray:
    """Wrist centre (m, base frame) of joints q1..q3 (rad), shape (..., 3) -> (..., 3).

    The forward map of the 3-DOF model (fig 4.25 with a3 = d4); it is the origin of
    DH frame 4 whatever q4..q6. ``params`` is a RobotParams or an ArmGeometry.
    """
    g = _geometry(params)
    t = g.to_theta(_q123(q123), _ARM)
    return arm_position_theta(g, t[..., 0], t[..., 1], t[..., 2])


def wrist_center_jacobian(params, q123) -> np.ndarray:
    """dp/dq (..., 3, 3): row = x, y, z of the wrist centre, column = q1..q3 (m/rad)."""
    g = _geometry(params)
    t = g.to_theta(_q123(q123), _ARM)
    c1, s1 = np.cos(t[..., 0]), np.sin(t[..., 0])
    rho, _, (rho_2, rho_3, z_2, z_3), _ = _arm_terms(g, t[..., 1], t[..., 2])
    zero = np.zeros_like(rho)
    J = np.stack(
        [
            np.stack([-rho * s1, c1 * rho_2, c1 * rho_3], axis=-1),
            np.stack([rho * c1, s1 * rho_2, s1 * rho_3], axis=-1),
            np.stack([zero, z_2, z_3], axis=-1),
        ],
        axis=-2,
    )
    return J * g.sign[_ARM]  # d/dq_j = sign_j d/dt_j


def wrist_center_hessian(params, q123) -> np.ndarray:
    """d2p_k / dq_i dq_j as (..., 3, 3, 3) indexed [..., k, i, j] (m/rad^2)."""
    g = _geometry(params)
    t = g.to_theta(_q123(q123), _ARM)
    c1, s1 = np.cos(t[..., 0]), np.sin(t[..., 0])
    rho, _, (rho_2, rho_3, z_2, z_3), (rho_22, rho_23, z_22, z_23) = _arm_terms(
        g, t[..., 1], t[..., 2]
    )
    zero = np.zeros_like(rho)

    def sym(h11, h12, h13, h22, h23, h33):
        return np.stack(
            [
                np.stack([h11, h12, h13], axis=-1),
                np.stack([h12, h22, h23], axis=-1),
                np.stack([h13, h23, h33], axis=-1),
            ],
            axis=-2,
        )

    H = np.stack(
        [
            sym(-rho * c1, -s1 * rho_2, -s1 * rho_3, c1 * rho_22, c1 * rho_23, c1 * rho_23),
            sym(-rho * s1, c1 * rho_2, c1 * rho_3, s1 * rho_22, s1 * rho_23, s1 * rho_23),
            sym(zero, zero, zero, z_22, z_23, z_23),
        ],
        axis=-3,
    )
    sign = g.sign[_ARM]
    return H * sign[:, None] * sign[None, :]


def _elbow_bend(elbow: str, shoulder: str) -> tuple[int, int]:
    if elbow not in ("up", "down"):
        raise ValueError(f"elbow must be 'up' or 'down', got {elbow!r}")
    if shoulder not in ("front", "back"):
        raise ValueError(f"shoulder must be 'front' or 'back', got {shoulder!r}")
    s = 1 if shoulder == "front" else -1
    return s, (s if elbow == "up" else -s)


def inverse_3dof(params, xyz, elbow: str = "up", shoulder: str = "front") -> np.ndarray:
    """q1..q3 (rad) placing the wrist centre at xyz (m), shape (..., 3) -> (..., 3).

    Thesis eqs 5.34-5.41 with atan2 and the obtuse-shoulder correction (see
    ``arm_inverse_theta``). The thesis uses shoulder "front", elbow "up": at the
    square's start (0.45, 0, 0.13) it gives q = (0, 1.0592, 0.7031), inside Table 2.2.
    Each q_i is shifted by 2 pi into its limits where that fits (closest to 0),
    otherwise to the shift nearest the range. Raises ValueError (naming the sample)
    for a point out of reach or on the joint-1 axis.
    """
    g = _geometry(params)
    s, bend = _elbow_bend(elbow, shoulder)
    p = np.asarray(xyz, float)
    if p.ndim == 0 or p.shape[-1] != 3 or not np.all(np.isfinite(p)):
        raise ValueError(f"xyz must be finite (x, y, z) in m on its last axis, got shape {p.shape}")
    t = np.stack(arm_inverse_theta(g, p, s, bend), axis=-1)
    return g.wrap(g.to_q(t, _ARM), _ARM)


class WristPath:
    """A wrist-centre path p(theta) and its joint-space image q = phi(theta).

    Subclasses give ``position``, ``velocity`` (dp/dtheta) and ``acceleration``
    (d2p/dtheta2), each (..., 3) for theta of shape (...).
    """

    def __init__(self, params, elbow: str = "up", shoulder: str = "front"):
        self.geometry = _geometry(params)
        self.elbow, self.shoulder = elbow, shoulder
        self._shoulder, self._bend = _elbow_bend(elbow, shoulder)

    def position(self, theta) -> np.ndarray:
        raise NotImplementedError

    def velocity(self, theta) -> np.ndarray:
        raise NotImplementedError

    def acceleration(self, theta) -> np.ndarray:
        raise NotImplementedError

    def phi(self, theta) -> np.ndarray:
        """q1..q3 (rad) on the path, (..., 3) (eq 5.42)."""
        return self.evaluate(theta, order=0)[0]

    def dphi(self, theta) -> np.ndarray:
        """dq/dtheta (rad per unit of theta), (..., 3)."""
        return self.evaluate(theta, order=1)[1]

    def ddphi(self, theta) -> np.ndarray:
        """d2q/dtheta2, (..., 3)."""
        return self.evaluate(theta, order=2)[2]

    def evaluate(self, theta, order: int = 2) -> tuple:
        """(phi, dphi, ddphi) up to ``order`` (the rest None), sharing one inverse solve."""
        g = self.geometry
        theta = np.asarray(theta, float)
        t1, t2, t3 = arm_inverse_theta(g, self.position(theta), self._shoulder, self._bend)
        q = g.wrap(g.to_q(np.stack([t1, t2, t3], axis=-1), _ARM), _ARM)
        if order < 1:
            return q, None, None
        rho, z, (rho_2, rho_3, z_2, z_3), (rho_22, rho_23, z_22, z_23) = _arm_terms(g, t2, t3)
        det = rho_2 * z_3 - rho_3 * z_2  # = -a2 d4 cos t3
        if np.any(np.abs(rho) < SHOULDER_SINGULAR_TOL) or np.any(
            np.abs(det) < ELBOW_SINGULAR_TOL * g.a2 * g.d4
        ):
            raise ValueError(
                "path passes a singularity of the 3-DOF arm (wrist centre on the joint-1 axis "
                "or arm stretched/folded, cos theta3 = 0): dphi is unbounded there"
            )
        c1, s1 = np.cos(t1), np.sin(t1)

        def solve_k(w1, w2, w3):
            # K^-1 w with K = [[0, rho_2, rho_3], [rho, 0, 0], [0, z_2, z_3]].
            return w2 / rho, (z_3 * w1 - rho_3 * w3) / det, (rho_2 * w3 - z_2 * w1) / det

        def unrotate(v):
            # R_z(t1)^T v: J = R_z(t1) K in DH angles.
            return c1 * v[..., 0] + s1 * v[..., 1], c1 * v[..., 1] - s1 * v[..., 0], v[..., 2]

        v1, v2, v3 = solve_k(*unrotate(self.velocity(theta)))
        dq = np.stack([v1, v2, v3], axis=-1) * g.sign[_ARM]
        if order < 2:
            return q, dq, None
        # Second-order term of p(t(theta)) in the rotated frame: R_z^T (d2p/dt2)(v, v)
        # = S^2 v1^2 w + 2 v1 S dw + d2w with S the z-rotation generator, w = (rho, 0, z).
        drho = rho_2 * v2 + rho_3 * v3
        d2rho = rho_22 * v2 * v2 + 2.0 * rho_23 * v2 * v3 + rho_23 * v3 * v3
        d2z = z_22 * v2 * v2 + 2.0 * z_23 * v2 * v3 + z_23 * v3 * v3
        a1, a2, a3 = unrotate(self.acceleration(theta))
        w1 = a1 - (d2rho - rho * v1 * v1)
        w2 = a2 - 2.0 * v1 * drho
        w3 = a3 - d2z
        ddq = np.stack(solve_k(w1, w2, w3), axis=-1) * g.sign[_ARM]
        return q, dq, ddq


class LinePath(WristPath):
    """Straight wrist-centre line p(theta) = p0 + theta u (eq 5.30), theta in m from p0.

    ``direction`` is normalised to the unit vector u. For a side of the thesis
    square, p0 = (0.45, 0, 0.13) and u = (1, 0, 0) (eqs 5.30-5.33).
    """

    def __init__(self, params, p0, direction, elbow: str = "up", shoulder: str = "front"):
        super().__init__(params, elbow, shoulder)
        self.p0 = np.asarray(p0, float).reshape(3)
        u = np.asarray(direction, float).reshape(3)
        norm = float(np.linalg.norm(u))
        if not (np.all(np.isfinite(self.p0)) and math.isfinite(norm)) or norm == 0.0:
            raise ValueError(
                f"LinePath needs a finite p0 and a non-zero direction, got {p0!r}, {direction!r}"
            )
        self.u = u / norm

    def position(self, theta) -> np.ndarray:
        return self.p0 + np.asarray(theta, float)[..., None] * self.u

    def velocity(self, theta) -> np.ndarray:
        return np.broadcast_to(self.u, np.shape(theta) + (3,))

    def acceleration(self, theta) -> np.ndarray:
        return np.zeros(np.shape(theta) + (3,))


class CirclePath(WristPath):
    """Horizontal circle of eq 4.21: p(theta) = (xc + R cos theta, yc + R sin theta, zc).

    theta is the angle (rad); the thesis' validation circle is xc = 0.6, zc = 0.13,
    R = 0.15 (eq 4.24), yc = 0 (eq 4.25 allows an offset). phi uses the general
    inverse (eqs 5.34-5.41): eq 4.26 as printed, h = xc - a1 + R cos theta, drops the
    y of the point (it should be sqrt(x^2 + y^2) - a1) and is not used.
    """

    def __init__(self, params, xc: float, zc: float, radius: float, yc: float = 0.0,
                 elbow: str = "up", shoulder: str = "front"):
        super().__init__(params, elbow, shoulder)
        if not all(math.isfinite(v) for v in (xc, yc, zc, radius)) or radius <= 0:
            raise ValueError(
                f"CirclePath needs finite xc, yc, zc and radius > 0, got radius {radius}"
            )
        self.center = np.array([xc, yc, zc], float)
        self.radius = float(radius)

    def _cos_sin(self, theta):
        theta = np.asarray(theta, float)
        return np.cos(theta), np.sin(theta), np.zeros_like(theta)

    def position(self, theta) -> np.ndarray:
        c, s, zero = self._cos_sin(theta)
        return self.center + self.radius * np.stack([c, s, zero], axis=-1)

    def velocity(self, theta) -> np.ndarray:
        c, s, zero = self._cos_sin(theta)
        return self.radius * np.stack([-s, c, zero], axis=-1)

    def acceleration(self, theta) -> np.ndarray:
        c, s, zero = self._cos_sin(theta)
        return self.radius * np.stack([-c, -s, zero], axis=-1)

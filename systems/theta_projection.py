"""theta = P(q): where along the current side the robot is (thesis eq 5.9, sec 5.1.2).

P is the 3-DOF model's wrist-centre forward kinematics projected on the side's
direction u and measured from the side's start corner p0 (the thesis' "x component
of the forward kinematics" for a side along x):

    P(q)      = u . (p(q1..q3) - p0)
    dP/dq     = u^T J(q)                  (eq 5.21)
    d2P/dq2   = sum_k u_k H_k(q)          (eq 5.24)

with p, J, H the closed forms of kinematics/wrist3dof.py. P(phi(theta)) = theta on the
side, so P "recovers the time evolution of theta*" (sec 5.1.2).

``SquareProjection`` keeps the side bookkeeping of the CalculateTheta block (sec 6.2):
the current side advances when theta reaches the side's end (L - end_tolerance, see
planning/orbital_motion.py); on the last side theta is just reported. The side index
itself is discrete state of the orbital controller: this class is stateless.
"""

from __future__ import annotations

import numpy as np

from cornerlab.kinematics.arm_geometry import arm_geometry
from cornerlab.kinematics.wrist3dof import (
    wrist_center_hessian,
    wrist_center_jacobian,
    wrist_center_position,
)


class SideProjection:
    """P, dP/dq and d2P/dq2 of one side (p0, u), vectorized over q (..., 3)."""

    def __init__(self, params, p0, direction):
        self.geometry = arm_geometry(params)  # built once: P is evaluated every sample
        self.p0 = np.asarray(p0, float).reshape(3)
        u = np.asarray(direction, float).reshape(3)
        norm = float(np.linalg.norm(u))
        if not norm > 0:
            raise ValueError(f"side direction must be non-zero, got {direction!r}")
        self.u = u / norm

    def theta(self, q123):
        """P(q) (m)."""
        return (wrist_center_position(self.geometry, q123) - self.p0) @ self.u

    def gradient(self, q123):
        """dP/dq (..., 3), m/rad."""
        return np.einsum("k,...ki->...i", self.u, wrist_center_jacobian(self.geometry, q123))

    def hessian(self, q123):
        """d2P/dq2 (..., 3, 3), m/rad^2."""
        return np.einsum("k,...kij->...ij", self.u, wrist_center_hessian(self.geometry, q123))


class SquareProjection:
    """P(q) for each side of a square and the rule that advances the current side."""

    def __init__(self, params, square, end_tolerance: float):
        self.sides = [SideProjection(params, p0, u) for p0, u in square.sides()]
        self.side_length = float(square.side)
        self.end_tolerance = float(end_tolerance)
        if not 0 <= self.end_tolerance < self.side_length:
            raise ValueError(f"end_tolerance {end_tolerance} m must be in [0, side length "
                             f"{self.side_length} m)")

    @property
    def num_sides(self) -> int:
        return len(self.sides)

    def locate(self, q123, side: int) -> tuple[int, float]:
        """(side, theta) after applying the advance rule once per finished side."""
        side = int(side)
        theta = float(self.sides[side].theta(q123))
        while theta >= self.side_length - self.end_tolerance and side < self.num_sides - 1:
            side += 1
            theta = float(self.sides[side].theta(q123))
        return side, theta

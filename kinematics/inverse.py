"""Analytic inverse kinematics by kinematic decoupling (thesis sec 3.1.3, eqs 3.25-3.53).

For robots of the IRB 1600 geometry class (kinematics/arm_geometry.py): the wrist
centre o_c = o - d6 R z (eq 3.28) fixes q1..q3 (eqs 3.31-3.40, four arm branches),
then R_3^6 = (R_0^3)^T R (eq 3.30) fixes q4..q6 (eqs 3.44-3.53, two wrist branches).
The formulas are re-derived for this DH table (the printed ones carry sign typos)
and every branch is verified by forward kinematics in tests/test_inverse_kinematics.py.

Branch names:
* shoulder "front": theta1 = atan2(y_c, x_c) (eq 3.31), x1 points towards the wrist
  centre; "back": theta1 + pi (eq 3.32), the arm reaches over its own base.
* elbow "up": the elbow above the shoulder-wrist line (when the wrist centre is ahead
  of the joint-2 axis), i.e. cos(theta3) > 0 with the shoulder front, < 0 with it
  back; "down" the other one. The nominal zero pose q = 0 is front / up.
* wrist "noflip": sin(theta5) of the sign that gives q5 >= 0 on the nominal wrist
  (theta_offset5 = pi, sign +1, so q5 in [0, pi)); "flip" the other, q5 < 0.

Joint values are wrapped by 2 pi into their position limits where a shift fits,
choosing the representation closest to 0 (joint 6, range +-6.98 rad, can have two
fitting representations: only the one closest to 0 is returned). Solutions outside
the limits are returned too, flagged with ``within_limits = False`` and the
violations.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from cornerlab.kinematics.arm_geometry import (
    ArmGeometry,
    arm_geometry,
    arm_inverse_theta,
)
from cornerlab.kinematics.joint_checks import limit_violations
from cornerlab.models.robot_params import RobotParams
from cornerlab.models.robot_plant import dh_transform

# The default flange orientation of ``ik_point``: flange axes parallel to the base axes
# (z6 = +z0 pointing up at the camera, x6 = +x0). It is the flange orientation of the
# pose q = (0, 0, 0, 0, -pi/2, 0) of the nominal IRB 1600: joint 5 flipped up.
DEFAULT_FLANGE_ROTATION = np.eye(3)
# Named flange orientations ``ik_point`` accepts: "up" (the default) and "down"
# (z6 = -z0, x6 = +x0: R_x(pi)). Low targets such as the thesis square (wrist centre at
# z = 0.13 m) need "down": "up" would bend joint 5 past its +-2.0071 rad limit there.
NAMED_FLANGE_ROTATIONS = {
    "up": DEFAULT_FLANGE_ROTATION,
    "down": np.diag([1.0, -1.0, -1.0]),
}
WRIST_SINGULAR_TOL = 1e-9  # |sin theta5| below which axes 4 and 6 are taken as aligned
_ROTATION_TOL = 1e-6  # how far a target rotation may be from orthonormal

_SHOULDERS = (("front", 1), ("back", -1))
_ELBOWS = ("up", "down")


@dc.dataclass
class IkSolution:
    """One inverse-kinematics branch: joint angles (rad) and what they are."""

    q: np.ndarray
    branch: dict
    within_limits: bool
    violations: list[str]
    notes: list[str] = dc.field(default_factory=list)

    def to_json(self) -> dict:
        return {
            "q": [float(v) for v in self.q],
            "branch": dict(self.branch),
            "within_limits": bool(self.within_limits),
            "violations": list(self.violations),
            "notes": list(self.notes),
        }


def _solution(params: RobotParams, q: np.ndarray, branch: dict, notes=()) -> IkSolution:
    violations = limit_violations(params, q)
    return IkSolution(np.asarray(q, float), branch, not violations, violations, list(notes))


def _arm_branches(g: ArmGeometry, p_wc: np.ndarray):
    """(branch, theta1..3) for every reachable arm branch; ValueError if none reaches."""
    found, errors = [], []
    for shoulder, s in _SHOULDERS:
        for elbow in _ELBOWS:
            bend = s if elbow == "up" else -s  # "up" is cos(theta3) * shoulder > 0
            try:
                t = arm_inverse_theta(g, p_wc, s, bend)
            except ValueError as err:
                if elbow == "up":  # the reach does not depend on the elbow
                    errors.append(str(err))
                continue
            found.append(({"shoulder": shoulder, "elbow": elbow}, np.array(t, float)))
    if not found:
        raise ValueError("; ".join(errors))
    return found


def _target_point(xyz, what: str) -> np.ndarray:
    p = np.asarray(xyz, float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{what} must be 3 finite numbers (x, y, z in m), got {xyz!r}")
    return p


def wrist_center_ik(params: RobotParams, p_wc) -> list[IkSolution]:
    """q1..q3 (IkSolution.q of length 3) placing the wrist centre at p_wc (m, base frame).

    Up to four branches, shoulder front/back x elbow up/down (eqs 3.31-3.40); a
    shoulder whose annulus [|a2 - d4|, a2 + d4] around the joint-2 axis misses p_wc
    contributes none. Raises ValueError when no branch reaches p_wc or p_wc is on
    the joint-1 axis.
    """
    g = arm_geometry(params)
    p = _target_point(p_wc, "wrist centre target")
    solutions = []
    for branch, theta in _arm_branches(g, p):
        q = g.wrap(g.to_q(theta, slice(0, 3)), slice(0, 3))
        solutions.append(_solution(params, q, branch))
    return solutions


def _rotation_3_from_theta(g: ArmGeometry, t123) -> np.ndarray:
    R = np.eye(3)
    for theta, alpha in zip(t123, g.alpha[:3], strict=True):
        R = R @ dh_transform(theta, 0.0, 0.0, alpha)[:3, :3]
    return R


def _wrist_thetas(g: ArmGeometry, R36: np.ndarray):
    """(flip label, theta4..6, notes) for both wrist branches from R_3^6 (eqs 3.41-3.53).

    With alpha4 = alpha5 = pi/2 the third column of R_3^6 = A4 A5 A6 is
    (cos t4 sin t5, sin t4 sin t5, -cos t5), so t5 = atan2(+-sqrt(r13^2 + r23^2), -r33)
    and t4 = atan2(r23, r13) (or both negated when sin t5 < 0). t6 then follows from
    R_z(t6) = (A4 A5)^T R_3^6, which also holds at the wrist singularity.
    """
    s5 = math.hypot(R36[0, 2], R36[1, 2])
    singular = s5 < WRIST_SINGULAR_TOL
    # The sign of sin(t5) for which q5 >= 0 on the nominal wrist (offset pi, sign +1).
    noflip_sign = 1.0 if g.sign[4] * math.cos(g.offset[4]) >= 0 else -1.0
    out = []
    for label, sigma in (("noflip", noflip_sign), ("flip", -noflip_sign)):
        notes = []
        if singular:
            # Axes 4 and 6 aligned: only t4 + t6 (or t4 - t6) is fixed. Put q4 at 0
            # (flip: theta4 + pi) and let joint 6 take the whole rotation.
            t5 = math.atan2(0.0, -R36[2, 2])
            t4 = g.offset[3] + (0.0 if label == "noflip" else math.pi)
            notes.append(
                f"wrist singular (|sin theta5| = {s5:.2e}): q4 fixed, joint 6 takes the rotation"
            )
        else:
            t5 = math.atan2(sigma * s5, -R36[2, 2])
            t4 = math.atan2(sigma * R36[1, 2], sigma * R36[0, 2])
        R45 = dh_transform(t4, 0.0, 0.0, g.alpha[3])[:3, :3] @ dh_transform(
            t5, 0.0, 0.0, g.alpha[4]
        )[:3, :3]
        M = R45.T @ R36
        t6 = math.atan2(M[1, 0], M[0, 0])
        out.append((label, np.array([t4, t5, t6]), notes))
    return out


def _check_pose(X) -> np.ndarray:
    X = np.asarray(X, float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise ValueError(f"flange target must be a finite 4x4 pose matrix, got shape {X.shape}")
    R = X[:3, :3]
    err = np.max(np.abs(R.T @ R - np.eye(3)))
    if err > _ROTATION_TOL or np.linalg.det(R) < 0:
        raise ValueError(
            f"flange target rotation is not a proper rotation: |R^T R - I| = {err:.2e}, "
            f"det R = {np.linalg.det(R):.6f}"
        )
    return X


def ik_6dof(params: RobotParams, X_flange) -> list[IkSolution]:
    """All branches (shoulder x elbow x wrist flip, up to 8) putting DH frame 6 at X_flange.

    X_flange is the 4x4 pose of the flange in the base frame (m). The wrist centre is
    o - d6 R e_z (eq 3.28). Raises ValueError when the wrist centre is out of reach or
    on the joint-1 axis.
    """
    g = arm_geometry(params)
    X = _check_pose(X_flange)
    R, o = X[:3, :3], X[:3, 3]
    p_wc = o - g.d6 * R[:, 2]
    solutions = []
    for branch, t123 in _arm_branches(g, p_wc):
        R36 = _rotation_3_from_theta(g, t123).T @ R
        for label, t456, notes in _wrist_thetas(g, R36):
            q = g.wrap(g.to_q(np.concatenate([t123, t456])))
            solutions.append(_solution(params, q, {**branch, "wrist": label}, notes))
    return solutions


def ik_point(
    params: RobotParams,
    xyz,
    point: str = "wrist_center",
    orientation=None,
    q456=None,
) -> list[IkSolution]:
    """Joint solutions putting one point of the robot at xyz (m, base frame).

    point = "wrist_center": without ``orientation`` the 4 arm branches, q4..q6 = q456
    (default 0); with ``orientation`` (3x3 flange rotation) all 8 branches.
    point = "flange" or "tool" (the tracked tool point): all 8 branches for the flange
    rotation ``orientation``, by default ``DEFAULT_FLANGE_ROTATION``: flange z along
    +z of the base (the tool faces up, at the camera), x6 along +x0, the orientation
    of q = (0, 0, 0, 0, -pi/2, 0).
    ``orientation`` is a 3x3 rotation matrix (flange in base) or a name from
    ``NAMED_FLANGE_ROTATIONS`` ("up", "down").
    """
    p = _target_point(xyz, f"{point} target")
    if q456 is not None and (orientation is not None or point != "wrist_center"):
        raise ValueError("q456 only applies to point='wrist_center' without an orientation")
    if point == "wrist_center" and orientation is None:
        q_wrist = np.zeros(3) if q456 is None else np.asarray(q456, float).ravel()
        if q_wrist.shape != (3,) or not np.all(np.isfinite(q_wrist)):
            raise ValueError(f"q456 must be 3 finite angles (rad), got {q456!r}")
        return [
            _solution(params, np.concatenate([s.q, q_wrist]), s.branch)
            for s in wrist_center_ik(params, p)
        ]
    if orientation is None:
        orientation = "up"
    if isinstance(orientation, str):
        if orientation not in NAMED_FLANGE_ROTATIONS:
            raise ValueError(
                f"orientation {orientation!r} unknown, use one of {sorted(NAMED_FLANGE_ROTATIONS)} "
                "or a 3x3 rotation matrix"
            )
        orientation = NAMED_FLANGE_ROTATIONS[orientation]
    R = np.asarray(orientation, float)
    if R.shape != (3, 3):
        raise ValueError(f"orientation must be a 3x3 rotation matrix, got shape {R.shape}")
    g = arm_geometry(params)
    if point == "wrist_center":
        o = p + g.d6 * R[:, 2]
    elif point == "flange":
        o = p
    elif point == "tool":
        o = p - R @ np.asarray(params.tool.tracked_point, float)
    else:
        raise ValueError(f"point must be 'wrist_center', 'flange' or 'tool', got {point!r}")
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, o
    return ik_6dof(params, X)

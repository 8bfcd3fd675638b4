"""The IRB 1600 geometry class and the closed forms the analytic kinematics share.

The analytic inverse kinematics (kinematics/inverse.py) and the 3-DOF model
(kinematics/wrist3dof.py) hold for every robot whose DH table has the pattern of
thesis Table 3.1, whatever its lengths and joint offsets:

    alpha = (-pi/2, 0, -pi/2, +pi/2, +pi/2, 0),  d2 = d3 = 0,  a3 = 0,
    a4 = a5 = a6 = 0,  d5 = 0  (spherical wrist: axes 4, 5, 6 meet at one point),
    a2 > 0, d4 > 0.

a1, d1, a2, d4, d6, sign_i, theta_offset_i and zero_offset_i are free. Everything
here works on DH angles theta_i = sign_i q_i + theta_offset_i + zero_offset_i
(thesis eq 3.1); ``to_q`` / ``to_theta`` convert.

Arm geometry in DH angles (derived from eqs 3.6, 3.9, 3.10, 3.13): in the plane of
frame 1 (x1 horizontal along the arm, y1 = -z0 pointing down) the wrist centre sits
at (X, Y) = a2 (cos t2, sin t2) + d4 (-sin(t2 + t3), cos(t2 + t3)) from the joint-2
axis, so in the base frame

    p_wc = (rho cos t1, rho sin t1, z),  rho = a1 + X,  z = d1 - Y.

Its distance l = |(X, Y)| from the joint-2 axis obeys the law of cosines
l^2 = a2^2 + d4^2 - 2 a2 d4 sin t3, which bounds the reachable annulus to
[|a2 - d4|, a2 + d4].
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from cornerlab.models.robot_params import RobotParams

TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi
_ALPHA_PATTERN = (-_HALF_PI, 0.0, -_HALF_PI, _HALF_PI, _HALF_PI, 0.0)
_GEOMETRY_TOL = 1e-9  # m and rad: how far a parameter may sit from the class pattern
# Below these the wrist centre is on the joint-1 axis or the arm is stretched/folded.
SHOULDER_SINGULAR_TOL = 1e-9  # m
ELBOW_SINGULAR_TOL = 1e-12  # |cos t3| (dimensionless)


@dc.dataclass(frozen=True, eq=False)  # arrays inside: compare fields, not objects
class ArmGeometry:
    """The numbers of a robot of the IRB 1600 class (see the module docstring)."""

    name: str
    a1: float
    d1: float
    a2: float
    d4: float  # the "a3" of the thesis' 3-DOF model (fig 4.25): a3 of the DH table is 0
    d6: float
    alpha: tuple[float, ...]
    sign: np.ndarray  # (6,) +1 / -1
    offset: np.ndarray  # (6,) theta_offset + zero_offset, rad
    lower: np.ndarray  # (6,) position limits, rad
    upper: np.ndarray
    joint_names: tuple[str, ...]

    @property
    def reach_min(self) -> float:
        """Smallest distance of the wrist centre from the joint-2 axis, m."""
        return abs(self.a2 - self.d4)

    @property
    def reach_max(self) -> float:
        """Largest distance of the wrist centre from the joint-2 axis, m."""
        return self.a2 + self.d4

    def to_theta(self, q, joints=slice(0, 6)):
        """DH angles theta = sign q + theta_offset + zero_offset (eq 3.1), last axis = joints."""
        return self.sign[joints] * q + self.offset[joints]

    def to_q(self, theta, joints=slice(0, 6)):
        """Inverse of ``to_theta`` (sign is +-1, so it is its own inverse)."""
        return self.sign[joints] * (theta - self.offset[joints])

    def wrap(self, q, joints=slice(0, 6)):
        """Shift q by multiples of 2 pi into the joint range; see ``wrap_into_range``."""
        return wrap_into_range(q, self.lower[joints], self.upper[joints])


def arm_geometry(params: RobotParams) -> ArmGeometry:
    """Extract the class numbers, or raise ValueError naming the parameter that breaks it."""
    where = (
        f"robot {params.name!r} is not of the IRB 1600 geometry class the analytic "
        "kinematics assume"
    )
    if params.num_joints != 6:
        raise ValueError(f"{where}: it has {params.num_joints} joints, needs 6")
    required_zero = {(2, "d"), (3, "d"), (3, "a"), (4, "a"), (5, "a"), (5, "d"), (6, "a")}
    for i, jp in enumerate(params.joints, start=1):
        if abs(jp.alpha - _ALPHA_PATTERN[i - 1]) > _GEOMETRY_TOL:
            raise ValueError(
                f"{where}: joint {i} ({jp.name}) alpha = {jp.alpha:.6f} rad, "
                f"needs {_ALPHA_PATTERN[i - 1]:.6f} rad"
            )
        for field in ("d", "a"):
            value = getattr(jp, field)
            if (i, field) in required_zero and abs(value) > _GEOMETRY_TOL:
                raise ValueError(f"{where}: joint {i} ({jp.name}) {field} = {value} m, needs 0")
    j = params.joints
    if not (j[1].a > 0 and j[3].d > 0):
        raise ValueError(f"{where}: needs a2 > 0 and d4 > 0, got a2 = {j[1].a}, d4 = {j[3].d} m")
    if params.wrist_center_frame not in (4, 5):
        raise ValueError(
            f"{where}: wrist_center_frame = {params.wrist_center_frame}, the wrist centre is the "
            "common origin of DH frames 4 and 5"
        )
    return ArmGeometry(
        name=params.name,
        a1=float(j[0].a),
        d1=float(j[0].d),
        a2=float(j[1].a),
        d4=float(j[3].d),
        d6=float(j[5].d),
        alpha=tuple(float(jp.alpha) for jp in j),
        sign=np.array([jp.sign for jp in j], float),
        offset=np.array([jp.theta_offset + jp.zero_offset for jp in j], float),
        lower=np.array([jp.position_limits[0] for jp in j], float),
        upper=np.array([jp.position_limits[1] for jp in j], float),
        joint_names=tuple(jp.name for jp in j),
    )


def wrap_into_range(q, lower, upper):
    """q + 2 pi k: the shift that lies in [lower, upper] and is closest to 0.

    When no shift fits, the one closest to the range (the caller flags the limit
    violation). Broadcasts over arrays.
    """
    q = np.asarray(q, float)
    k_lo = np.ceil((lower - q) / TWO_PI)  # smallest k with q + 2 pi k >= lower
    k_hi = np.floor((upper - q) / TWO_PI)  # largest k with q + 2 pi k <= upper
    # |q + 2 pi k| is convex in k, so clipping its free minimiser gives the best fitting k.
    k_fit = np.clip(np.round(-q / TWO_PI), k_lo, k_hi)
    below = q + TWO_PI * k_hi  # when nothing fits: below the range with k_hi ...
    above = q + TWO_PI * k_lo  # ... above it with k_lo = k_hi + 1
    k_none = np.where(lower - below <= above - upper, k_hi, k_lo)
    return q + TWO_PI * np.where(k_lo <= k_hi, k_fit, k_none)


def arm_position_theta(g: ArmGeometry, t1, t2, t3):
    """Wrist centre (..., 3) from DH angles t1..t3 (module docstring). Complex-safe."""
    rho = g.a1 + g.a2 * np.cos(t2) - g.d4 * np.sin(t2 + t3)
    z = g.d1 - g.a2 * np.sin(t2) - g.d4 * np.cos(t2 + t3)
    return np.stack([rho * np.cos(t1), rho * np.sin(t1), z], axis=-1)


def _describe_point(p: np.ndarray, index: int | None) -> str:
    at = "" if index is None else f" (sample {index})"
    return f"wrist centre ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m{at}"


def arm_inverse_theta(g: ArmGeometry, p, shoulder: int, bend: int):
    """DH angles t1, t2, t3 placing the wrist centre at p (..., 3): thesis eqs 5.34-5.41.

    shoulder = +1 puts x1 towards the wrist centre (t1 = atan2(y, x), eq 3.31),
    -1 away from it (t1 + pi, eq 3.32). bend = +1 picks cos t3 >= 0, -1 cos t3 <= 0.
    In the thesis' names: h is the wrist centre's coordinate along x1 from the joint-2
    axis, (d1 - z) along y1, l their length, theta_m the interior elbow angle
    (law of cosines, eq 5.37), theta_f the direction of l below x1 (eq 5.38) and beta
    the angle between l and the upper arm. Corrections to the printed equations:
    atan2 instead of atan (eqs 5.34, 5.38: wrong quadrant for x < 0 or h < 0) and
    beta = atan2(a3 sin theta_m, a2 - a3 cos theta_m) instead of
    asin(a3 sin theta_m / l) (eq 5.39: asin misses the obtuse shoulder angle when
    l^2 < a3^2 - a2^2, i.e. l < 0.367 m on the IRB 1600). With a3 = d4:
    t3 = pi/2 - bend theta_m (q3 of eq 5.41), t2 = theta_f - bend beta (eq 5.40).
    Raises ValueError when p is on the joint-1 axis or outside the annulus.
    """
    p = np.asarray(p, float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    radial = np.hypot(x, y)
    on_axis = radial < SHOULDER_SINGULAR_TOL
    if np.any(on_axis):
        i = int(np.flatnonzero(on_axis.ravel())[0]) if p.ndim > 1 else None
        raise ValueError(
            f"{_describe_point(p.reshape(-1, 3)[i or 0], i)} is on the joint-1 axis "
            f"(distance {radial.ravel()[i or 0]:.3g} m): shoulder singularity, q1 undetermined"
        )
    t1 = np.arctan2(y, x) + (0.0 if shoulder > 0 else math.pi)
    h = shoulder * radial - g.a1
    v = g.d1 - z
    l = np.hypot(h, v)
    bad = (l < g.reach_min - 1e-12) | (l > g.reach_max + 1e-12)
    if np.any(bad):
        i = int(np.flatnonzero(bad.ravel())[0]) if p.ndim > 1 else None
        side = "front" if shoulder > 0 else "back"
        raise ValueError(
            f"{_describe_point(p.reshape(-1, 3)[i or 0], i)} unreachable with the shoulder "
            f"{side}: distance {l.ravel()[i or 0]:.4f} m from the joint-2 axis outside "
            f"[{g.reach_min:.4f}, {g.reach_max:.4f}] m"
        )
    cos_m = np.clip((g.a2**2 + g.d4**2 - l**2) / (2.0 * g.a2 * g.d4), -1.0, 1.0)
    theta_m = np.arccos(cos_m)
    theta_f = np.arctan2(v, h)
    beta = np.arctan2(g.d4 * np.sin(theta_m), g.a2 - g.d4 * cos_m)
    t2 = theta_f - bend * beta
    t3 = _HALF_PI - bend * theta_m
    return t1, t2, t3

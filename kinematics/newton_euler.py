"""Recursive Newton-Euler inverse dynamics from the parameter set, numpy only.

An implementation independent of Drake (it shares no code with the plant, not even the
DH transform), used to check the plant's dynamics. Spong's formulation as in thesis
section 3.2, every vector in the frame of its link (DH frame i for link i):

forward, i = 1..n (omega_0 = alpha_0 = a_e,0 = 0):
    omega_i = R_i^T omega_{i-1} + b_i qd_i                                    (3.58)
    alpha_i = R_i^T alpha_{i-1} + b_i qdd_i + omega_i x b_i qd_i              (3.61)
    a_c,i   = R_i^T a_e,i-1 + alpha_i x r_{i-1,ci} + omega_i x (omega_i x r_{i-1,ci})  (3.64)
    a_e,i   = R_i^T a_e,i-1 + alpha_i x r_{i-1,i}  + omega_i x (omega_i x r_{i-1,i})   (3.65)
backward, i = n..1 (f_{n+1} = tau_{n+1} = 0):
    f_i   = R_{i+1} f_{i+1} + m_i a_c,i - m_i g_i                            (3.55)
    tau_i = R_{i+1} tau_{i+1} - f_i x r_{i-1,ci} + (R_{i+1} f_{i+1}) x r_{i,ci}
            + omega_i x (I_i omega_i) + I_i alpha_i                          (3.56)
    joint torque_i = b_i . tau_i + N_i^2 J_m,i qdd_i

R_i is the rotation of DH frame i in frame i-1 (eq 3.3), b_i = sign_i R_i^T z the joint
axis in frame i, g_i gravity in frame i (gravity is -z of the world; a rotated base,
RobotParams.base_rpy, turns it in frame 0), I_i the inertia about the centre of mass in
frame-i axes. (Eq 3.56 as printed in the thesis has a sign/typo in the moment terms;
this is Spong's form.) The drive term models what Drake does with
JointActuator rotor inertia: a diagonal N^2 J_m added to M (no gyroscopic rotor terms).

The 3-DOF arm (thesis sec 4.2) lumps links 4..n and the tool, at the fixed wrist angles
q456, into link 3 as one rigid body (parallel-axis theorem).
"""

from __future__ import annotations

import numpy as np

from cornerlab.models.robot_params import RobotParams

_Z = np.array([0.0, 0.0, 1.0])


def _dh_rotation_translation(jp, q: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq 3.3 split: R = Rot_z(theta) Rot_x(alpha), p = (a cos theta, a sin theta, d)."""
    theta = jp.sign * q + jp.theta_offset + jp.zero_offset
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(jp.alpha), np.sin(jp.alpha)
    R = np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]])
    return R, np.array([jp.a * ct, jp.a * st, jp.d])


def inertia_matrix(inertia) -> np.ndarray:
    """[Ixx, Iyy, Izz, Ixy, Ixz, Iyz] (tensor products, as Drake's RotationalInertia)."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in inertia)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def composite_body(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and central inertia of rigidly joined bodies.

    ``parts``: iterable of (mass, com, I_c, R, p), each body's com and central inertia
    I_c in its own frame, whose pose in the common frame is (R, p). Parallel-axis
    theorem: I = sum R I_c R^T + m (|d|^2 1 - d d^T), d = body com - composite com.
    """
    parts = [(float(m), np.asarray(c, float), np.asarray(I, float), R, p)
             for m, c, I, R, p in parts]
    mass = sum(m for m, *_ in parts)
    if mass <= 0:
        raise ValueError(f"composite_body: total mass {mass} must be > 0")
    coms = [R @ c + p for _, c, _, R, p in parts]
    com = sum(m * c for (m, *_), c in zip(parts, coms, strict=True)) / mass
    inertia = np.zeros((3, 3))
    for (m, _, I_c, R, _), c in zip(parts, coms, strict=True):
        d = c - com
        inertia += R @ I_c @ R.T + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def lumped_wrist(params: RobotParams, q456=(0.0, 0.0, 0.0)) -> tuple[float, np.ndarray, np.ndarray]:
    """Link 3 + links 4..n + tool at fixed wrist angles, in DH frame 3: (m, com, I_c)."""
    n = params.num_joints
    q456 = _angles(q456, n - 3, "q456")
    R, p = np.eye(3), np.zeros(3)
    parts = [(params.links[2].mass, params.links[2].com, inertia_matrix(params.links[2].inertia),
              R, p)]
    for k in range(3, n):
        Rk, pk = _dh_rotation_translation(params.joints[k], q456[k - 3])
        R, p = R @ Rk, R @ pk + p  # pose of DH frame k+1 in frame 3
        lk = params.links[k]
        parts.append((lk.mass, lk.com, inertia_matrix(lk.inertia), R, p))
    tool = params.tool
    if tool.mass > 0:
        parts.append((tool.mass, tool.com, inertia_matrix(tool.inertia), R, p))
    return composite_body(parts)


def _angles(x, n: int, what: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape != (n,):
        raise ValueError(f"{what}: expected {n} values, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{what}: non-finite entry at index {np.flatnonzero(~np.isfinite(x))}")
    return x


def _base_rotation(params: RobotParams) -> np.ndarray:
    """Rotation of the base in the world, Rz(yaw) Ry(pitch) Rx(roll) of base_rpy (written
    out here so this module stays independent of the plant's code)."""
    r, p, y = (float(v) for v in params.base_rpy)
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _rne(joints, bodies, q, qd, qdd, gravity: float, R_world_base=None) -> np.ndarray:
    """The recursion over len(joints) links; bodies[i] = (mass, com, I_c) in frame i+1."""
    n = len(joints)
    Rs, ps = zip(*(_dh_rotation_translation(jp, qi) for jp, qi in zip(joints, q, strict=True)),
                 strict=True)
    g0 = np.array([0.0, 0.0, -gravity])
    if R_world_base is not None:
        g0 = R_world_base.T @ g0  # gravity in frame 0
    omega, alpha, a_e = np.zeros(3), np.zeros(3), np.zeros(3)
    R_0i = np.eye(3)
    fwd = []
    for i in range(n):
        Rt = Rs[i].T
        b = joints[i].sign * (Rt @ _Z)
        r_prev_i = Rt @ ps[i]  # r_{i-1,i}, frame i
        r_prev_c = r_prev_i + bodies[i][1]  # r_{i-1,ci} = r_{i-1,i} + r_{i,ci}
        omega = Rt @ omega + b * qd[i]
        alpha = Rt @ alpha + b * qdd[i] + np.cross(omega, b * qd[i])
        a_c = Rt @ a_e + np.cross(alpha, r_prev_c) + np.cross(omega, np.cross(omega, r_prev_c))
        a_e = Rt @ a_e + np.cross(alpha, r_prev_i) + np.cross(omega, np.cross(omega, r_prev_i))
        R_0i = R_0i @ Rs[i]
        fwd.append((b, r_prev_c, omega, alpha, a_c, R_0i.T @ g0))

    tau = np.zeros(n)
    f_next, n_next = np.zeros(3), np.zeros(3)  # f_{i+1}, tau_{i+1} in frame i+1
    for i in reversed(range(n)):
        mass, com, inertia = bodies[i]
        b, r_prev_c, omega, alpha, a_c, g_i = fwd[i]
        R_next = Rs[i + 1] if i + 1 < n else np.eye(3)
        f_next_i = R_next @ f_next
        f = f_next_i + mass * a_c - mass * g_i
        moment = (R_next @ n_next - np.cross(f, r_prev_c) + np.cross(f_next_i, com)
                  + np.cross(omega, inertia @ omega) + inertia @ alpha)
        reflected = joints[i].gear_ratio ** 2 * joints[i].rotor_inertia
        tau[i] = b @ moment + reflected * qdd[i]
        f_next, n_next = f, moment
    return tau


def rne_3dof(params: RobotParams, q123, qd123, qdd123, q456=(0.0, 0.0, 0.0),
             gravity: float | None = None) -> np.ndarray:
    """Joint torques (N m) of the 3-DOF arm, wrist locked at q456 and lumped into link 3.

    ``gravity`` (m/s^2, along -z of the world) defaults to ``params.gravity``.
    Returns tau (3,) with M3 qdd + C3 qd + G3 = tau (eq 3.54).
    """
    params.validate()
    if params.num_joints < 3:
        raise ValueError(
            f"rne_3dof: robot {params.name!r} has {params.num_joints} joints, needs at least 3"
        )
    q, qd, qdd = (_angles(x, 3, w) for x, w in ((q123, "q123"), (qd123, "qd123"),
                                                  (qdd123, "qdd123")))
    links = params.links
    bodies = [(links[i].mass, np.asarray(links[i].com, float), inertia_matrix(links[i].inertia))
              for i in range(2)]
    bodies.append(lumped_wrist(params, q456))
    g = params.gravity if gravity is None else float(gravity)
    return _rne(params.joints[:3], bodies, q, qd, qdd, g, _base_rotation(params))


def rne_6dof(params: RobotParams, q, qd, qdd, gravity: float | None = None) -> np.ndarray:
    """Joint torques (N m) of the full robot, the tool lumped into the last link."""
    params.validate()
    n = params.num_joints
    q, qd, qdd = (_angles(x, n, w) for x, w in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    bodies = [(lp.mass, np.asarray(lp.com, float), inertia_matrix(lp.inertia))
              for lp in params.links]
    tool = params.tool
    if tool.mass > 0:
        bodies[-1] = composite_body([(*bodies[-1], np.eye(3), np.zeros(3)),
                                     (tool.mass, tool.com, inertia_matrix(tool.inertia),
                                      np.eye(3), np.zeros(3))])
    g = params.gravity if gravity is None else float(gravity)
    return _rne(params.joints, bodies, q, qd, qdd, g, _base_rotation(params))

"""Drake's Toppra time-optimal speed along each side: the baseline motion generator.

For one side the joint path q(s) = [phi(s), wrist angles] (s = theta in m, eqs
5.30-5.42) is a cubic Hermite spline through exact phi, phi' samples; Toppra
(pydrake.multibody.optimization.Toppra, time-optimal path parameterization by
reachability analysis) finds the fastest s(t) from rest to rest under the same
limits the optimizer uses: the Table 2.2 joint speeds and the joint accelerations of
OptimizeConfig.joint_acceleration_limits. Its speed profile sdot(s) is returned as a
motion generator h(theta) (planning/orbital_motion.TabulatedGenerator: h^2 piecewise
linear, a constant theta'' per cell, as Toppra's own solution), so the orbital
controller can play it like the optimized polynomial. Toppra's profile starts at
h = 0, which would never leave the corner: the generator adds a floor of 1e-5 m/s
(eq 5.44's upper bound) tapering to 0 at the end.
"""

from __future__ import annotations

import numpy as np


def side_joint_path(params, p0, direction, side_length, wrist_angles, knots: int = 201):
    """PiecewisePolynomial q(s), s in [0, side_length] (6 joints, wrist held)."""
    from pydrake.trajectories import PiecewisePolynomial

    from cornerlab.kinematics.wrist3dof import LinePath

    s = np.linspace(0.0, side_length, knots)
    phi, dphi, _ = LinePath(params, p0, direction).evaluate(s, order=1)
    q = np.hstack([phi, np.tile(np.asarray(wrist_angles, float), (knots, 1))])
    dq = np.hstack([dphi, np.zeros((knots, 3))])
    return PiecewisePolynomial.CubicHermite(s, q.T, dq.T)


def toppra_side(params, p0, direction, side_length, wrist_angles, acceleration_limits,
                velocity_limits=None, grid_points: int = 401, samples: int = 2001):
    """(TabulatedGenerator, duration s, (t, s, sdot) samples) for one side."""
    from pydrake.multibody.optimization import Toppra

    from cornerlab.models.robot_plant import make_robot_plant
    from cornerlab.planning.orbital_motion import TabulatedGenerator

    n = params.num_joints
    qd_max = (np.array([j.velocity_limit for j in params.joints], float)
              if velocity_limits is None else np.asarray(velocity_limits, float))
    qdd_max = np.asarray(acceleration_limits, float)
    if qd_max.shape != (n,) or qdd_max.shape != (n,) or np.any(qdd_max <= 0):
        raise ValueError(f"toppra: need {n} velocity and {n} acceleration limits > 0, got "
                         f"{qd_max!r}, {qdd_max!r}")
    path = side_joint_path(params, p0, direction, side_length, wrist_angles)
    model = make_robot_plant(params)
    toppra = Toppra(path, model.plant, np.linspace(0.0, side_length, grid_points))
    toppra.AddJointVelocityLimit(-qd_max, qd_max)
    toppra.AddJointAccelerationLimit(-qdd_max, qdd_max)
    s_traj = toppra.SolvePathParameterization()
    if s_traj is None:
        raise RuntimeError(f"toppra: no feasible parameterization of the side from {p0} "
                           f"along {direction}")
    duration = float(s_traj.end_time() - s_traj.start_time())
    t = np.linspace(s_traj.start_time(), s_traj.end_time(), samples)
    s = np.array([s_traj.value(ti)[0, 0] for ti in t])
    sd = np.array([s_traj.EvalDerivative(ti, 1)[0, 0] for ti in t])
    s = np.clip(s, 0.0, side_length)
    keep = np.r_[True, np.diff(s) > 1e-12]
    s, sd, t_kept = s[keep], np.maximum(sd[keep], 0.0), t[keep]
    s[-1], sd[-1] = side_length, 0.0
    return TabulatedGenerator(s, sd), duration, (t_kept, s, sd)


def toppra_square(params, square, acceleration_limits, velocity_limits=None):
    """One Toppra generator per side of ``square``; returns (generators, durations)."""
    gens, durations = [], []
    for p0, u in square.sides():
        g, duration, _ = toppra_side(params, p0, u, square.side, square.wrist_angles,
                                     acceleration_limits, velocity_limits)
        gens.append(g)
        durations.append(duration)
    return gens, durations

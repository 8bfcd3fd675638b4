"""Today's controller: RAPID ``MoveL ... fine`` along each side, as the IRC5 main computer.

For every side: a straight wrist-centre line with the near-constant speed of fig 5.5
(`SegmentProfile`), the 3-DOF inverse kinematics phi(s) of eqs 5.34-5.41 (q4..q6 held),
joint references q = phi(s), qd = phi'(s) sd, qdd = phi''(s) sd^2 + phi'(s) sdd at
4.032 ms, a dwell at each corner ("fine": the robot stops exactly), and the torque
feedforward ABB's main computer computes from its model of the robot (the *belief*):
tau_ff = M(q) qdd + C(q, qd) qd + G(q) (+ the friction model when one is given).
"""

import dataclasses as dc

import numpy as np

from cornerlab.planning.speed_profile import SegmentProfile


@dc.dataclass
class MoveLConfig:
    speed: float = 0.05  # m/s, RAPID v50 (the thesis' generators peak at 0.035-0.065)
    ramp_time: float = 0.12  # s per ramp (fig 5.5: almost a step)
    dwell: float = 0.25  # s at rest at each corner ("fine")
    settle: float = 0.3  # s at rest before the first side and after the last


@dc.dataclass
class JointReference:
    """Sampled joint references: what the main computer sends every period."""

    period: float
    t: np.ndarray  # (N,)
    q: np.ndarray  # (N, n)
    qd: np.ndarray
    qdd: np.ndarray
    side: np.ndarray  # (N,) side index being travelled, -1 at rest
    s: np.ndarray  # (N,) distance along the current side, m
    tau_ff: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def _joint_path_samples(path, s, wrist_angles):
    """q, dq/ds, d2q/ds2 for all six joints along one side (wrist joints held)."""
    q3, dq3, ddq3 = path.evaluate(np.asarray(s, float), order=2)
    m = len(s)
    wrist = np.tile(np.asarray(wrist_angles, float), (m, 1))
    zeros = np.zeros((m, 3))
    return (np.hstack([q3, wrist]), np.hstack([dq3, zeros]), np.hstack([ddq3, zeros]))


def plan_square_movel(belief_params, square, config: MoveLConfig | None = None,
                      period: float = 0.004032) -> JointReference:
    """Joint references of the whole square (no feedforward yet)."""
    from cornerlab.kinematics.joint_checks import check_joint_vector
    from cornerlab.kinematics.wrist3dof import LinePath

    config = config or MoveLConfig()
    profile = SegmentProfile(square.side, config.speed, config.ramp_time)
    pieces = []  # (q, qd, qdd, side, s)

    def rest(q_hold, duration, side=-1):
        k = max(1, int(round(duration / period)))
        z = np.zeros((k, len(q_hold)))
        pieces.append((np.tile(q_hold, (k, 1)), z, z.copy(), np.full(k, side), np.zeros(k)))

    q_last = None
    for k, (p0, u) in enumerate(square.sides()):
        path = LinePath(belief_params, p0, u)
        m = int(np.ceil(profile.duration / period)) + 1
        t = np.arange(m) * period
        s, sd, sdd = profile.evaluate(t)
        q, dq, ddq = _joint_path_samples(path, s, square.wrist_angles)
        qd = dq * sd[:, None]
        qdd = ddq * sd[:, None] ** 2 + dq * sdd[:, None]
        if q_last is None:
            rest(q[0], config.settle)
        pieces.append((q, qd, qdd, np.full(m, k), s))
        q_last = q[-1]
        rest(q_last, config.dwell if k < len(square.directions) - 1 else config.settle)
    q = np.vstack([p[0] for p in pieces])
    for row in (0, len(q) // 2, len(q) - 1):
        check_joint_vector(belief_params, q[row], what="square reference")
    for i, joint in enumerate(belief_params.joints):
        qd_max = np.max(np.abs(np.vstack([p[1] for p in pieces])[:, i]))
        if qd_max > joint.velocity_limit:
            raise ValueError(f"square reference: joint {i + 1} speed {qd_max:.3f} rad/s exceeds "
                             f"its limit {joint.velocity_limit} rad/s (Table 2.2)")
    n_samples = len(q)
    return JointReference(
        period=period,
        t=np.arange(n_samples) * period,
        q=q,
        qd=np.vstack([p[1] for p in pieces]),
        qdd=np.vstack([p[2] for p in pieces]),
        side=np.concatenate([p[3] for p in pieces]).astype(int),
        s=np.concatenate([p[4] for p in pieces]),
    )


def model_feedforward(dynamics, reference: JointReference, friction_model=None) -> np.ndarray:
    """tau_ff = M qdd + C qd + G from the belief's dynamics (+ friction feedforward).

    The axis computer holds each torque for a whole sample, so row k carries the mean
    of the model torque at samples k and k+1 (the hold interval's trapezoidal average)
    rather than its value at the interval's start, which would lag by half a sample.
    """
    tau = np.array([dynamics.inverse_dynamics(q, qd, qdd)
                    for q, qd, qdd in zip(reference.q, reference.qd, reference.qdd, strict=True)])
    tau = 0.5 * (tau + np.vstack([tau[1:], tau[-1:]]))
    if friction_model is not None:
        tau = tau + friction_model(reference.qd)
    return tau

"""Drake's Toppra time-optimal profile as a motion generator (the comparison baseline)."""

import numpy as np
import pytest

from cornerlab.models.robot_params import default_robot
from cornerlab.optimization.motion_generator import OptimizeConfig
from cornerlab.optimization.toppra_profile import toppra_side
from cornerlab.planning.orbital_motion import SideMotion, side_duration
from cornerlab.planning.square import SquareConfig


def test_toppra_profile_respects_the_limits_and_is_consistent():
    """Side 2 (+y, joint 1 dominant): joint speeds within Table 2.2 and accelerations
    within the optimizer's limits on a dense grid (2 % slack: Toppra enforces the limits
    at its 401 grid points on a spline), a bang-bang profile (some joint at its
    acceleration limit), and the tabulated h reproduces Toppra's duration (1 %)."""
    params = default_robot()
    square = SquareConfig()
    limits = np.asarray(OptimizeConfig().joint_acceleration_limits)
    p0, u = square.sides()[1]
    gen, duration, _ = toppra_side(params, p0, u, square.side, square.wrist_angles, limits)
    motion = SideMotion(params, p0, u, gen)
    ms = motion.evaluate(np.linspace(0.0, square.side, 4001))
    qd_max = np.array([j.velocity_limit for j in params.joints[:3]])
    assert np.all(np.abs(ms.velocity).max(axis=0) <= qd_max)
    peak_acc = np.abs(ms.acceleration).max(axis=0)
    assert np.all(peak_acc <= 1.02 * limits[:3])
    assert peak_acc.max() > 0.95 * limits[:3][np.argmax(peak_acc)]
    assert side_duration(gen, 0.0, square.side - 1e-9) == pytest.approx(duration, rel=0.01)

"""Validation of joint vectors against a robot's parameter set (Table 2.2 limits)."""

from __future__ import annotations

import numpy as np

from cornerlab.models.robot_params import RobotParams


def _joint_label(params: RobotParams, index: int) -> str:
    return f"joint {index + 1} ({params.joints[index].name})"


def limit_violations(params: RobotParams, q) -> list[str]:
    """One message per joint of q outside its position limits (empty when all are inside).

    q may be shorter than the robot (joints 1..len(q), e.g. the 3-DOF arm); limits
    are closed intervals, compared exactly. Messages read
    "joint 2 (joint_2) = 2.5000 rad is above its upper limit 2.3736 rad".
    """
    q = np.asarray(q, float).ravel()
    if q.size > params.num_joints:
        raise ValueError(
            f"joint vector has {q.size} entries, robot {params.name!r} has "
            f"{params.num_joints} joints"
        )
    messages = []
    for i, value in enumerate(q):
        lo, hi = params.joints[i].position_limits
        if value > hi:
            messages.append(
                f"{_joint_label(params, i)} = {value:.4f} rad is above its upper limit {hi:.4f} rad"
            )
        elif value < lo:
            messages.append(
                f"{_joint_label(params, i)} = {value:.4f} rad is below its lower limit {lo:.4f} rad"
            )
    return messages


def check_joint_vector(
    params: RobotParams, q, *, n: int | None = None, check_limits: bool = True, what: str = "q"
) -> np.ndarray:
    """Return q as a float array of the n first joints (default: all) or raise ValueError.

    Checks, in order: a 1-D vector of length n, every entry finite, and (if
    check_limits) every entry inside its position limits. Messages start with
    ``what`` and name the joint, e.g.
    "q joint 2 (joint_2) = 2.5000 rad is above its upper limit 2.3736 rad".
    """
    n = params.num_joints if n is None else int(n)
    if not 0 < n <= params.num_joints:
        raise ValueError(
            f"{what}: n = {n} joints asked, robot {params.name!r} has {params.num_joints}"
        )
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{what} is not a vector of numbers: {q!r}") from err
    if arr.ndim != 1 or arr.size != n:
        raise ValueError(
            f"{what} has shape {arr.shape}, expected ({n},): one angle per joint 1..{n} "
            f"of robot {params.name!r}"
        )
    for i, value in enumerate(arr):
        if not np.isfinite(value):
            raise ValueError(f"{what} {_joint_label(params, i)} is {value} (not a finite number)")
    if check_limits:
        violations = limit_violations(params, arr)
        if violations:
            raise ValueError("; ".join(f"{what} {m}" for m in violations))
    return arr.copy()

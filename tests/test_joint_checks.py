"""Joint-vector validation: messages name the joint, its value and the limit (Table 2.2)."""

import numpy as np
import pytest

from cornerlab.kinematics.joint_checks import check_joint_vector, limit_violations
from cornerlab.models.robot_params import default_robot


def test_valid_vector_is_returned_as_float_copy():
    params = default_robot()
    q_in = [0, 1, 0, 0, 0, 0]
    q = check_joint_vector(params, q_in)
    assert q.dtype == float and q.shape == (6,)
    np.testing.assert_array_equal(q, q_in)
    arr = np.zeros(6)
    assert check_joint_vector(params, arr) is not arr  # the caller's array is never aliased


def test_wrong_length_and_shape():
    params = default_robot()
    with pytest.raises(ValueError, match=r"q has shape \(5,\), expected \(6,\)"):
        check_joint_vector(params, np.zeros(5))
    with pytest.raises(ValueError, match=r"qd has shape \(2, 3\), expected \(6,\)"):
        check_joint_vector(params, np.zeros((2, 3)), what="qd")
    with pytest.raises(ValueError, match=r"shape \(6,\), expected \(3,\)"):
        check_joint_vector(params, np.zeros(6), n=3)
    with pytest.raises(ValueError, match="not a vector of numbers"):
        check_joint_vector(params, ["a"] * 6)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_entries_name_the_joint(bad):
    params = default_robot()
    q = np.zeros(6)
    q[3] = bad
    with pytest.raises(ValueError, match=r"q joint 4 \(joint_4\) is (nan|inf|-inf)"):
        check_joint_vector(params, q, check_limits=False)


def test_limits_name_joint_value_and_limit():
    params = default_robot()
    q = np.zeros(6)
    q[1] = 2.5
    with pytest.raises(ValueError) as err:
        check_joint_vector(params, q)
    assert str(err.value) == "q joint 2 (joint_2) = 2.5000 rad is above its upper limit 2.3736 rad"
    q[1], q[2] = 0.0, -4.2
    with pytest.raises(ValueError, match=r"joint 3 \(joint_3\) = -4\.2000 rad is below its lower "
                                         r"limit -4\.1015 rad"):
        check_joint_vector(params, q)
    np.testing.assert_array_equal(check_joint_vector(params, q, check_limits=False), q)


def test_limit_violations_lists_every_joint_and_accepts_prefixes():
    params = default_robot()
    assert limit_violations(params, np.zeros(6)) == []
    assert limit_violations(params, [1.9199, -1.0996]) == []  # closed interval, first 2 joints
    got = limit_violations(params, [2.0, 0.0, 1.0, 0.0, -2.1, 0.0])
    assert got == [
        "joint 1 (joint_1) = 2.0000 rad is above its upper limit 1.9199 rad",
        "joint 3 (joint_3) = 1.0000 rad is above its upper limit 0.9599 rad",
        "joint 5 (joint_5) = -2.1000 rad is below its lower limit -2.0071 rad",
    ]
    with pytest.raises(ValueError, match="7 entries"):
        limit_violations(params, np.zeros(7))
    # n < 6: the 3-DOF arm's vector checked against joints 1-3 only.
    with pytest.raises(ValueError, match=r"q123 joint 1 \(joint_1\) = -2\.0000 rad is below"):
        check_joint_vector(params, [-2.0, 0.0, 0.0], n=3, what="q123")

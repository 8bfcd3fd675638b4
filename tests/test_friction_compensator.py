"""The friction compensator (eqs 4.15-4.16) and the map file it reads."""

import math

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from cornerlab.identification.friction_map import (
    FrictionMap,
    JointFrictionMap,
    PolynomialBranch,
    load_friction_map,
    map_friction_model,
    save_friction_map,
)
from cornerlab.systems.friction_compensator import (
    BELL_WIDTHS,
    blend_weight,
    blended_velocity,
    make_friction_compensator,
)

PERIOD = 0.004032


@pytest.mark.parametrize("c", BELL_WIDTHS)
def test_blend_weight_is_one_at_rest_and_falls_as_eq_4_16(c):
    assert blend_weight(0.0, c) == 1.0
    for qd_ref in (0.05, 0.1, 0.25, 0.5, -0.5, 1.0):
        # alpha = exp(-qd_ref^2 / (2 c^2)), a = 1 (closed form, 1e-15)
        assert blend_weight(qd_ref, c) == pytest.approx(math.exp(-qd_ref**2 / (2 * c * c)),
                                                        abs=1e-15)
    # one c away from zero the weight is e^-1/2; it falls monotonically with |qd_ref|
    assert blend_weight(c, c) == pytest.approx(math.exp(-0.5), abs=1e-15)
    v = np.linspace(0, 1, 50)
    assert np.all(np.diff(blend_weight(v, c)) < 0)
    # eq 4.15: at rest the reference velocity, at speed (alpha -> 0) the encoder's
    assert blended_velocity(0.0, 0.3, c) == 0.0
    assert blended_velocity(5.0, 0.3, c) == pytest.approx(0.3, abs=1e-12)


def test_compensator_uses_exactly_the_yaml_polynomials():
    fmap = load_friction_map("encoder")  # the shipped models/friction_map_encoder.yaml
    n = 6
    system = make_friction_compensator(fmap, n, PERIOD, c=0.25)
    context = system.CreateDefaultContext()
    qd_ref = np.array([0.4, -0.3, 0.15, 0.2, 0.0, 0.0])
    qd_enc = np.array([0.38, -0.31, 0.16, 0.19, 0.0, 0.0])
    system.qd_ref.FixValue(context, qd_ref)
    system.velocity_estimate.FixValue(context, qd_enc)
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    out = system.torque.Eval(context)
    alpha = np.exp(-qd_ref**2 / (2 * 0.25**2))
    dq = alpha * qd_ref + (1 - alpha) * qd_enc
    expected = np.zeros(n)
    for jm in fmap.joints:
        i = jm.joint - 1
        branch = jm.negative if dq[i] < 0 else jm.positive
        assert branch.domain[0] <= dq[i] <= branch.domain[1]  # inside: no clamping
        p = Polynomial(branch.coefficients, domain=branch.domain, window=branch.window)
        expected[i] = p(dq[i])
    assert np.allclose(out, expected, atol=1e-12, rtol=0)
    assert out[0] > 0 and out[1] < 0 and out[2] > 0  # the sign of dq picks the branch
    assert np.all(out[3:] == 0.0)  # no map for joints 4-6

    # A held joint (qd_ref = 0: alpha = 1, dq = 0) gets no push.
    qd_ref[2] = 0.0
    system.qd_ref.FixValue(context, qd_ref)
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    assert system.torque.Eval(context)[2] == 0.0


def test_outside_the_identified_range_the_map_holds_its_end_values():
    fmap = load_friction_map("encoder")
    model = map_friction_model(fmap, 6)
    jm = fmap.joint_map(1)
    hi = jm.positive.domain[1]
    p = jm.positive.polynomial()
    qd = np.zeros((2, 6))
    qd[0, 0], qd[1, 0] = 1.5 * hi, 1e-5
    out = model(qd)
    assert out[0, 0] == pytest.approx(p(hi), abs=1e-12)
    assert out[1, 0] == 0.0  # below the standstill velocity


def test_map_file_round_trip_is_exact(tmp_path):
    p = Polynomial.fit([0.05, 0.2, 0.5, 0.9], [1.0, 0.9, 1.2, 1.7], 2)
    q = Polynomial.fit([-0.9, -0.5, -0.2, -0.05], [-1.5, -1.0, -0.8, -0.9], 2)
    fmap = FrictionMap(name="t", velocity_source="encoder", joints=[JointFrictionMap(
        joint=1, order=2, positive=PolynomialBranch.from_polynomial(p),
        negative=PolynomialBranch.from_polynomial(q))])
    save_friction_map(fmap, tmp_path / "m.yaml")
    back = load_friction_map(tmp_path / "m.yaml")
    v = np.linspace(0.05, 0.9, 7)
    assert np.array_equal(back.joints[0].positive.polynomial()(v), p(v))  # bit for bit
    assert np.array_equal(back.joints[0].negative.polynomial()(-v), q(-v))


def test_bad_map_is_rejected_with_its_joint():
    fmap = load_friction_map("camera")
    fmap.joints[1].negative.domain = [0.05, 0.9]
    with pytest.raises(ValueError, match=r"joint 2.*wrong sign"):
        fmap.validate()
    with pytest.raises(ValueError, match="c must be > 0"):
        make_friction_compensator(load_friction_map("camera"), 6, PERIOD, c=0.0)

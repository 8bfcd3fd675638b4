"""The diagnosis' velocities and accelerations (diagnosis/signals: smooth_derivatives, the
quiet default, and dynamics_acceleration, the inverse dynamics') against the closed form
of a minimum-jerk move, the shape of a corner's or a reversal's acceleration pulse."""

import types

import numpy as np
import pytest

from cornerlab.diagnosis.signals import DYNAMICS_FILTER, dynamics_acceleration, smooth_derivatives

PERIOD = 0.004032  # s, the axis computer's sample


def _minimum_jerk(duration, distance=0.1):
    """Rest-to-rest move q = d (10 s^3 - 15 s^4 + 6 s^5), s = (t - t0) / duration: samples
    of q and its exact velocity and acceleration."""
    t = np.arange(0.0, 1.5, PERIOD)
    s = np.clip((t - 0.5) / duration, 0.0, 1.0)
    moving = (t > 0.5) & (t < 0.5 + duration)
    q = distance * (10 * s**3 - 15 * s**4 + 6 * s**5)
    qd = distance * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration * moving
    qdd = distance * (60 * s - 180 * s**2 + 120 * s**3) / duration**2 * moving
    return q[:, None], qd, qdd


def _gain(estimate, exact):
    """The least-squares scale of the estimate on the exact signal: what an inertia (or a
    torque constant) fitted through it is biased by."""
    return float(np.dot(estimate, exact) / np.dot(exact, exact))


@pytest.mark.parametrize("duration", [0.2, 0.3])
def test_the_dynamics_acceleration_keeps_a_corners_to_a_percent_and_a_half(duration):
    """A 0.2-0.3 s pulse: the inverse dynamics' acceleration (a quintic over 100 ms) is
    kept to 1.5 %; the default cubic over 60 ms loses 2.7-5.8 % of it (the bias that named
    torque constants low) and keeps the velocity to 0.05 %."""
    q, qd, qdd = _minimum_jerk(duration)
    a = dynamics_acceleration(q, PERIOD)
    assert _gain(a[:, 0], qdd) == pytest.approx(1.0, abs=1.5e-2)
    v, a_cubic = smooth_derivatives(q, PERIOD)
    assert _gain(v[:, 0], qd) == pytest.approx(1.0, abs=5e-4)
    assert _gain(a_cubic[:, 0], qdd) < 0.975
    assert _gain(a[:, 0], qdd) > _gain(a_cubic[:, 0], qdd) + 0.01


def test_the_dynamics_acceleration_is_no_noisier_than_the_default():
    """White position noise (an encoder's quantization): the inverse dynamics'
    acceleration noise within 2 % of, or below, the default cubic's (the same noise, less
    bias); closed form: the norm of the filter's coefficients times the noise."""
    from scipy.signal import savgol_coeffs

    noise = np.random.default_rng(5).normal(0.0, 1e-6, (20000, 1))
    a = dynamics_acceleration(noise, PERIOD)
    _, a_cubic = smooth_derivatives(noise, PERIOD)
    inner = slice(100, -100)  # the end windows are fitted differently
    assert np.std(a[inner]) <= 1.02 * np.std(a_cubic[inner])
    window, order = DYNAMICS_FILTER
    expected = 1e-6 * np.linalg.norm(savgol_coeffs(window, order, deriv=2, delta=PERIOD))
    assert np.std(a[inner]) == pytest.approx(expected, rel=0.03)


def test_the_signals_carry_both_and_the_inverse_dynamics_takes_the_unbiased_one():
    from cornerlab.diagnosis.channels.dynamics import inertia_qdd

    q, _, _ = _minimum_jerk(0.2)
    sig = types.SimpleNamespace(qdd=smooth_derivatives(q, PERIOD)[1],
                                qdd_dynamics=dynamics_acceleration(q, PERIOD))
    assert inertia_qdd(sig) is sig.qdd_dynamics
    assert inertia_qdd(types.SimpleNamespace(qdd=sig.qdd, qdd_dynamics=None)) is sig.qdd


def test_a_polynomial_of_the_filters_order_is_differentiated_exactly():
    """Savitzky-Golay reproduces a polynomial of its order's derivatives to rounding, at
    the ends too (mode 'interp' fits the end windows)."""
    t = np.arange(0.0, 0.2, PERIOD)
    P = np.polynomial.polynomial
    for c, accelerations in (([0.3, -1.0, 2.0, 4.0], lambda q: smooth_derivatives(q, PERIOD)[1]),
                             ([0.3, -1.0, 2.0, 4.0, -6.0, 5.0],
                              lambda q: dynamics_acceleration(q, PERIOD))):
        a = accelerations(P.polyval(t, c)[:, None])
        np.testing.assert_allclose(a[:, 0], P.polyval(t, P.polyder(c, 2)), atol=1e-6)


def test_a_run_shorter_than_the_filter_is_refused():
    with pytest.raises(ValueError, match="too short"):
        smooth_derivatives(np.zeros((4, 2)), PERIOD)  # a cubic needs 5 samples
    with pytest.raises(ValueError, match="too short"):
        dynamics_acceleration(np.zeros((6, 2)), PERIOD)  # a quintic 7

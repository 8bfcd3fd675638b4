"""The diagnosis' velocities and accelerations (diagnosis/signals.smooth_derivatives)
against the closed form of a minimum-jerk move, the shape of a corner's or a reversal's
acceleration pulse."""

import numpy as np
import pytest

from cornerlab.diagnosis.signals import smooth_derivatives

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
def test_a_corners_acceleration_is_kept_to_a_percent_and_a_half(duration):
    """A 0.2-0.3 s pulse: the default filter (a quintic over 100 ms) keeps its
    acceleration to 1.5 % and its velocity to 0.05 %; the cubic over 60 ms it replaced
    loses 2.7-5.8 % of the acceleration (the bias that named torque constants low)."""
    q, qd, qdd = _minimum_jerk(duration)
    v, a = smooth_derivatives(q, PERIOD)
    assert _gain(a[:, 0], qdd) == pytest.approx(1.0, abs=1.5e-2)
    assert _gain(v[:, 0], qd) == pytest.approx(1.0, abs=5e-4)
    _, a_cubic = smooth_derivatives(q, PERIOD, window=15, order=3)
    assert _gain(a_cubic[:, 0], qdd) < 0.975
    assert _gain(a[:, 0], qdd) > _gain(a_cubic[:, 0], qdd) + 0.01


def test_the_encoders_noise_is_amplified_no_more_than_by_the_cubic_it_replaced():
    """White position noise (an encoder's quantization): the acceleration's noise of the
    default filter within 2 % of, or below, the 60 ms cubic's (same noise, less bias);
    closed form: the RMS of the filter's coefficients times the noise."""
    from scipy.signal import savgol_coeffs

    noise = np.random.default_rng(5).normal(0.0, 1e-6, (20000, 1))
    _, a = smooth_derivatives(noise, PERIOD)
    _, a_cubic = smooth_derivatives(noise, PERIOD, window=15, order=3)
    inner = slice(100, -100)  # the end windows are fitted differently
    assert np.std(a[inner]) <= 1.02 * np.std(a_cubic[inner])
    expected = 1e-6 * np.linalg.norm(savgol_coeffs(25, 5, deriv=2, delta=PERIOD))
    assert np.std(a[inner]) == pytest.approx(expected, rel=0.03)


def test_a_polynomial_of_the_filters_order_is_differentiated_exactly():
    """Savitzky-Golay of order 5 reproduces a quintic's derivatives to rounding, at the
    ends too (mode 'interp' fits the end windows)."""
    t = np.arange(0.0, 0.2, PERIOD)
    c = np.array([0.3, -1.0, 2.0, 4.0, -6.0, 5.0])  # q = sum c_k t^k
    q = np.polynomial.polynomial.polyval(t, c)
    v, a = smooth_derivatives(q[:, None], PERIOD)
    dc = np.polynomial.polynomial.polyder(c)
    np.testing.assert_allclose(v[:, 0], np.polynomial.polynomial.polyval(t, dc), atol=1e-8)
    np.testing.assert_allclose(a[:, 0], np.polynomial.polynomial.polyval(
        t, np.polynomial.polynomial.polyder(dc)), atol=1e-6)


def test_a_run_shorter_than_the_filter_is_refused():
    with pytest.raises(ValueError, match="too short"):
        smooth_derivatives(np.zeros((6, 2)), PERIOD)  # a quintic needs 7 samples

"""The orbital controller's nominal motion: theta = P(q), phi, h, a(theta) (thesis ch. 5)."""

import numpy as np
import pytest

from cornerlab.models.robot_params import default_robot
from cornerlab.planning.orbital_motion import (
    GeneratorSide,
    MotionGeneratorFile,
    PolynomialGenerator,
    SideMotion,
    TabulatedGenerator,
    bell_alphas,
    load_generator_file,
    nominal_time_samples,
    save_generator_file,
    side_duration,
)
from cornerlab.planning.square import SquareConfig
from cornerlab.systems.theta_projection import SideProjection, SquareProjection

SQUARE = SquareConfig()


@pytest.fixture(scope="module")
def params():
    return default_robot()


@pytest.mark.parametrize("side", range(4))
def test_projection_recovers_theta_along_each_side(params, side):
    """P(phi(theta)) = theta (eq 5.9 with eq 5.42): to rounding, 1e-12 m."""
    p0, u = SQUARE.sides()[side]
    motion = SideMotion(params, p0, u, PolynomialGenerator(bell_alphas()))
    projection = SideProjection(params, p0, u)
    theta = np.linspace(0.0, SQUARE.side, 101)
    np.testing.assert_allclose(projection.theta(motion.evaluate(theta).phi), theta,
                               atol=1e-12, rtol=0)


def test_projection_derivatives_match_finite_differences(params):
    """dP/dq and d2P/dq2 (eqs 5.21, 5.24) against central differences (step 1e-6 rad,
    truncation ~1e-12 relative, tolerance 1e-7)."""
    p0, u = SQUARE.sides()[1]
    projection = SideProjection(params, p0, u)
    q = np.array([0.1, 1.0, 0.6])
    eps = 1e-6
    grad_fd = np.array([(projection.theta(q + eps * e) - projection.theta(q - eps * e)) / (2 * eps)
                        for e in np.eye(3)])
    hess_fd = np.array([(projection.gradient(q + eps * e) - projection.gradient(q - eps * e))
                        / (2 * eps) for e in np.eye(3)])
    np.testing.assert_allclose(projection.gradient(q), grad_fd, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(projection.hessian(q), hess_fd, rtol=1e-7, atol=1e-9)


def test_side_advances_at_the_end_of_a_side(params):
    projection = SquareProjection(params, SQUARE, end_tolerance=2e-6)
    motion = SideMotion(params, *SQUARE.sides()[0], PolynomialGenerator(bell_alphas()))
    mid = motion.evaluate(np.array([0.05])).phi[0]
    end = motion.evaluate(np.array([0.1 - 1e-6])).phi[0]
    assert projection.locate(mid, 0) == (0, pytest.approx(0.05, abs=1e-12))
    side, theta = projection.locate(end, 0)
    assert side == 1 and abs(theta) < 1e-5  # at the corner, the start of side 2


def test_acceleration_is_the_second_derivative_of_phi_along_the_motion(params):
    """a(theta) of eq 5.12 vs central differences of phi(theta*(t)), theta*(t) from
    theta' = h (rtol 1e-10). Step 1 ms: truncation ~dt^2 q''''/12 (dt^2 q'''/6 for qd);
    tolerance 1e-4 of the largest |a|, 1e-5 of the largest |qd| (qd = phi' h)."""
    p0, u = SQUARE.sides()[2]
    motion = SideMotion(params, p0, u, PolynomialGenerator(bell_alphas(0.08)))
    t, theta = nominal_time_samples(motion.generator, 1e-3)
    q = motion.evaluate(theta).phi
    inner = slice(1, -1)
    ms = motion.evaluate(theta[inner])
    qdd_fd = (q[2:] - 2 * q[1:-1] + q[:-2]) / 1e-6
    qd_fd = (q[2:] - q[:-2]) / 2e-3
    scale_a = np.abs(ms.acceleration).max()
    scale_v = np.abs(ms.velocity).max()
    assert np.abs(qdd_fd - ms.acceleration).max() < 1e-4 * scale_a
    assert np.abs(qd_fd - ms.velocity).max() < 1e-5 * scale_v


def test_side_duration_matches_the_closed_form():
    """h = b (theta + c)(L - theta): integral of dtheta/h by partial fractions (rel 1e-6)."""
    L, b, c, end = 0.1, 20.0, 1e-6, 2e-6
    alphas = np.zeros(8)
    alphas[:3] = np.polynomial.polynomial.polymul([c, 1.0], [L, -1.0]) * b
    g = PolynomialGenerator(alphas, L)
    theta_end = L - end
    exact = (np.log((theta_end + c) / c) + np.log(L / (L - theta_end))) / (b * (L + c))
    assert side_duration(g, 0.0, theta_end) == pytest.approx(exact, rel=1e-6)


def test_bell_guess_meets_the_boundary_conditions():
    a = bell_alphas(0.05, 0.1, h0=1e-6)
    g = PolynomialGenerator(a)
    assert a[0] == pytest.approx(1e-6, abs=1e-15)  # eq 5.44's range
    assert abs(g.h(0.1)) < 1e-12  # eq 5.29
    theta = np.linspace(0.01, 0.09, 81)
    assert g.h(theta).min() > 0.0025 and g.h(theta).max() == pytest.approx(0.05, rel=0.01)


def test_tabulated_generator_gives_constant_acceleration_per_cell():
    """h^2 linear in theta: theta'' = h h' = slope / 2 exactly (bang-bang profile)."""
    theta = np.array([0.0, 0.05, 0.1])
    h = np.sqrt(2 * 0.5 * np.array([0.0, 0.05, 0.05]))  # accelerate at 0.5 m/s^2, then cruise
    g = TabulatedGenerator(theta, h, h_floor=0.0)
    th = np.linspace(0.001, 0.049, 7)
    hh, dh = g.speed(th)
    np.testing.assert_allclose(hh * dh, 0.5, rtol=1e-12)


def test_generator_file_round_trips_and_names_bad_sides(tmp_path):
    data = MotionGeneratorFile(sides=[GeneratorSide(alphas=list(bell_alphas()))] * 4,
                               source="test")
    path = save_generator_file(data, tmp_path / "gen.yaml")
    back = load_generator_file(path)
    np.testing.assert_array_equal(back.sides[2].alphas, data.sides[2].alphas)
    bad = MotionGeneratorFile(sides=[GeneratorSide(alphas=[1e-6, 1.0])])
    save_generator_file(bad, tmp_path / "bad.yaml")
    with pytest.raises(ValueError, match="side 1"):
        load_generator_file(tmp_path / "bad.yaml")
    stops = MotionGeneratorFile(sides=[GeneratorSide(alphas=[1e-6, -1.0, 0, 0, 0, 0, 0, 0])])
    save_generator_file(stops, tmp_path / "stops.yaml")
    with pytest.raises(ValueError, match="h = .* <= 0"):
        load_generator_file(tmp_path / "stops.yaml")

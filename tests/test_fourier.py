"""Appendix B sine series against closed-form beam solutions."""

import math

import numpy as np
import pytest

from woven_nlp.physics.contact_points import strip_weights
from woven_nlp.physics.fourier import (alternating_crossing_loads, deflection,
    sine_series_coefficients, yarn_deflection)

LENGTH = 22e-3  # m, the paper's L_wa
BENDING = 0.31e-6  # N m^2, glass (0.31 N mm^2)
FORCE = 0.05  # N
EPS = np.finfo(float).eps


def central_point_load_midspan(force, length, bending, harmonics, axial_load=0.0):
    coefficients = sine_series_coefficients(
        length, bending, [force], [0.5 * length], harmonics, axial_load
    )
    return deflection(0.5 * length, coefficients, length)


def test_central_point_load_converges_to_beam_theory():
    """w(L/2) = F L^3 / (48 B) for a simply supported beam."""
    exact = FORCE * LENGTH**3 / (48 * BENDING)
    # truncation (96/pi^4) sum_{odd n > N} n^-4 ~ 0.16 / N^3 = 2.4e-12 at N = 4096
    assert central_point_load_midspan(FORCE, LENGTH, BENDING, 4096) == pytest.approx(exact, rel=1e-11)


def test_truncation_error_falls_like_harmonics_to_minus_three():
    """The series truncated after N harmonics misses sum_{odd n > N} n^-4 ~ N^-3 / 6."""
    exact = FORCE * LENGTH**3 / (48 * BENDING)
    harmonics = 2 ** np.arange(3, 9)  # 8 .. 256
    errors = [abs(central_point_load_midspan(FORCE, LENGTH, BENDING, int(h)) - exact) for h in harmonics]
    slope = np.polyfit(np.log(harmonics), np.log(errors), 1)[0]
    assert slope == pytest.approx(-3.0, abs=0.1)


def test_deflected_shape_matches_beam_theory():
    """w(x) = F x (3 L^2 - 4 x^2) / (48 B) for x <= L/2, symmetric about L/2."""
    x = np.linspace(0.0, LENGTH, 41)
    coefficients = sine_series_coefficients(LENGTH, BENDING, [FORCE], [0.5 * LENGTH], 4096)
    half = np.minimum(x, LENGTH - x)
    exact = FORCE * half * (3 * LENGTH**2 - 4 * half**2) / (48 * BENDING)
    # the n^-4 series truncated at N: error <= F L^3 / (B pi^4) * 2/(3 N^3)
    np.testing.assert_allclose(deflection(x, coefficients, LENGTH), exact, atol=1e-11 * exact.max())


def beam_column_midspan(force, length, bending, axial_load):
    """Simply supported beam-column, central load F, axial load P (tension > 0).

    Away from the load B w'''' - P w'' = 0; with w(0) = w''(0) = 0, w'(L/2) = 0
    and the jump -2 (B w''' - P w')(L/2-) = F:
      tension,     k = sqrt(P/B):  w(L/2) = F/(2 P k) (k L/2 - tanh(k L/2)),
      compression, k = sqrt(-P/B): w(L/2) = F/(2 |P| k) (tan(k L/2) - k L/2).
    """
    k = math.sqrt(abs(axial_load) / bending)
    half = 0.5 * k * length
    if axial_load > 0.0:
        return force / (2 * axial_load * k) * (half - math.tanh(half))
    return force / (2 * abs(axial_load) * k) * (math.tan(half) - half)


def test_beam_column_closed_form_reduces_to_beam_theory():
    """Sanity of the closed form derived above: P -> 0 gives F L^3/(48 B)."""
    exact = FORCE * LENGTH**3 / (48 * BENDING)
    critical = math.pi**2 * BENDING / LENGTH**2
    for sign in (1.0, -1.0):
        assert beam_column_midspan(FORCE, LENGTH, BENDING, sign * 1e-5 * critical) == pytest.approx(
            exact, rel=1e-5
        )


@pytest.mark.parametrize("load_ratio", [0.01, 0.3, 1.0, 10.0, 100.0, -0.3, -0.9])
def test_axial_load_matches_beam_column(load_ratio):
    critical = math.pi**2 * BENDING / LENGTH**2
    axial_load = load_ratio * critical
    series = central_point_load_midspan(FORCE, LENGTH, BENDING, 8192, axial_load)
    exact = beam_column_midspan(FORCE, LENGTH, BENDING, axial_load)
    # truncation ~ sum_{odd n > N} 1/(n^2 (n^2 + P/P_cr)) relative to the sum: < 1e-11
    assert series == pytest.approx(exact, rel=1e-10)


def test_tension_stiffens_and_compression_softens():
    critical = math.pi**2 * BENDING / LENGTH**2
    midspan = [
        central_point_load_midspan(FORCE, LENGTH, BENDING, 512, r * critical)
        for r in (-0.5, 0.0, 0.5, 5.0)
    ]
    assert np.all(np.diff(midspan) < 0.0)


def test_buckling_load_raises():
    critical = math.pi**2 * BENDING / LENGTH**2
    with pytest.raises(ValueError, match="buckling"):
        sine_series_coefficients(LENGTH, BENDING, [FORCE], [0.5 * LENGTH], 16, -critical)


def test_four_crossings_reproduce_eq_b3():
    """Eq. B.3: a_n = 2 F L^3/(B pi^4 n^4) [sin(n pi/8) - sin(3 n pi/8) + sin(5 n pi/8) - sin(7 n pi/8)]."""
    harmonics = 40
    forces, positions = alternating_crossing_loads(4, LENGTH, FORCE)
    coefficients = sine_series_coefficients(LENGTH, BENDING, forces, positions, harmonics)
    n = np.arange(1, harmonics + 1)
    bracket = sum(
        sign * np.sin(n * np.pi * q / 8) for sign, q in ((1, 1), (-1, 3), (1, 5), (-1, 7))
    )
    scale = 2 * FORCE * LENGTH**3 / (BENDING * np.pi**4 * n**4)
    expected = scale * bracket
    # the four sines cancel for even n; each carries an argument error ~ n eps
    tolerance = 16 * EPS * n * scale + 1e-13 * np.abs(expected)
    assert np.all(np.abs(coefficients - expected) <= tolerance)


def test_alternating_loads_positions_and_signs():
    forces, positions = alternating_crossing_loads(6, LENGTH, FORCE)
    np.testing.assert_allclose(positions, (np.arange(1, 7) - 0.5) * LENGTH / 6, rtol=1e-15)
    np.testing.assert_array_equal(forces, FORCE * np.array([1, -1, 1, -1, 1, -1]))


def test_spread_loads_carry_the_strip_weights():
    semi_axis = 0.15e-3
    forces, positions = alternating_crossing_loads(4, LENGTH, FORCE, points=3, semi_axis=semi_axis)
    weights = strip_weights(3)
    np.testing.assert_allclose(forces[:3], FORCE * weights, rtol=1e-15)
    np.testing.assert_allclose(forces[3:6], -FORCE * weights, rtol=1e-15)
    centre = LENGTH / 8
    np.testing.assert_allclose(
        positions[:3], centre + semi_axis * np.array([-2 / 3, 0.0, 2 / 3]), rtol=1e-14
    )
    assert forces.reshape(4, 3).sum(axis=1) == pytest.approx(FORCE * np.array([1, -1, 1, -1]), rel=1e-14)


def test_spread_load_approaches_the_point_load_as_the_patch_shrinks():
    """Far from the crossings the symmetric spread differs from the point load by O(a^2)."""
    crossings, harmonics, points = 4, 2000, 15
    # between the crossings at L/8, 3L/8, ..., at least 1.6 mm from a patch
    # (L/4, L/2, 3L/4 are nodes of the alternating load: avoid them)
    far = np.array([0.2, 0.3, 0.55, 0.8]) * LENGTH
    point = yarn_deflection(far, LENGTH, BENDING, crossings, FORCE, harmonics)
    differences = []
    for semi_axis in (0.4e-3, 0.2e-3, 0.1e-3, 0.05e-3):
        spread = yarn_deflection(
            far, LENGTH, BENDING, crossings, FORCE, harmonics, points=points, semi_axis=semi_axis
        )
        differences.append(np.abs(spread - point).max())
    ratios = np.array(differences[:-1]) / np.array(differences[1:])
    np.testing.assert_allclose(ratios, 4.0, rtol=0.05)  # second order in a
    assert differences[-1] < 1e-4 * np.abs(point).max()


def test_deflection_keeps_the_shape_of_x():
    coefficients = sine_series_coefficients(LENGTH, BENDING, [FORCE], [0.3 * LENGTH], 64)
    x = np.linspace(0.0, LENGTH, 12).reshape(3, 4)
    w = deflection(x, coefficients, LENGTH)
    assert w.shape == (3, 4)
    assert isinstance(deflection(0.1 * LENGTH, coefficients, LENGTH), float)
    assert deflection(0.0, coefficients, LENGTH) == 0.0
    assert abs(deflection(LENGTH, coefficients, LENGTH)) < 1e-12 * np.abs(w).max()
    np.testing.assert_allclose(w.ravel(), [deflection(v, coefficients, LENGTH) for v in x.ravel()], rtol=1e-14)


def test_bad_arguments_raise():
    with pytest.raises(ValueError):
        sine_series_coefficients(LENGTH, BENDING, [FORCE], [1.1 * LENGTH], 8)
    with pytest.raises(ValueError):
        sine_series_coefficients(LENGTH, BENDING, [FORCE, FORCE], [0.5 * LENGTH], 8)
    with pytest.raises(ValueError):
        sine_series_coefficients(LENGTH, BENDING, [FORCE], [0.5 * LENGTH], 0)
    with pytest.raises(ValueError):
        alternating_crossing_loads(4, LENGTH, FORCE, points=3, semi_axis=LENGTH / 7)
    with pytest.raises(ValueError):
        alternating_crossing_loads(0, LENGTH, FORCE)

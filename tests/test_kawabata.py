"""Kawabata compression law and its energy, on floats, arrays and CasADi symbols."""

import math

import casadi as ca
import numpy as np
import pytest

from woven_nlp.physics.kawabata import (compression_energy, compression_energy_scaled,
    compression_from_force, force_from_compression, force_from_scaled)

EPS = np.finfo(float).eps

# (C [m], K [m/N], L_c [m]): paper Table 1 glass case 1 with L_c = D = 0.58 mm;
# Table 2 PET weft with L_c = 0.45 mm (the weft diameter, an assumption).
GLASS = (0.3e-6, 2.32e-3, 0.58e-3)
PET = (0.29e-4, 0.32e-5, 0.45e-3)
MATERIALS = pytest.mark.parametrize("constants", [GLASS, PET], ids=["glass", "pet"])
XI = np.concatenate([np.geomspace(1e-6, 0.1, 12), np.linspace(0.1, 0.999, 12)[1:]])


def saturation_exponent(force, constants):
    """u = K N / L_c: d = C (1 - exp(-u))."""
    _, k, length = constants
    return k * force / length


@MATERIALS
def test_energy_gradient_is_the_force_by_casadi_ad(constants):
    c, k, length = constants
    d = ca.SX.sym("d")
    gradient = ca.Function("dU", [d], [ca.gradient(compression_energy(d, *constants), d)])
    for xi in XI:
        expected = force_from_compression(xi * c, c, k, length)
        # AD forms -log1p(-xi) - 1 + 1: an absolute error of an ulp of (L_c/K)
        assert float(gradient(xi * c)) == pytest.approx(expected, rel=1e-13, abs=4 * EPS * length / k)


@MATERIALS
def test_scaled_energy_gradient_is_c_times_force(constants):
    c, k, length = constants
    xi = ca.SX.sym("xi")
    gradient = ca.Function("dU", [xi], [ca.gradient(compression_energy_scaled(xi, *constants), xi)])
    for value in XI:
        expected = c * force_from_scaled(value, c, k, length)
        assert float(gradient(value)) == pytest.approx(expected, rel=1e-13, abs=4 * EPS * c * length / k)


@MATERIALS
def test_energy_gradient_is_the_force_by_central_differences(constants):
    c, k, length = constants
    step = 1e-5 * c
    for xi in XI[(XI > 1e-3) & (XI < 0.99)]:
        d = xi * c
        difference = (
            compression_energy(d + step, *constants) - compression_energy(d - step, *constants)
        ) / (2 * step)
        # truncation h^2 U'''/(6 U') = (h/(C-d))^2 / (6 ln(1/(1-xi))) <= 2e-8 here,
        # round-off eps U/(h U') <= 1e-11
        assert difference == pytest.approx(force_from_compression(d, *constants), rel=5e-8)


@MATERIALS
def test_force_and_compression_are_inverse_functions(constants):
    forces = np.geomspace(1e-6, 1e2, 49)
    exponents = saturation_exponent(forces, constants)
    recoverable = exponents < 25.0
    for force, u in zip(forces[recoverable], exponents[recoverable]):
        d = compression_from_force(force, *constants)
        # N = -(L_c/K) ln(1 - d/C) amplifies the rounding of d by e^u/u (u = K N/L_c)
        tolerance = 8 * EPS * (1.0 + math.exp(u) / u)
        assert force_from_compression(d, *constants) == pytest.approx(force, rel=tolerance)
    c = constants[0]
    for force in forces[~recoverable]:  # glass above ~6 N: 1 - d/C is ~ulp-sized
        d = compression_from_force(force, *constants)
        assert d <= c
        if d == c:
            with pytest.raises(ValueError):
                force_from_compression(d, *constants)


def test_pet_round_trip_is_accurate_over_the_whole_range():
    """For PET, K N/L_c <= 0.71 up to 100 N: the round trip is good to a few ulp."""
    forces = np.geomspace(1e-6, 1e2, 49)
    d = compression_from_force(forces, *PET)
    np.testing.assert_allclose(force_from_compression(d, *PET), forces, rtol=1e-14)


@MATERIALS
def test_compressions_round_trip_through_the_force(constants):
    c = constants[0]
    d = XI * c
    force = force_from_compression(d, *constants)
    # d = -C expm1(-u), u = -ln(1 - xi): well conditioned (factor <= 1)
    np.testing.assert_allclose(compression_from_force(force, *constants), d, rtol=1e-14)


@MATERIALS
def test_compression_stays_below_saturation(constants):
    """Mathematically d < C for every finite N. In floating point d < C while
    exp(-K N/L_c) > eps/2 and d == C exactly beyond (glass: N > ~9 N)."""
    c = constants[0]
    for force in [1e-9, 1.0, 10.0, 1e2, 1e4, 1e6]:
        d = compression_from_force(force, *constants)
        assert 0.0 < d <= c
        if math.exp(-saturation_exponent(force, constants)) > EPS:
            assert d < c
    glass_saturated = compression_from_force(1e6, *GLASS)
    assert glass_saturated == GLASS[0]  # saturated: the float d equals C
    assert compression_from_force(0.0, *GLASS) == 0.0


@MATERIALS
def test_energy_is_non_negative_and_convex(constants):
    c = constants[0]
    xi = np.linspace(0.0, 1.0, 2001)
    energy = compression_energy(xi * c, *constants)
    assert energy[0] == 0.0
    assert np.all(energy >= 0.0)
    assert np.all(np.diff(energy) > 0.0)
    assert np.all(np.diff(energy, 2) > 0.0)
    # U_c(C) = L_c C / K is the finite limit of (C - d) ln(1 - d/C) + d
    assert energy[-1] == pytest.approx(c * constants[2] / constants[1], rel=4 * EPS)
    # and the exact curvature d2U/dd2 = L_c / (K (C - d)) > 0, by CasADi AD
    d = ca.SX.sym("d")
    hessian = ca.Function("h", [d], [ca.hessian(compression_energy(d, *constants), d)[0]])
    for value in XI:
        expected = constants[2] / (constants[1] * c * (1.0 - value))
        assert float(hessian(value * c)) == pytest.approx(expected, rel=1e-10)


def test_energy_at_small_compression_is_quadratic():
    """U_c = (L_c C/K) sum_{j>=2} xi^j/(j(j-1)) ~ (L_c C/K) xi^2/2: the cancelling formula keeps an absolute accuracy ~ eps xi."""
    c, k, length = GLASS
    for xi in [1e-3, 1e-5]:
        series = (length * c / k) * sum(xi**j / (j * (j - 1)) for j in range(2, 12))
        assert compression_energy(xi * c, *GLASS) == pytest.approx(series, abs=4 * EPS * xi * length * c / k)


@MATERIALS
@pytest.mark.parametrize("symbol", [ca.SX, ca.MX])
def test_symbolic_evaluation_equals_float_evaluation(constants, symbol):
    c = constants[0]
    x = symbol.sym("x")
    cases = [
        (compression_from_force, lambda xi: 0.05 + 3.0 * xi),
        (force_from_compression, lambda xi: xi * c),
        (force_from_scaled, lambda xi: xi),
        (compression_energy, lambda xi: xi * c),
        (compression_energy_scaled, lambda xi: xi),
    ]
    for function, argument in cases:
        evaluate = ca.Function("f", [x], [function(x, *constants)])
        for xi in XI:
            value = argument(xi)
            # CasADi's log1p/expm1 and numpy's may differ by an ulp
            assert float(evaluate(value)) == pytest.approx(function(value, *constants), rel=1e-14)
            assert float(function(ca.DM(value), *constants)) == pytest.approx(
                function(value, *constants), rel=1e-14
            )


def test_arrays_evaluate_elementwise():
    c = GLASS[0]
    d = XI * c
    np.testing.assert_array_equal(
        compression_energy(d, *GLASS), [compression_energy(v, *GLASS) for v in d]
    )
    assert isinstance(compression_energy(0.5 * c, *GLASS), float)


@pytest.mark.parametrize("xi", [1.0, 1.5, -1e-9])
def test_force_outside_the_log_domain_raises(xi):
    c = GLASS[0]
    with pytest.raises(ValueError):
        force_from_compression(xi * c, *GLASS)
    with pytest.raises(ValueError):
        force_from_scaled(xi, *GLASS)


@pytest.mark.parametrize("xi", [1.0 + 1e-12, -1e-9])
def test_energy_outside_its_domain_raises(xi):
    with pytest.raises(ValueError):
        compression_energy(xi * GLASS[0], *GLASS)
    with pytest.raises(ValueError):
        compression_energy_scaled(xi, *GLASS)


@pytest.mark.parametrize("constants", [(0.0, 1e-3, 1e-3), (1e-6, -1e-3, 1e-3), (1e-6, 1e-3, 0.0)])
def test_non_positive_constants_raise(constants):
    with pytest.raises(ValueError):
        compression_from_force(1.0, *constants)

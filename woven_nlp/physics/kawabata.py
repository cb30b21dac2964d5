"""Kawabata transverse compression of a yarn (docs/model.md §4; paper Eqs. 19, C.5).

Under the contact force N [N] a yarn flattens by

    d = C (1 - exp(-K N / L_c)),      0 <= d < C,

C [m] the saturation compression, K [m/N] the compliance constant, L_c [m]
the contact length (the diameter of the crossing yarn). The stored energy

    U_c(d) = (L_c / K) [(C - d) ln(1 - d/C) + d]        [J]

has dU_c/dd = -(L_c/K) ln(1 - d/C) = N, so the law is the gradient of U_c.
In the scaled unknown xi = d/C the same energy reads
U_c = (L_c C / K) [(1 - xi) ln(1 - xi) + xi].

Every function accepts floats, numpy arrays and CasADi SX/MX/DM expressions
(then it returns a CasADi expression built with ca.log1p / ca.expm1). Numeric
(non-CasADi) arguments are checked against the domain of the logarithm.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def _is_symbolic(*values) -> bool:
    return any(isinstance(v, _CASADI_TYPES) for v in values)


def _log1p(x):
    return ca.log1p(x) if _is_symbolic(x) else np.log1p(x)


def _expm1(x):
    return ca.expm1(x) if _is_symbolic(x) else np.expm1(x)


def _check_constants(C, K, contact_length) -> None:
    for name, value in (("C", C), ("K", K), ("contact_length", contact_length)):
        if not _is_symbolic(value) and not np.all(np.asarray(value) > 0.0):
            raise ValueError(f"Kawabata {name} must be positive, got {value!r}")


def _check_scaled(xi, upper_inclusive: bool) -> None:
    """Numeric xi = d/C must lie in [0, 1) (force) or [0, 1] (energy)."""
    if _is_symbolic(xi):
        return
    xi = np.asarray(xi, dtype=float)
    inside = (xi >= 0.0) & ((xi <= 1.0) if upper_inclusive else (xi < 1.0))
    if not np.all(inside):
        interval = "[0, C]" if upper_inclusive else "[0, C)"
        raise ValueError(f"compression d must lie in {interval}: d/C = {xi!r}")


def _result(value):
    """Plain float for scalar numeric results, arrays and CasADi as they are."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return float(value)
    return value


def compression_from_force(force, C, K, contact_length):
    """Compression d [m] under the contact force N [N] (Eq. 19).

    d = C (1 - exp(-K N / L_c)) = -C expm1(-K N / L_c). Mathematically d < C
    for every finite N; in floating point d == C once K N / L_c > ~37
    (exp(-K N/L_c) below half an ulp of 1), so near saturation the force is
    not recoverable from d. Negative N (no contact) is not rejected: the
    formula then gives d < 0; the contact model keeps N >= 0.
    """
    _check_constants(C, K, contact_length)
    return _result(-C * _expm1(-K * force / contact_length))


def force_from_compression(d, C, K, contact_length):
    """Contact force N [N] that compresses the yarn by d [m]; inverse of Eq. 19.

    N = -(L_c / K) ln(1 - d/C) = -(L_c / K) log1p(-d/C), 0 <= d < C
    (ValueError outside [0, C) for numeric d). Also dU_c/dd.
    """
    _check_constants(C, K, contact_length)
    _check_scaled(d / C, upper_inclusive=False)
    return _result(-(contact_length / K) * _log1p(-d / C))


def force_from_scaled(xi, C, K, contact_length):
    """Contact force N [N] at the scaled compression xi = d/C, 0 <= xi < 1.

    N = -(L_c / K) log1p(-xi); dU_c/dxi = C N.
    """
    _check_constants(C, K, contact_length)
    _check_scaled(xi, upper_inclusive=False)
    return _result(-(contact_length / K) * _log1p(-xi))


def _scaled_energy_shape(xi):
    """g(xi) = (1 - xi) ln(1 - xi) + xi >= 0, g(1) = 1 (the limit of (1-xi) ln(1-xi) is 0).

    g ~ xi^2/2 for small xi is formed by cancellation: its absolute error is
    ~ eps xi (relative error ~ eps/xi), harmless next to the other energies.
    """
    if _is_symbolic(xi):
        return (1.0 - xi) * ca.log1p(-xi) + xi
    xi = np.asarray(xi, dtype=float)
    below = xi < 1.0
    inner = np.where(below, xi, 0.0)  # keep log1p away from -1 at xi = 1
    return np.where(below, (1.0 - inner) * np.log1p(-inner), 0.0) + xi


def compression_energy(d, C, K, contact_length):
    """Stored compression energy U_c [J] at the compression d [m] (Eq. C.5).

    U_c = (L_c / K) [(C - d) ln(1 - d/C) + d], 0 <= d <= C (U_c(C) = L_c C / K,
    the limit). dU_c/dd = -(L_c/K) ln(1 - d/C) = N, d^2U_c/dd^2 = L_c/(K (C - d)) > 0.
    """
    _check_constants(C, K, contact_length)
    _check_scaled(d / C, upper_inclusive=True)
    return _result((contact_length * C / K) * _scaled_energy_shape(d / C))


def compression_energy_scaled(xi, C, K, contact_length):
    """Stored compression energy U_c [J] at the scaled compression xi = d/C.

    U_c = (L_c C / K) [(1 - xi) ln(1 - xi) + xi], 0 <= xi <= 1; dU_c/dxi = C N.
    """
    _check_constants(C, K, contact_length)
    _check_scaled(xi, upper_inclusive=True)
    return _result((contact_length * C / K) * _scaled_energy_shape(xi))

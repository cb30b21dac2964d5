"""The kept sparse LU of a Newton system (woven_nlp.numerics.kept_lu) against dense solves."""

import casadi as ca
import numpy as np
import pytest

from woven_nlp.numerics.kept_lu import KeptLU
from woven_nlp.numerics.sparse_order import BlockSystem

N_O, N_S = 7, 4
N = N_O + N_S


def blocks(z):
    """A (N_O², sparse, in z), D (N_S², block diagonal), C (N_S × N_O): J = [[A, 0], [C, D]]."""
    a = ca.MX.zeros(N_O, N_O)
    for i in range(N_O):
        a[i, i] = 3.0 + ca.sin(z[i])
        if i + 2 < N_O:
            a[i, i + 2] = z[i + 1]
            a[i + 2, i] = 0.5 * z[i]
    d = ca.MX.zeros(N_S, N_S)
    for i in range(0, N_S, 2):
        d[i:i + 2, i:i + 2] = ca.reshape(ca.vertcat(2.0 + z[N_O + i], z[0], -z[1],
                                                    2.0 + z[N_O + i + 1]), 2, 2)
    c = ca.MX.zeros(N_S, N_O)
    c[0, 1], c[1, 4], c[3, 6] = z[2], 1.0, z[3] ** 2
    return a, d, c


def dense(fn, z):
    return [np.array(m) for m in fn.call([z])]


def kept(blocks, rows, places, z, z_in, size):
    """KeptLU of the blocks [A] or [A, D, C] of J = [[A, 0], [C, D]], gathered from J's
    block system as a patch's are (woven_nlp.solve.patch.patch_newton)."""
    a = blocks[0]
    n_o = a.shape[0]
    if len(blocks) == 1:
        system = BlockSystem([[a]])
        gathers = [system.sub(np.arange(n_o), np.arange(n_o))]
    else:
        _, d, c = blocks
        system = BlockSystem([[a, ca.MX(n_o, d.shape[1])], [c, d]])
        o, s = np.arange(n_o), np.arange(n_o, n_o + d.shape[0])
        gathers = [system.sub(o, o), system.sub(s, s), system.sub(s, o)]
    return KeptLU(system.values, gathers, [z], [z_in], rows, places, size)


def test_block_lower_triangular_solve_matches_a_dense_solve():
    """dz = −J⁻¹ r placed in z's order, with rows and places permuted as a patch's are."""
    z = ca.MX.sym("z", N)
    a, d, c = blocks(z)
    rng = np.random.default_rng(2)
    rows = [rng.permutation(N)[:N_O], None]
    rows[1] = np.setdiff1d(np.arange(N), rows[0])
    places = [rng.permutation(N)[:N_O], None]
    places[1] = np.setdiff1d(np.arange(N), places[0])
    z_in = rng.standard_normal(N)
    lu = kept([a, d, c], rows, places, z, z_in, N)
    lu.factorize("tag")
    assert lu.ready and lu.tag == "tag"
    r = rng.standard_normal(N)
    a_v, d_v, c_v = dense(ca.Function("b", [z], [a, d, c]), z_in)
    j = np.block([[a_v, np.zeros((N_O, N_S))], [c_v, d_v]])
    x = np.linalg.solve(j, -np.concatenate([r[rows[0]], r[rows[1]]]))
    expected = np.zeros(N)
    expected[places[0]], expected[places[1]] = x[:N_O], x[N_O:]
    np.testing.assert_allclose(lu.solve(r), expected, rtol=1e-12, atol=1e-13)
    # the factors are kept: new inputs, or the values buffer they factorised from
    # overwritten, change nothing until the next factorisation
    z_in[:] = rng.standard_normal(N)
    lu._stacked[:] = np.nan
    for values in lu._values:
        values[:] = np.nan
    np.testing.assert_allclose(lu.solve(r), expected, rtol=1e-12, atol=1e-13)
    lu.factorize()
    assert np.max(np.abs(lu.solve(r) - expected)) > 1e-6


def test_single_block_solve_matches_a_dense_solve():
    z = ca.MX.sym("z", N)
    a = blocks(z)[0]
    z_in = np.linspace(0.1, 0.7, N)
    order = np.arange(N_O)[::-1]
    lu = kept([a], [order], [order], z, z_in, N_O)
    lu.factorize()
    r = np.arange(1.0, N_O + 1)
    a_v = dense(ca.Function("b", [z], [a]), z_in)[0]
    expected = np.zeros(N_O)
    expected[order] = np.linalg.solve(a_v, -r[order])
    np.testing.assert_allclose(lu.solve(r), expected, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("value", [0.0, np.nan])
def test_singular_or_non_finite_matrix_raises(value):
    """A zero pivot (exactly singular) or a NaN entry raises RuntimeError, the Newton
    iteration's signal to hand the increment to its fallback; nothing is kept."""
    z = ca.MX.sym("z", 2)
    a = ca.MX.zeros(2, 2)
    a[0, 0], a[1, 1], a[0, 1] = z[0], z[1], 1.0
    z_in = np.array([1.0, value])
    lu = kept([a], [np.arange(2)], [np.arange(2)], z, z_in, 2)
    with pytest.raises(RuntimeError):
        lu.factorize()
    assert not lu.ready

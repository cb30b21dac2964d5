"""The nested-dissection order (woven_nlp.sparse_order) on a saddle-point system of a grid.

References: the fill of the natural (row-by-row) order of the same matrix, and an
elimination without pivoting in the computed order (every pivot non-zero), against
the order that puts the multipliers first (whose first pivot is zero).
"""

import casadi as ca
import numpy as np

from woven_nlp.sparse_order import BlockSystem, nested_dissection


def grid_kkt(n):
    """[[H, Bᵀ], [B, 0]]: H the 5-point stencil 4.5/−1 on an n × n grid, B one multiplier
    per 2 × 2 block of vertices (its own four: the blocks do not overlap, so every
    leading block of a valid order is regular); xy of every unknown, 1 for a multiplier."""
    idx = np.arange(n * n).reshape(n, n)
    rows, cols, vals = [], [], []

    def couple(a, b, v):
        rows.extend([a, b])
        cols.extend([b, a])
        vals.extend([v, v])

    for i in range(n):
        for j in range(n):
            rows.append(idx[i, j])
            cols.append(idx[i, j])
            vals.append(4.5)
            if i + 1 < n:
                couple(idx[i, j], idx[i + 1, j], -1.0)
            if j + 1 < n:
                couple(idx[i, j], idx[i, j + 1], -1.0)
    xy = [(i, j) for i in range(n) for j in range(n)]
    for bi in range(n // 2):
        for bj in range(n // 2):
            mult = len(xy)
            xy.append((2 * bi + 0.5, 2 * bj + 0.5))
            for k, (di, dj) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):
                couple(mult, idx[2 * bi + di, 2 * bj + dj], 1.0 + 0.1 * k)
    size = len(xy)
    rank = np.r_[np.zeros(n * n, int), np.ones(size - n * n, int)]
    return ca.DM.triplet(rows, cols, ca.DM(vals), size, size), np.array(xy, float), rank


def order_of(a, xy, rank):
    n = a.shape[0]
    return nested_dissection(a.sparsity(), np.arange(n), xy, xy.T[::-1].copy(), rank)


def cholesky_fill(a, order):
    p = [int(i) for i in order]
    sp = a[p, p].sparsity()
    return (sp + sp.T).ldl(False)[0].nnz()


def smallest_pivot(a, order):
    """|pivot| of the elimination without pivoting in ``order`` (0 if one vanishes)."""
    p = [int(i) for i in order]
    m = np.array(a[p, p])
    smallest = np.inf
    for k in range(m.shape[0]):
        smallest = min(smallest, abs(m[k, k]))
        if m[k, k] == 0.0:
            return 0.0
        m[k + 1:, k:] -= np.outer(m[k + 1:, k] / m[k, k], m[k, k:])
    return smallest


def test_nested_dissection_fills_far_less_than_the_natural_order():
    a, xy, rank = grid_kkt(40)
    order = order_of(a, xy, rank)
    assert sorted(order.tolist()) == list(range(a.shape[0]))
    natural = cholesky_fill(a, np.arange(a.shape[0]))
    # the natural order fills a band as wide as a grid line and, the multipliers last,
    # their rows; nested dissection ~n² log n: 4.7e5 against 4.1e4 non-zeros here
    assert cholesky_fill(a, order) < natural / 5


def test_every_zero_diagonal_is_eliminated_after_a_pivot():
    a, xy, rank = grid_kkt(12)
    order = order_of(a, xy, rank)
    multipliers_first = np.r_[np.flatnonzero(rank), np.flatnonzero(rank == 0)]
    assert smallest_pivot(a, multipliers_first) == 0.0  # the check can fail
    # the pivots are the stencil's 4.5 reduced by fill, or a multiplier's −Σ b²/h of its
    # block, ~0.2 at the least here: 1e-6 is far below both
    assert smallest_pivot(a, order) > 1e-6


def test_block_system_gathers_the_blocks_in_any_order():
    a, _, _ = grid_kkt(6)
    n = a.shape[0]
    h = n // 2
    blocks = [[ca.MX(a[:h, :h]), ca.MX(a[:h, h:])], [ca.MX(a[h:, :h]), ca.MX(a[h:, h:])]]
    system = BlockSystem(blocks)
    order = np.random.default_rng(2).permutation(n)
    p = [int(i) for i in order]
    gathered = ca.evalf(system.sub(order, order))
    assert gathered.sparsity() == a[p, p].sparsity()
    assert float(ca.mmax(ca.fabs(gathered - a[p, p]))) == 0.0

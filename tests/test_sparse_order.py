"""The nested-dissection order and the block system (woven_nlp.numerics.sparse_order).

References: on a saddle-point system of a grid, the fill of the natural (row-by-row)
order of the same matrix, and an elimination without pivoting in the computed order
(every pivot non-zero), against the order that puts the multipliers first (whose
first pivot is zero); on random systems, the order's defining properties (a
permutation, the unknowns outside every cluster last, a cluster's unknowns by rank, a
single leaf in the order of its keys) and, every diagonal non-zero, the order of a
plain recursive dissection written here from the module docstring, one part at a
time with Python sets; the block system's places and submatrices against a dense
numpy assembly of the same blocks.
"""

from collections import Counter

import casadi as ca
import numpy as np
import pytest
from scipy.sparse import csc_matrix

from woven_nlp.numerics.sparse_order import BlockSystem, nested_dissection, triplet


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
    return nested_dissection(triplet(a.sparsity()), np.arange(n), xy, xy.T[::-1].copy(), rank)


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


def stacked_values(system):
    """The blocks' non-zeros as BlockSystem.values gives them, evaluated and stacked."""
    return np.concatenate([np.array(ca.evalf(v)).ravel() for v in system.values])


def gathered(system, gather):
    """The submatrix a Gather describes, as a SciPy CSC matrix of the stacked values."""
    return csc_matrix((stacked_values(system)[gather.index], gather.indices, gather.indptr),
                      shape=gather.shape)


def test_block_system_gathers_the_blocks_in_any_order():
    a, _, _ = grid_kkt(6)
    n = a.shape[0]
    h = n // 2
    blocks = [[ca.MX(a[:h, :h]), ca.MX(a[:h, h:])], [ca.MX(a[h:, :h]), ca.MX(a[h:, h:])]]
    system = BlockSystem(blocks)
    order = np.random.default_rng(2).permutation(n)
    p = [int(i) for i in order]
    got = gathered(system, system.sub(order, order))
    ref = a[p, p]
    assert got.has_sorted_indices
    assert np.array_equal(got.indptr, ref.sparsity().colind())
    assert np.array_equal(got.indices, ref.sparsity().row())
    assert np.array_equal(got.data, np.array(ref.nonzeros()))


def random_blocks(rng, heights, widths, density=0.3):
    """A grid of sparse MX blocks of random patterns (one block structurally empty), and
    each block's values as a dense numpy array (0 off the pattern)."""
    blocks, dense = [], []
    for i, h in enumerate(heights):
        row, row_dense = [], []
        for j, w in enumerate(widths):
            mask = rng.random((h, w)) < (0.0 if (i, j) == (1, 0) else density)
            r, c = np.nonzero(mask)
            values = rng.uniform(1.0, 2.0, r.size) * rng.choice([-1.0, 1.0], r.size)
            block = np.zeros((h, w))
            block[r, c] = values
            sp = ca.Sparsity.triplet(h, w, r.tolist(), c.tolist())
            # the block's non-zeros in its column-major order
            order = np.lexsort((r, c))
            row.append(ca.MX(ca.DM(sp, values[order].tolist())))
            row_dense.append(block)
        blocks.append(row)
        dense.append(row_dense)
    return blocks, dense


def dense_labels(dense):
    """The labels 1, 2, ... of the blocks' non-zeros, block after block (block rows in
    turn, each block column-major), placed in the assembled matrix; 0 off the pattern."""
    out, start = [], 1
    for row in dense:
        parts = []
        for block in row:
            labels = np.zeros(block.shape)
            r, c = np.nonzero(block.T)[::-1]  # column-major: by column, then row
            labels[r, c] = np.arange(start, start + r.size)
            start += r.size
            parts.append(labels)
        out.append(np.hstack(parts))
    return np.vstack(out)


def csc_nonzeros(matrix, mask):
    """The entries of ``matrix`` at ``mask`` in column-major order."""
    return matrix.T[mask.T]


def test_block_system_places_and_submatrices_match_a_dense_assembly():
    rng = np.random.default_rng(5)
    blocks, dense = random_blocks(rng, heights=(7, 4, 5), widths=(6, 3, 8))
    system = BlockSystem(blocks)
    whole = np.block(dense)
    labels = dense_labels(dense)
    # the stacked non-zeros' places: label k + 1 sits at (rows[k], cols[k])
    assert system.shape == whole.shape and system.nnz == np.count_nonzero(labels)
    assert np.array_equal(labels[system.rows, system.cols], np.arange(1, system.nnz + 1))
    assert np.array_equal(stacked_values(system), whole[system.rows, system.cols])
    n_r, n_c = whole.shape
    choices = [(np.arange(n_r), np.arange(n_c)), (rng.permutation(n_r), rng.permutation(n_c)),
               (rng.permutation(n_r)[:9], range(4, 12)),
               (rng.integers(0, n_r, 20), rng.integers(0, n_c, 15)),  # repeated rows, columns
               (np.arange(3, 10), np.arange(n_c)), (range(n_r - 1), [5]),  # runs, one column
               (np.arange(9, 2, -1), np.arange(2, 5)), ([2, 3, 5, 6], [0, 1, 1, 2]),
               (np.arange(0), range(n_c))]  # a decreasing run, broken runs, no row
    for rows, cols in choices:
        rows, cols = np.asarray(rows), np.asarray(cols)
        ref, ref_mask = whole[np.ix_(rows, cols)], labels[np.ix_(rows, cols)] != 0
        got = gathered(system, system.sub(rows, cols))
        assert got.shape == ref.shape
        assert np.array_equal(got.toarray() != 0, ref_mask)
        # the same entries, in the column-major order of the submatrix's pattern
        assert got.has_sorted_indices
        assert np.array_equal(got.data, csc_nonzeros(ref, ref_mask))


def test_block_system_names_a_block_of_the_wrong_shape():
    blocks = [[ca.MX.sym("a", 3, 2), ca.MX.sym("b", 3, 4)], [ca.MX.sym("c", 2, 2),
                                                             ca.MX.sym("d", 2, 3)]]
    with pytest.raises(ValueError, match=r"block \(1, 1\) is \(2, 3\).*\(2, 4\)"):
        BlockSystem(blocks)
    with pytest.raises(ValueError, match="block row 1 has 1 blocks, the first 2"):
        BlockSystem([blocks[0], [ca.MX.sym("e", 2, 6)]])


def random_system(rng, n, m, diagonal):
    """A random symmetric pattern of n unknowns in m clusters (some unknowns in none: −1),
    the clusters on a plane; ``diagonal`` of the unknowns with a structural diagonal."""
    r, c = rng.integers(0, n, 4 * n), rng.integers(0, n, 4 * n)
    d = np.flatnonzero(diagonal)
    r, c = np.r_[r, c, d], np.r_[c, r, d]
    pattern = ca.Sparsity.triplet(n, n, r.tolist(), c.tolist())
    cluster = rng.integers(0, m, n)
    cluster[rng.random(n) < 0.05] = -1
    xy = rng.integers(0, 12, (m, 2)).astype(float)
    keys = rng.random((2, m))
    return pattern, cluster, xy, keys, rng.integers(0, 3, n)


def test_nested_dissection_orders_every_unknown_once_outsiders_last_ranks_in_order():
    rng = np.random.default_rng(11)
    for trial in range(20):
        n, m = 300, 60
        diagonal = rng.random(n) < (1.0 if trial % 2 else 0.7)
        pattern, cluster, xy, keys, rank = random_system(rng, n, m, diagonal)
        order = nested_dissection(triplet(pattern), cluster, xy, keys, rank, leaf=8)
        assert np.array_equal(np.sort(order), np.arange(n))
        outside = np.flatnonzero(cluster < 0)
        assert set(order[n - outside.size:]) == set(outside)
        for c in range(m):  # a cluster's unknowns by rank
            assert np.all(np.diff(rank[order[cluster[order] == c]]) >= 0)
        if diagonal.all():  # no zero diagonal: no cluster moves, each one contiguous
            place = cluster[order]
            starts = np.flatnonzero(np.r_[True, place[1:] != place[:-1]])
            assert len(starts) == len(np.unique(place))


def test_a_single_leaf_keeps_the_order_of_its_keys():
    """leaf ≥ m: no dissection, the clusters in np.lexsort order of their keys, each
    cluster's unknowns by rank (every diagonal non-zero: no pivot to wait for)."""
    rng = np.random.default_rng(3)
    n, m = 200, 40
    pattern, cluster, xy, keys, rank = random_system(rng, n, m, np.ones(n, dtype=bool))
    order = nested_dissection(triplet(pattern), cluster, xy, keys, rank, leaf=m)
    position = np.empty(m + 1)
    position[np.lexsort(keys)] = np.arange(m)
    position[m] = m
    key = position[np.where(cluster >= 0, cluster, m)]
    expected = sorted(range(n), key=lambda i: (key[i], rank[i], i))
    assert order.tolist() == expected


def first_without_pivot(pattern, order):
    """The unknowns with a zero diagonal none of whose neighbours precedes them."""
    a = np.array(ca.DM(pattern, 1.0)) != 0
    a = a | a.T
    position = np.empty(order.size, dtype=int)
    position[order] = np.arange(order.size)
    late = []
    for i in np.flatnonzero(~np.diag(a)):
        neighbours = np.flatnonzero(a[i])
        neighbours = neighbours[neighbours != i]
        if neighbours.size and position[neighbours].min() > position[i]:
            late.append(i)
    return late


def test_a_zero_diagonal_waits_for_a_neighbour_pivot(monkeypatch):
    """Keys that put each leaf's multipliers first: their clusters move behind a pivot;
    one pass alone (whose moves the returned order does not hold yet) leaves them first."""
    a, xy, rank = grid_kkt(12)
    args = (triplet(a.sparsity()), np.arange(a.shape[0]), xy, np.vstack([xy.T[::-1], -rank]), rank)
    order = nested_dissection(*args)
    assert first_without_pivot(a.sparsity(), order) == []
    monkeypatch.setattr("woven_nlp.numerics.sparse_order.PIVOT_PASSES", 1)
    assert first_without_pivot(a.sparsity(), nested_dissection(*args)) != []


def recursive_dissection(edges, xy, keys, leaf):
    """The clusters in the order of the module docstring's recursion, one part at a time:
    split at the median of the wider coordinate, rounded (half to even) if that stays
    strictly inside; the separator the hubs (more than two cut edges), then of the other
    cut edges the ends on the side with fewer of them (the lower on a tie), each sorted;
    the lower half, the upper half, then the separator; a leaf or the separator by
    np.lexsort of their keys (ties: in the order given)."""
    neighbours = {c: set() for c in range(xy.shape[0])}
    for a, b in edges:
        if a != b:
            neighbours[a].add(b)
            neighbours[b].add(a)
    out = []

    def by_keys(v):
        return [v[i] for i in np.lexsort(keys[:, v])] if v else []

    def dissect(v):  # v ascending
        if len(v) <= leaf:
            out.extend(by_keys(v))
            return
        points = xy[v]
        axis = int(np.argmax(points.max(axis=0) - points.min(axis=0)))
        coord = points[:, axis]
        median = float(np.median(coord))
        cut = float(np.round(median))
        if not coord.min() < cut < coord.max():
            cut = median
        lower = [c for c, x in zip(v, coord) if x < cut]
        upper = [c for c, x in zip(v, coord) if x >= cut]
        if not lower or not upper:
            out.extend(by_keys(v))
            return
        crossing = [(a, b) for a in lower for b in neighbours[a] if b in set(upper)]
        ends = Counter(x for edge in crossing for x in edge)
        hubs = sorted(x for x, k in ends.items() if k > 2)
        rest = [(a, b) for a, b in crossing if a not in hubs and b not in hubs]
        ends_lower, ends_upper = sorted({a for a, _ in rest}), sorted({b for _, b in rest})
        sep = hubs + (ends_lower if len(ends_lower) <= len(ends_upper) else ends_upper)
        dissect([c for c in lower if c not in sep])
        dissect([c for c in upper if c not in sep])
        out.extend(by_keys(sep))

    dissect(list(range(xy.shape[0])))
    return out


def grid_with_hub(rng, g):
    """A g × g 5-point grid of unknowns, one cluster each, and a hub coupled to a random
    third of them, at the grid's centre: separators of hubs and of cover ends."""
    idx = np.arange(g * g).reshape(g, g)
    hub = g * g
    pairs = [(idx[i, j], idx[i + 1, j]) for i in range(g - 1) for j in range(g)]
    pairs += [(idx[i, j], idx[i, j + 1]) for i in range(g) for j in range(g - 1)]
    pairs += [(hub, int(k)) for k in np.flatnonzero(rng.random(g * g) < 1 / 3)]
    r = [a for a, _ in pairs] + [b for _, b in pairs] + list(range(hub + 1))
    c = [b for _, b in pairs] + [a for a, _ in pairs] + list(range(hub + 1))
    pattern = ca.Sparsity.triplet(hub + 1, hub + 1, r, c)
    xy = np.array([(i, j) for i in range(g) for j in range(g)] + [((g - 1) / 2,) * 2], float)
    return pattern, np.arange(hub + 1), xy


def test_nested_dissection_orders_like_the_plain_recursion():
    """Every diagonal non-zero (no cluster waits for a pivot): the clusters in the order of
    the recursion, each one's unknowns by rank, then by index; the unknowns outside
    every cluster last. Coordinates on a grid (many ties at the median and the cut),
    and scattered; keys with ties, or all equal; a grid graph with a hub."""
    rng = np.random.default_rng(7)
    for trial in range(24):
        n = int(rng.integers(20, 400))
        m = int(rng.integers(2, n // 2))
        pattern, cluster, xy, keys, rank = random_system(rng, n, m, np.ones(n, dtype=bool))
        if trial % 3 == 1:
            xy = rng.random((m, 2)) * 7.0
        if trial % 4 == 2:
            keys = rng.integers(0, 3, (2, m)).astype(float)
        if trial % 4 == 3:  # every key tied: a separator in the order hubs, then ends
            keys = np.zeros((1, m))
        leaf = int(rng.choice([1, 3, 8, 20]))
        if trial % 6 == 5:
            pattern, cluster, xy = grid_with_hub(rng, int(rng.integers(5, 14)))
            n = m = xy.shape[0]
            keys, rank = np.zeros((1, m)), rng.integers(0, 2, n)
        r, c = pattern.get_triplet()
        edges = [(cluster[i], cluster[j]) for i, j in zip(r, c)
                 if cluster[i] >= 0 and cluster[j] >= 0]
        clusters = recursive_dissection(edges, xy, keys, leaf)
        assert sorted(clusters) == list(range(m))
        place = {c: k for k, c in enumerate(clusters)}
        place[-1] = m
        expected = sorted(range(n), key=lambda i: (place[cluster[i]], rank[i], i))
        order = nested_dissection(triplet(pattern), cluster, xy, keys, rank, leaf=leaf)
        assert order.tolist() == expected, trial


def test_without_clusters_the_order_is_by_rank():
    """Every unknown outside the clusters (none at all): one block, by rank, then index,
    whatever the diagonals."""
    rng = np.random.default_rng(4)
    n = 60
    pattern, _, _, _, rank = random_system(rng, n, 5, rng.random(n) < 0.5)
    order = nested_dissection(triplet(pattern), np.full(n, -1), np.zeros((0, 2)), np.zeros((2, 0)), rank)
    assert order.tolist() == sorted(range(n), key=lambda i: (rank[i], i))


def test_triplet_reads_a_pattern_as_casadi_lists_it():
    rng = np.random.default_rng(11)
    for h, w, density in ((7, 9, 0.3), (12, 5, 0.05), (1, 1, 1.0), (6, 6, 0.0)):
        mask = rng.random((h, w)) < density
        mask[:, w // 2] = False  # an empty column
        r, c = np.nonzero(mask)
        pattern = ca.Sparsity.triplet(h, w, r.tolist(), c.tolist())
        rows, cols = triplet(pattern)
        assert rows.tolist() == list(pattern.row())
        assert cols.tolist() == pattern.get_triplet()[1]

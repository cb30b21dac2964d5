r"""A fill-reducing order of a sparse system whose unknowns sit at points of a plane.

Nested dissection by coordinates, on clusters of unknowns: the clusters are split
at the median of their wider coordinate (rounded to a line of clusters, where
the cut costs least on a patch, woven_nlp.patch_order), the clusters that couple
the two halves (a vertex cover of the cut edges, hubs first) become the
separator, and each half is ordered the same way before it; a part of at most
``leaf`` clusters keeps the order of its sort keys. On a graph like a 2-D grid
of n vertices the separators have O(√n) vertices and the LU of the reordered
matrix O(n log n) non-zeros and O(n^1.5) operations, where the AMD order of the
whole system or the elimination of one line of the grid after another fill in
far more.

An unknown with a structurally zero diagonal (a multiplier, a height the
Lagrangian is linear in) is a pivot only once an unknown it couples to has been
eliminated before it (the fill of that elimination is its diagonal): a cluster
orders its unknowns by rank, and a cluster whose first such unknown still
precedes all its neighbours moves behind the first neighbour that is a pivot, so
that a threshold-pivoting LU (CSparse's, tolerance 1e-8) keeps the diagonal and
with it the order and the fill.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: clusters a part keeps in the order of its keys instead of being split further
LEAF_CLUSTERS = 48
#: passes of moving clusters behind their pivots (a moved cluster may hold the pivot
#: another waits for)
PIVOT_PASSES = 4


def _distinct(values: np.ndarray, kind: str = "quicksort") -> np.ndarray:
    """The sorted distinct values (np.unique by sorting: its hashing is far slower on
    large integer arrays); ``kind="stable"`` for values made of a few sorted runs (a
    merge)."""
    values = np.sort(values, kind=kind)
    return values[np.concatenate([[True], values[1:] != values[:-1]])] if values.size else values


def _graph(src, dst, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(indptr, indices) of the symmetric graph of the edges src–dst, no self loops: the
    distinct keys src·n + dst, those of the reversed edges (the same set, sorted again),
    merged, and the diagonal dropped."""
    forward = _distinct(src * n + dst)
    head, tail = np.divmod(forward, n)
    key = _distinct(np.concatenate([forward, np.sort(tail * n + head)]), kind="stable")
    head, tail = np.divmod(key, n)
    off = head != tail
    return np.concatenate([[0], np.cumsum(np.bincount(head[off], minlength=n))]), tail[off]


def _triplet(pattern: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    rows = np.fromiter(pattern.row(), dtype=np.int64, count=pattern.nnz())
    return rows, np.repeat(np.arange(pattern.size2()), np.diff(pattern.colind()))


def _neighbours(indptr, indices, vertices):
    """(vertex, neighbour) of every edge leaving ``vertices``."""
    starts, counts = indptr[vertices], indptr[vertices + 1] - indptr[vertices]
    total = int(counts.sum())
    if total == 0:
        return vertices[:0], vertices[:0]
    shift = np.repeat(starts - np.cumsum(counts) + counts, counts)
    return np.repeat(vertices, counts), indices[np.arange(total) + shift]


def _separator(indptr, indices, side, part_a, mark):
    """A vertex cover of the edges between side-0 and side-1 vertices: the vertices with
    more than two cut edges (hubs such as a closure multiplier) first, then of each
    remaining edge the end on the side with fewer such ends. ``mark``: all False, a
    scratch array of the vertices (left all False)."""
    u, v = _neighbours(indptr, indices, part_a)
    cut = side[v] == 1
    u, v = u[cut], v[cut]
    if u.size == 0:
        return u
    ends = np.sort(np.concatenate([u, v]))
    hubs = _distinct(ends[:-2][ends[:-2] == ends[2:]])  # the ends of three edges or more
    if hubs.size:
        mark[hubs] = True
        open_ = ~(mark[u] | mark[v])
        mark[hubs] = False
        u, v = u[open_], v[open_]
    ua, vb = _distinct(u), _distinct(v)
    return np.concatenate([hubs, ua if ua.size <= vb.size else vb])


def nested_dissection(pattern: ca.Sparsity, cluster: np.ndarray, xy: np.ndarray,
                      keys: np.ndarray, rank: np.ndarray, leaf: int = LEAF_CLUSTERS) -> np.ndarray:
    """The order (a permutation of the unknowns) described in the module docstring.

    The dissection splits clusters of unknowns (``cluster``: each unknown's cluster,
    −1 for the unknowns coupled to the whole system, ordered at the end), at the
    clusters' coordinates ``xy`` (m, 2); ``keys`` (k, m) order the clusters of a leaf
    (np.lexsort: the last row first), ``rank`` the unknowns of a cluster."""
    n, m = pattern.size1(), xy.shape[0]
    rows, cols = _triplet(pattern)
    c_rows, c_cols = cluster[rows], cluster[cols]
    inner = (c_rows >= 0) & (c_cols >= 0)
    indptr, indices = _graph(c_rows[inner], c_cols[inner], m)
    side = np.full(m, -1, dtype=np.int8)  # −1: outside the part being split
    mark = np.zeros(m, dtype=bool)        # scratch: the separator's clusters
    out = []

    def leaf_order(v):
        return v[np.lexsort(keys[:, v])]

    def dissect(v):
        if v.size <= leaf:
            out.append(leaf_order(v))
            return
        points = xy[v]
        axis = int(np.argmax(points.max(axis=0) - points.min(axis=0)))
        coord = points[:, axis]
        median = np.median(coord)
        cut = np.round(median)  # through a line of clusters, if inside
        if not (coord.min() < cut < coord.max()):
            cut = median
        below = coord < cut
        if below.all() or not below.any():
            out.append(leaf_order(v))
            return
        side[v] = ~below
        sep = _separator(indptr, indices, side, v[below], mark)
        side[v] = -1
        mark[sep] = True
        kept = ~mark[v]
        mark[sep] = False
        dissect(v[below & kept])
        dissect(v[~below & kept])
        out.append(leaf_order(sep))

    dissect(np.arange(m))
    place = np.empty(m + 1)
    place[np.concatenate(out)] = np.arange(m)
    place[m] = m  # the unknowns outside every cluster: last
    cluster = np.where(cluster >= 0, cluster, m)
    zero_diagonal = np.ones(n, dtype=bool)
    zero_diagonal[rows[rows == cols]] = False
    off = rows != cols  # every coupling of two unknowns, both ways (repeats do not matter)
    edges = np.concatenate([rows[off], cols[off]]), np.concatenate([cols[off], rows[off]])
    for _ in range(PIVOT_PASSES):
        order = np.lexsort((rank, place[cluster]))
        if not _late_clusters(edges, order, cluster, zero_diagonal, place):
            break
    return order


def _first_neighbour(edges, position, of=None) -> np.ndarray:
    """Per unknown, the least ``position`` of its neighbours (n if none); of the unknowns
    in the mask ``of`` only (n for the others), if given."""
    u, w = edges
    if of is not None:
        keep = of[u]
        u, w = u[keep], w[keep]
    first = np.full(position.size, position.size)
    np.minimum.at(first, u, position[w])
    return first


def _late_clusters(edges, order, cluster, zero_diagonal, place) -> bool:
    """Move behind its first neighbour that is a pivot every cluster whose first
    zero-diagonal unknown precedes all its neighbours (module docstring); False if none.
    ``edges``: (u, w) of every coupling, both ways."""
    n = order.size
    position = np.empty(n, dtype=np.int64)
    position[order] = np.arange(n)
    lead_pos = np.full(place.size, n)  # per cluster: its first zero-diagonal unknown
    v = np.flatnonzero(zero_diagonal)
    np.minimum.at(lead_pos, cluster[v], position[v])
    lead = order[lead_pos[lead_pos < n]]
    is_lead = np.zeros(n, dtype=bool)
    is_lead[lead] = True
    earliest = _first_neighbour(edges, position, is_lead)
    early = lead[earliest[lead] > position[lead]]
    early = early[cluster[early] < place.size - 1]
    if early.size == 0:
        return False
    # a pivot outside the cluster: a non-zero diagonal, or a neighbour before it (and
    # not itself waiting)
    before = _first_neighbour(edges, position)
    waiting = np.zeros(place.size, dtype=bool)
    waiting[cluster[early]] = True
    is_early = np.zeros(n, dtype=bool)
    is_early[early] = True
    u, w = edges
    good = is_early[u] & (cluster[w] != cluster[u]) & (
        ~zero_diagonal[w] | ((before[w] < position[w]) & ~waiting[cluster[w]]))
    target = _first_neighbour((u[good], w[good]), position)
    movable = early[target[early] < n]
    place[cluster[movable]] = place[cluster[order[target[movable]]]] + 0.5
    return movable.size > 0


class BlockSystem:
    """A matrix of sparse MX blocks (a list of block rows, all of the same width),
    assembled in a given order of its rows and columns as one gather of the blocks'
    non-zeros (no concatenation of the sparse blocks at every evaluation).

    ``labels`` (a DM of the whole matrix's pattern) numbers the blocks' non-zeros 1, 2,
    ... block after block (block row after block row; in a block, in its column-major
    order). A block row's labels run in the column-major order of its horizontal
    concatenation, and in column c of the whole matrix the entries of each block row
    follow those of the rows above: the labels are placed from the block rows' column
    counts alone (no Python list of the non-zeros' rows)."""

    def __init__(self, blocks):
        row_patterns = [ca.horzcat(*(block.sparsity() for block in row)) for row in blocks]
        self.pattern = ca.vertcat(*row_patterns)
        # counts[r, c]: the non-zeros of column c in block row r
        counts = np.array([np.diff(np.asarray(sp.colind(), dtype=np.int64))
                           for sp in row_patterns]).reshape(len(blocks), -1)
        # where each block row's entries of each column start in the whole matrix
        first = np.cumsum(counts, axis=0) - counts
        first += np.cumsum(counts.sum(axis=0)) - counts.sum(axis=0)
        labels, start = np.empty(self.pattern.nnz()), 1
        for count, at in zip(counts, first):
            column = np.repeat(np.arange(count.size), count)
            within = np.arange(column.size) - (np.cumsum(count) - count)[column]
            labels[at[column] + within] = np.arange(start, start + column.size)
            start += column.size
        #: non-zero k of the whole matrix is non-zero label − 1 of the stacked blocks
        self.labels = ca.DM(self.pattern, labels.tolist())
        self.values = ca.vertcat(*(ca.sparsity_cast(block, ca.Sparsity.dense(block.nnz(), 1))
                                   for row in blocks for block in row))

    def sub(self, rows, cols) -> ca.MX:
        """The rows ``rows`` and columns ``cols`` of the matrix, in these orders: the
        labels' submatrix (one index of the DM, in C++), its labels − 1 the gather's
        indices into the stacked non-zeros."""
        labels = self.labels[np.asarray(rows, dtype=np.int64).tolist(),
                             np.asarray(cols, dtype=np.int64).tolist()]
        index = ca.sparsity_cast(labels, ca.Sparsity.dense(labels.nnz(), 1)) - 1
        return ca.sparsity_cast(self.values[index], labels.sparsity())

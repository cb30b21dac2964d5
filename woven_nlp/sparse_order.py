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


def _distinct(values: np.ndarray) -> np.ndarray:
    """The sorted distinct values (np.unique by sorting: its hashing is far slower on
    large integer arrays)."""
    values = np.sort(values)
    return values[np.concatenate([[True], values[1:] != values[:-1]])] if values.size else values


def _graph(src, dst, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(indptr, indices) of the symmetric graph of the edges src–dst, no self loops."""
    off = src != dst
    src, dst = np.concatenate([src[off], dst[off]]), np.concatenate([dst[off], src[off]])
    key = _distinct(src * n + dst)
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(indptr, key // n + 1, 1)
    return np.cumsum(indptr), key % n


def _triplet(pattern: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    rows = np.asarray(pattern.row(), dtype=np.int64)
    return rows, np.repeat(np.arange(pattern.size2()), np.diff(pattern.colind()))


def _neighbours(indptr, indices, vertices):
    """(vertex, neighbour) of every edge leaving ``vertices``."""
    starts, counts = indptr[vertices], indptr[vertices + 1] - indptr[vertices]
    total = int(counts.sum())
    if total == 0:
        return vertices[:0], vertices[:0]
    shift = np.repeat(starts - np.cumsum(counts) + counts, counts)
    return np.repeat(vertices, counts), indices[np.arange(total) + shift]


def _separator(indptr, indices, side, part_a):
    """A vertex cover of the edges between side-0 and side-1 vertices: the vertices with
    more than two cut edges (hubs such as a closure multiplier) first, then of each
    remaining edge the end on the side with fewer such ends."""
    u, v = _neighbours(indptr, indices, part_a)
    cut = side[v] == 1
    u, v = u[cut], v[cut]
    if u.size == 0:
        return u
    count = np.bincount(np.concatenate([u, v]), minlength=side.size)
    hub = count > 2
    hubs = np.flatnonzero(hub)
    open_ = ~(hub[u] | hub[v])
    ua, vb = _distinct(u[open_]), _distinct(v[open_])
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
    inner = (cluster[rows] >= 0) & (cluster[cols] >= 0)
    indptr, indices = _graph(cluster[rows[inner]], cluster[cols[inner]], m)
    side = np.full(m, -1, dtype=np.int8)  # −1: outside the part being split
    out = []

    def leaf_order(v):
        return v[np.lexsort(keys[:, v])]

    def dissect(v):
        if v.size <= leaf:
            out.append(leaf_order(v))
            return
        lo, hi = xy[v].min(axis=0), xy[v].max(axis=0)
        axis = int(np.argmax(hi - lo))
        coord = xy[v, axis]
        cut = np.round(np.median(coord))  # through a line of clusters, if inside
        if not (coord.min() < cut < coord.max()):
            cut = np.median(coord)
        below = coord < cut
        if below.all() or not below.any():
            out.append(leaf_order(v))
            return
        side[v] = np.where(below, 0, 1)
        sep = _separator(indptr, indices, side, v[below])
        side[v] = -1
        in_sep = np.zeros(m, dtype=bool)
        in_sep[sep] = True
        dissect(v[below & ~in_sep[v]])
        dissect(v[~below & ~in_sep[v]])
        out.append(leaf_order(sep))

    dissect(np.arange(m))
    place = np.empty(m + 1)
    place[np.concatenate(out)] = np.arange(m)
    place[m] = m  # the unknowns outside every cluster: last
    cluster = np.where(cluster >= 0, cluster, m)
    zero_diagonal = np.ones(n, dtype=bool)
    zero_diagonal[rows[rows == cols]] = False
    graph = _graph(rows, cols, n)
    for _ in range(PIVOT_PASSES):
        order = np.lexsort((rank, place[cluster]))
        if not _late_clusters(graph, order, cluster, zero_diagonal, place):
            break
    return order


def _late_clusters(graph, order, cluster, zero_diagonal, place) -> bool:
    """Move behind its first neighbour that is a pivot every cluster whose first
    zero-diagonal unknown precedes all its neighbours (module docstring); False if none."""
    n = order.size
    position = np.empty(n, dtype=np.int64)
    position[order] = np.arange(n)
    lead_pos = np.full(place.size, n)  # per cluster: its first zero-diagonal unknown
    v = np.flatnonzero(zero_diagonal)
    np.minimum.at(lead_pos, cluster[v], position[v])
    lead = order[lead_pos[lead_pos < n]]
    u, w = _neighbours(*graph, lead)
    earliest = np.full(n, n)
    np.minimum.at(earliest, u, position[w])
    early = lead[earliest[lead] > position[lead]]
    early = early[cluster[early] < place.size - 1]
    if early.size == 0:
        return False
    # a pivot outside the cluster: a non-zero diagonal, or a neighbour before it (and
    # not itself waiting)
    before = np.full(n, n)
    u, w = _neighbours(*graph, np.arange(n))
    np.minimum.at(before, u, position[w])
    waiting = np.zeros(place.size, dtype=bool)
    waiting[cluster[early]] = True
    u, w = _neighbours(*graph, early)
    good = (cluster[w] != cluster[u]) & (~zero_diagonal[w] | ((before[w] < position[w])
                                                               & ~waiting[cluster[w]]))
    target = np.full(n, n)
    np.minimum.at(target, u[good], position[w[good]])
    movable = early[target[early] < n]
    place[cluster[movable]] = place[cluster[order[target[movable]]]] + 0.5
    return movable.size > 0


class BlockSystem:
    """A matrix of sparse MX blocks (a list of block rows), assembled in a given order of
    its rows and columns as one gather of the blocks' non-zeros (no concatenation of the
    sparse blocks at every evaluation)."""

    def __init__(self, blocks):
        labels, values, start = [], [], 1
        for row in blocks:
            parts = []
            for block in row:
                sp = block.sparsity()
                parts.append(ca.DM(sp, np.arange(start, start + sp.nnz(), dtype=float)))
                values.append(ca.sparsity_cast(block, ca.Sparsity.dense(sp.nnz(), 1)))
                start += sp.nnz()
            labels.append(ca.horzcat(*parts))
        #: non-zero k of the whole matrix is non-zero label − 1 of the stacked blocks
        self.labels = ca.vertcat(*labels)
        self.values = ca.vertcat(*values)
        self.pattern = self.labels.sparsity()

    def sub(self, rows, cols) -> ca.MX:
        """The rows ``rows`` and columns ``cols`` of the matrix, in these orders."""
        labels = self.labels[[int(i) for i in rows], [int(i) for i in cols]]
        index = np.asarray(labels.nonzeros(), dtype=np.int64) - 1
        return ca.sparsity_cast(self.values[index.tolist()], labels.sparsity())

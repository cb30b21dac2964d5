r"""A fill-reducing order of a sparse system whose unknowns sit at points of a plane.

Nested dissection by coordinates, on clusters of unknowns: the clusters are split
at the median of their wider coordinate (rounded to a line of clusters, where
the cut costs least on a patch, woven_nlp.solve.patch.patch_order), the clusters that couple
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
that a threshold-pivoting LU (CSparse's, or SuperLU's in woven_nlp.numerics.kept_lu, tolerance
1e-8) keeps the diagonal and with it the order and the fill.
"""

from __future__ import annotations

from typing import NamedTuple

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


def _edges(src, dst) -> tuple[np.ndarray, np.ndarray]:
    """The distinct edges {src, dst} (no self loops among them, fewer than 2³¹ vertices)
    as (a, b), a < b: the distinct keys a·2³² + b."""
    low, high = np.minimum(src, dst).astype(np.int64), np.maximum(src, dst)
    key = _distinct(np.left_shift(low, 32) | high)
    return np.right_shift(key, 32), key & 0xFFFFFFFF


def triplet(pattern: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    """(row, column) of every non-zero, in column-major order; the rows the non-zeros of
    diag(0, 1, ..., n − 1) · pattern, which CasADi writes into a numpy buffer (faster
    than a Python list of them)."""
    x = ca.MX.sym("x", pattern.size1())
    rows = ca.Function("rows", [x], [ca.mtimes(ca.diag(x), ca.MX.ones(pattern))])
    buffer, evaluate = rows.buffer()
    numbers, out = np.arange(float(pattern.size1())), np.empty(pattern.nnz())
    buffer.set_arg(0, memoryview(numbers))
    buffer.set_res(0, memoryview(out))
    evaluate()
    cols = np.repeat(np.arange(pattern.size2()), np.diff(pattern.colind()))
    return out.astype(np.int64), cols


def _separators(a, b, label_a, label_b, label, n_parts, m):
    """Per part being split, a vertex cover of the edges between its two sides: the
    vertices with more than two cut edges (hubs such as a closure multiplier), then of
    each remaining edge the end on the side with fewer such ends (the lower side on a
    tie). (a, b): the edges, (label_a, label_b) their ends' ``label``: 2·part + side (1
    upper) of the vertices of the parts, −1 of the others. Returns the masks (in the
    separator, a hub)."""
    cut = (label_a ^ label_b) == 1  # a part's, across its cut
    a, b, a_lower = a[cut], b[cut], (label_a[cut] & 1) == 0
    hub = np.bincount(np.concatenate([a, b]), minlength=m) > 2
    open_ = ~(hub[a] | hub[b])
    a, b, a_lower = a[open_], b[open_], a_lower[open_]
    u, v = _distinct(np.where(a_lower, a, b)), _distinct(np.where(a_lower, b, a))
    n_a = np.bincount(label[u] // 2, minlength=n_parts)
    n_b = np.bincount(label[v] // 2, minlength=n_parts)
    in_sep = hub.copy()
    u, v = u[(n_a <= n_b)[label[u] // 2]], v[(n_a > n_b)[label[v] // 2]]
    in_sep[u], in_sep[v] = True, True
    return in_sep, hub


def _dissection(edges, xy, keys, leaf) -> list[np.ndarray]:
    """The clusters in dissection order (module docstring), as its leaves and separators
    in turn; the recursion run level by level, every part of a level split at once.

    A part is a leaf when it has at most ``leaf`` clusters or its cut leaves one side
    empty (in the order of its keys, ``keys`` (k, m), np.lexsort's: last row first, then
    by index); else its lower side, its upper side and its separator (by keys, then
    hubs first, then by index) follow one another. ``edges`` (a, b): the graph's, each
    once; a level keeps those inside the parts to be split. The clusters of the parts are
    kept in two sequences, by part and along x, by part and along y: a part's extent and
    median are read off them, and a stable sort by the children keeps both orders."""
    m = xy.shape[0]
    by_keys = np.empty(m, dtype=np.int64)  # a cluster's place in the order of the keys
    by_keys[np.lexsort(keys)] = np.arange(m)
    label = np.full(m, -1)  # of a part being split: 2·part + (1 above the cut)
    part_of = np.zeros(m, dtype=np.int64)
    pieces, children = {}, {}  # terminal node ↦ its clusters; split node ↦ its three
    seq = [np.argsort(xy[:, 0]), np.argsort(xy[:, 1])]
    flat = np.ascontiguousarray(xy, dtype=float).ravel()  # cluster c's x, y: 2c, 2c + 1
    nodes, fresh = np.array([0]), 1
    while seq[0].size:
        part = part_of[seq[0]]
        size = np.bincount(part, minlength=nodes.size)
        first = np.cumsum(size) - size
        ends = [np.stack([xy[seq[0][at], 0], xy[seq[1][at], 1]], axis=1)
                for at in (first, first + size - 1)]
        axis = np.argmax(ends[1] - ends[0], axis=1)
        each = np.arange(nodes.size)
        low, high = ends[0][each, axis], ends[1][each, axis]

        at = np.stack([first + (size - 1) // 2, first + size // 2])  # np.median's two
        middle = np.where(axis == 1, xy[seq[1][at], 1], xy[seq[0][at], 0])
        median = (middle[0] + middle[1]) / 2
        cut = np.round(median)  # through a line of clusters, if inside
        cut = np.where((low < cut) & (cut < high), cut, median)
        v = seq[0]
        below = flat[2 * v + axis[part]] < cut[part]
        n_below = np.bincount(part[below], minlength=nodes.size)
        split = (size > leaf) & (n_below > 0) & (n_below < size)
        done = ~split[part]
        _pieces(pieces, nodes, v[done], part[done], by_keys[v[done]], m)
        if done.all():
            break
        index = np.cumsum(split) - 1  # a split part's index among them
        v, below = v[~done], below[~done]
        part_of[v] = part = index[part[~done]]
        label[v] = 2 * part + ~below
        a, b = edges
        side_a, side_b = label[a], label[b]
        in_sep, hub = _separators(a, b, side_a, side_b, label, index[-1] + 1, m)
        sep = v[in_sep[v]]
        sep = sep[np.lexsort((sep, ~hub[sep], *keys[:, sep], part_of[sep]))]
        base = fresh + 3 * np.arange(index[-1] + 1)
        _pieces(pieces, base + 2, sep, part_of[sep], None, m)
        for node, lower in zip(nodes[split].tolist(), base.tolist()):
            children[node] = (lower, lower + 1, lower + 2)
        fresh = int(base[-1]) + 3
        label[sep] = -1  # no part: out of the sequences (and their edges at the next level)
        for i, s in enumerate(seq):  # by child, each child's clusters in the same order
            at = label[s]
            seq[i] = s[at >= 0][np.argsort(at[at >= 0], kind="stable")]
        count = np.bincount(label[seq[0]], minlength=2 * base.size)
        # the edges inside a child to be split (those of a separator's cluster drop out
        # at the next level, where it is in no part)
        inside = (side_a == side_b) & np.append(count > leaf, False)[side_a]
        edges = a[inside], b[inside]
        used = count > 0
        dense = np.cumsum(used) - 1
        part_of[seq[0]] = dense[label[seq[0]]]
        label[v] = -1
        used = np.flatnonzero(used)
        nodes = base[used // 2] + used % 2
    out, stack = [np.zeros(0, dtype=np.int64)], [0]
    while stack:  # the leaves and separators left to right
        node = stack.pop()
        if node in children:
            stack.extend(children[node][::-1])
        elif node in pieces:
            out.append(pieces[node])
    return out


def _pieces(pieces, nodes, v, part, place, m):
    """pieces[nodes[p]]: the clusters ``v`` of part p (``part``, ascending), in the order
    of ``place`` (distinct, < m) within a part (None: in the given order)."""
    if place is not None:
        order = np.argsort(part * m + place)
        v, part = v[order], part[order]
    bounds = np.flatnonzero(part[1:] != part[:-1]) + 1
    for p, piece in zip(part[np.r_[0, bounds]].tolist() if v.size else [],
                        np.split(v, bounds)):
        pieces[int(nodes[p])] = piece


def nested_dissection(pattern, cluster: np.ndarray, xy: np.ndarray,
                      keys: np.ndarray, rank: np.ndarray, leaf: int = LEAF_CLUSTERS) -> np.ndarray:
    """The order (a permutation of the unknowns) described in the module docstring, of
    the square pattern ``pattern`` = (rows, columns) of its non-zeros (:func:`triplet`).

    The dissection splits clusters of unknowns (``cluster``: each unknown's cluster,
    −1 for the unknowns coupled to the whole system, ordered at the end), at the
    clusters' coordinates ``xy`` (m, 2); ``keys`` (k, m) order the clusters of a leaf
    (np.lexsort: the last row first), ``rank`` the unknowns of a cluster."""
    n, m = cluster.size, xy.shape[0]
    rows, cols = (np.asarray(a, dtype=np.int64) for a in pattern)
    c_rows, c_cols = cluster[rows], cluster[cols]
    inner = (c_rows >= 0) & (c_cols >= 0) & (c_rows != c_cols)
    out = _dissection(_edges(c_rows[inner], c_cols[inner]), xy, keys, leaf)
    place = np.empty(m + 1)
    place[np.concatenate(out)] = np.arange(m)
    place[m] = m  # the unknowns outside every cluster: last
    cluster = np.where(cluster >= 0, cluster, m)
    zero_diagonal = np.ones(n, dtype=bool)
    zero_diagonal[rows[rows == cols]] = False
    # a cluster's unknowns keep their order (by rank) whatever its place: its first
    # zero-diagonal unknown, and the couplings of these, are the same in every pass
    by_rank = np.lexsort((rank, cluster))
    by_rank = by_rank[zero_diagonal[by_rank]]
    lead = by_rank[np.diff(cluster[by_rank], prepend=-1) != 0]
    lead = lead[cluster[lead] < m]
    is_lead = np.zeros(n, dtype=bool)
    is_lead[lead] = True
    off = rows != cols  # every coupling of two unknowns, both ways (repeats do not matter)
    couplings = rows[off], cols[off]
    lead_edges = _edges_of(couplings, is_lead)
    for _ in range(PIVOT_PASSES):
        order = np.lexsort((rank, place[cluster]))
        if not _late_clusters(couplings, lead, lead_edges, order, cluster, zero_diagonal, place):
            break
    return order


def _edges_of(couplings, of) -> tuple[np.ndarray, np.ndarray]:
    """(u, w) of the couplings (r, c), both ways, with u in the mask ``of``."""
    r, c = couplings
    a, b = of[r], of[c]
    return np.concatenate([r[a], c[b]]), np.concatenate([c[a], r[b]])


def _first_neighbour(edges, position) -> np.ndarray:
    """Per unknown, the least ``position`` of its neighbours (n if none): ``edges``
    (u, w), neighbour w of u."""
    u, w = edges
    first = np.full(position.size, position.size)
    np.minimum.at(first, u, position[w])
    return first


def _late_clusters(couplings, lead, lead_edges, order, cluster, zero_diagonal, place) -> bool:
    """Move behind its first neighbour that is a pivot every cluster whose first
    zero-diagonal unknown (``lead``: one per cluster, none of the unknowns outside the
    clusters) precedes all its neighbours (module docstring); False if none. ``couplings``: (r, c) of every
    coupling, one way; ``lead_edges``: those, both ways, from the unknowns in ``lead``."""
    n = order.size
    position = np.empty(n, dtype=np.int64)
    position[order] = np.arange(n)
    earliest = _first_neighbour(lead_edges, position)
    early = lead[earliest[lead] > position[lead]]
    if early.size == 0:
        return False
    # a pivot outside the cluster: a non-zero diagonal, or a neighbour before it (and
    # not itself waiting)
    is_early = np.zeros(n, dtype=bool)
    is_early[early] = True
    keep = is_early[lead_edges[0]]
    u, w = lead_edges[0][keep], lead_edges[1][keep]
    needed = np.zeros(n, dtype=bool)
    needed[w] = True
    before = _first_neighbour(_edges_of(couplings, needed), position)
    waiting = np.zeros(place.size, dtype=bool)
    waiting[cluster[early]] = True
    good = (cluster[w] != cluster[u]) & (
        ~zero_diagonal[w] | ((before[w] < position[w]) & ~waiting[cluster[w]]))
    target = _first_neighbour((u[good], w[good]), position)
    movable = early[target[early] < n]
    place[cluster[movable]] = place[cluster[order[target[movable]]]] + 0.5
    return movable.size > 0


class Gather(NamedTuple):
    """A submatrix of a :class:`BlockSystem` as SciPy's CSC arrays (``indices``,
    ``indptr``, ``shape``: its rows sorted in each column) whose non-zeros are
    ``stacked[index]``, ``stacked`` the blocks' non-zeros one block after another
    (BlockSystem.values, evaluated)."""

    index: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    shape: tuple


class BlockSystem:
    """A matrix of sparse MX blocks (a list of block rows, all of the same width),
    assembled in a given order of its rows and columns by one gather of the blocks'
    non-zeros (no concatenation of the sparse blocks at every evaluation).

    ``values``: each block's non-zeros (column-major) as a column, block row after block
    row, one block after another; ``rows``, ``cols``: the whole matrix's row and column
    of each of them, in the same order (the stacked non-zeros' places). Every pattern
    crosses from CasADi to NumPy once, written into an array (:func:`triplet`); the
    submatrices are SciPy's (:meth:`sub`), so that no large index list goes back to
    CasADi."""

    def __init__(self, blocks):
        heights = [row[0].size1() for row in blocks]
        widths = [block.size2() for block in blocks[0]]
        row_at, col_at = np.cumsum([0] + heights), np.cumsum([0] + widths)
        rows, cols, self.values = [], [], []
        for i, row in enumerate(blocks):
            if len(row) != len(widths):
                raise ValueError(f"block row {i} has {len(row)} blocks, the first "
                                 f"{len(widths)}")
            for j, block in enumerate(row):
                if block.shape != (heights[i], widths[j]):
                    raise ValueError(f"block ({i}, {j}) is {block.shape}, its row and column "
                                     f"make it {(heights[i], widths[j])}")
                r, c = triplet(block.sparsity())
                rows.append(r + row_at[i])
                cols.append(c + col_at[j])
                self.values.append(ca.sparsity_cast(block, ca.Sparsity.dense(block.nnz(), 1)))
        self.rows, self.cols = np.concatenate(rows), np.concatenate(cols)
        self.shape = (int(row_at[-1]), int(col_at[-1]))
        self._labelled = None

    @property
    def nnz(self) -> int:
        return int(self.rows.size)

    def sub(self, rows, cols) -> Gather:
        """The rows ``rows`` and columns ``cols`` of the matrix, in these orders (a row or
        column given twice is there twice): SciPy's submatrix of the matrix of labels
        1, 2, ... of the stacked non-zeros, its labels − 1 the gather's indices."""
        if self._labelled is None:
            from scipy.sparse import csc_matrix  # imported with the first patch's solver only
            self._labelled = csc_matrix((np.arange(1, self.nnz + 1, dtype=np.int64),
                                         (self.rows, self.cols)), shape=self.shape)
        rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        part = self._labelled[rows, :][:, cols]
        part.sort_indices()
        return Gather(part.data - 1, part.indices, part.indptr, part.shape)

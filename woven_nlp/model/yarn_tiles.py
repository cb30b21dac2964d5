r"""A long periodic yarn's Newton outputs from a short one's, region by region.

A periodic yarn of n crossings, q nodes apart (woven_nlp.model.yarn_layout), repeats one
region n times: region c holds the nodes within q/2 of crossing c, and crossing c's
and piece c's entries of c and e (woven_nlp.model.yarn_newton: c = [a; w; μ; λ_mean; z/L],
e = [z̄; closure; κ; z_first/L; ∇_z𝓛]); the mean-height row λ_mean and z_first belong
to region 0. Every output row of :func:`woven_nlp.model.yarn_newton.yarn_newton_function`
(∇_b𝓛, its Hessian, e and their derivatives) belongs to the region of its row, and
depends only on the entries of its own and the two neighbouring regions. Region 0
holds the yarn's seam (u before node 0 is zero: Δu₀ = u₀), the other regions are
all alike, so that the rows of region c ≥ 1 are those of region 2 of a yarn of
SHORT_CROSSINGS crossings, with every entry shifted by c − 2 regions,

    R_c(b, c, S) = R₂^short(b[shift], c[shift], S[shift]),

and the rows of region 0 are those of the short yarn's region 0 (the same seam).
:func:`tiled_function` differentiates the short yarn only and makes the long yarn's
Function of the two templates: the seam's called on region 0's entries, the other
mapped over regions 1 to n − 1, their non-zeros placed in the outputs. Entry for
entry these are the operations of the long yarn's own derivatives, and the build no
longer grows with the length of the yarn. It returns None, and the caller
differentiates the whole yarn, where a template reads an entry two regions away or
across the seam (checked on the templates' dependencies); :func:`repeat_spacing`
says which layouts are such repeats (not a finite yarn, nor a unit cell's half-wave,
nor one of SHORT_CROSSINGS crossings or fewer).

The Function is MX (a map of SX templates), slower to evaluate than the whole
yarn's SX (a call per region): woven_nlp.model.yarn_newton takes it for the second
derivatives only, evaluated once per fresh Newton step.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: crossings of the short yarn the templates are cut from (region 2 must be two
#: regions from the seam on both sides)
SHORT_CROSSINGS = 4
#: the template regions of the short yarn: region 0 (the seam) and a region like
#: every other
SEAM, INTERIOR = 0, 2


def repeat_spacing(layout) -> int | None:
    """q, the nodes between successive crossings, where ``layout`` is a periodic yarn of
    more than SHORT_CROSSINGS crossings whose every region is its first one shifted
    (its arrays invariant under a shift of q nodes and one crossing), else None."""
    n, m = layout.crossings, layout.size
    if layout.kind != "yarn" or not layout.periodic or n <= SHORT_CROSSINGS or m % n:
        return None
    q = m // n
    if not np.array_equal(layout.crossing_nodes, q * np.arange(n)):
        return None
    if layout.segment_counts is not None or layout.node_counts is not None:
        return None
    # (nodes × crossings or pieces), then (crossings or pieces × nodes)
    for array, axes in ((layout.s_coef, (0, 1)), (layout.a_coef, (0, 1)),
                        (layout.drops, (1, 0)), (layout.pieces, (1, 0))):
        if not np.array_equal(np.roll(np.roll(array, q, axes[0]), 1, axes[1]), array):
            return None
    for sides in (layout.after, layout.before):
        if not np.array_equal(np.roll(sides, 1, 0), (sides - q) % m):
            return None
    ends = [(i, (i + 1) % n) for i in range(n)]
    return q if [tuple(e) for e in layout.piece_ends] == ends else None


class Entries:
    """The entries of a vector of blocks on a yarn of ``n`` crossings ``q`` nodes apart,
    ``blocks`` a list of (kind, count): "node" (m = n q entries), "crossing" or "piece"
    (n entries), "global" (``count`` entries of region 0, never shifted; the count is
    None for the other kinds)."""

    def __init__(self, blocks, n: int, q: int):
        self.n, self.q, self.m = n, q, n * q
        sizes = [self.m if k == "node" else n if k in ("crossing", "piece") else count
                 for k, count in blocks]
        self.starts = np.cumsum([0] + sizes)[:-1]
        self.block = np.repeat(np.arange(len(sizes)), sizes)
        self.local = np.arange(self.block.size) - self.starts[self.block]
        kinds = [0 if k == "node" else 1 if k in ("crossing", "piece") else 2 for k, _ in blocks]
        self.code = np.array(kinds, int)[self.block]

    @property
    def size(self) -> int:
        return self.block.size

    def regions(self) -> np.ndarray:
        """The region of every entry."""
        node_region = (self.local + self.q // 2) // self.q % self.n
        return np.select([self.code == 0, self.code == 1], [node_region, self.local], 0)

    def offsets(self, centre: int) -> np.ndarray:
        """Every entry's signed offset from region ``centre``: in nodes from its crossing
        (a node), in regions (a crossing or a piece), its index (a global)."""
        m, n = self.m, self.n
        node = (self.local - centre * self.q + m // 2) % m - m // 2
        other = (self.local - centre + n // 2) % n - n // 2
        return np.select([self.code == 0, self.code == 1], [node, other], self.local)

    def moved(self, other: "Entries", centre: int, to) -> np.ndarray:
        """For each of ``other``'s entries (another yarn's vector of the same blocks), the
        entry here at the offset from region ``to`` that it has from region ``centre``:
        one row per region of ``to`` (a list of regions)."""
        offset = other.offsets(centre)
        to = np.asarray(to, dtype=np.int64)[:, None]
        local = np.select([other.code == 0, other.code == 1],
                          [(to * self.q + offset) % self.m, (to + offset) % self.n],
                          np.broadcast_to(offset, (to.shape[0], offset.size)))
        return self.starts[other.block] + local


def _reads_near(template: ca.Function, short: list[Entries], centre: int) -> bool:
    """Whether every output of ``template`` (region ``centre`` of the short yarn) reads
    only entries of inputs ``short`` (b, c, S) in its own region or a neighbour and,
    unless it is the seam's, none farther than one region's nodes before its crossing
    and the nodes up to the next crossing after it (so that no region it is moved to
    reads across the seam)."""
    for i, entries in enumerate(short):
        used = np.zeros(entries.size, bool)
        for k in range(template.n_out()):
            if template.nnz_out(k):
                used[np.unique(np.asarray(template.sparsity_jac(i, k).get_col(), int))] = True
        n = entries.n
        apart = (entries.regions()[used] - centre + n // 2) % n - n // 2
        if np.any(np.abs(apart) > 1):
            return False
        nodes = entries.offsets(centre)[used & (entries.code == 0)]
        if centre != SEAM and nodes.size and (nodes.min() < -entries.q
                                              or nodes.max() > entries.q - 1):
            return False
    return True


def _assembled(rows, cols, values, shape) -> ca.MX:
    """The MX matrix of ``shape`` with the non-zeros ``values`` (MX columns) at (``rows``,
    ``cols``)."""
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    order = np.lexsort((rows, cols))
    pattern = ca.Sparsity.triplet(*shape, rows[order].tolist(), cols[order].tolist())
    if pattern.nnz() != rows.size:
        raise ValueError("two regions wrote one entry of a yarn output")
    return ca.sparsity_cast(ca.vertcat(*values)[order.tolist()], pattern)


def tiled_function(short_inputs, short_outputs: dict, crossings: int, q: int, vectors: dict,
                   axes: dict, names, input_names) -> ca.Function | None:
    """The Function (b, c, S, EA, B, P) ↦ ``names`` of a periodic yarn of ``crossings``
    crossings q nodes apart, from the yarn of SHORT_CROSSINGS crossings of the same
    layout otherwise: its SX symbols ``short_inputs`` (b, c, S, EA, B, P) and
    ``short_outputs`` (name: SX). The seam's template is called on region 0's entries,
    the other regions' template mapped over regions 1 to n − 1, their non-zeros placed
    in the outputs (MX); None where a template reads beyond its neighbours or across the
    seam (module docstring). ``vectors`` gives the blocks of b, c, S and of every
    output's rows and columns (as :class:`Entries` takes them), ``axes`` each output's
    (rows, columns) vectors, None for the columns of a vector; ``input_names`` name the
    six inputs."""
    short = {k: Entries(v, SHORT_CROSSINGS, q) for k, v in vectors.items()}
    long = {k: Entries(v, crossings, q) for k, v in vectors.items()}
    arrays = [ca.MX.sym(k, long[k].size) for k in ("b", "c", "S")]
    scalars = [ca.MX.sym(k) for k in ("EA", "B", "P")]
    parts = {name: ([], [], []) for name in names}
    for centre, regions in ((SEAM, [0]), (INTERIOR, list(range(1, crossings)))):
        rows = {name: np.flatnonzero(short[axes[name][0]].regions() == centre)
                for name in names}
        template = ca.Function("yarn_region", short_inputs,
                               [short_outputs[name][rows[name].tolist(), :] for name in names])
        if not _reads_near(template, [short[k] for k in ("b", "c", "S")], centre):
            return None
        # every region's entries, one column each
        args = [ca.reshape(x[long[k].moved(short[k], centre, regions).ravel().tolist()],
                           short[k].size, len(regions))
                for k, x in zip(("b", "c", "S"), arrays)] + scalars
        mapped = template if len(regions) == 1 else template.map(len(regions), "serial")
        for i, (name, out) in enumerate(zip(names, mapped.call(args))):
            r, c = (np.asarray(x, int) for x in template.sparsity_out(i).get_triplet())
            row_key, col_key = axes[name]
            # the mapped outputs' non-zeros: region after region
            parts[name][0].append(
                long[row_key].moved(short[row_key], centre, regions)[:, rows[name][r]].ravel())
            parts[name][1].append(np.zeros(r.size * len(regions), int) if col_key is None else
                                  long[col_key].moved(short[col_key], centre, regions)[:, c].ravel())
            parts[name][2].append(ca.sparsity_cast(out, ca.Sparsity.dense(out.nnz(), 1)))
    shapes = {name: (long[r].size, 1 if c is None else long[c].size)
              for name, (r, c) in axes.items()}
    return ca.Function("yarn_newton", arrays + scalars,
                       [_assembled(*parts[name], shapes[name]) for name in names],
                       list(input_names), list(names))

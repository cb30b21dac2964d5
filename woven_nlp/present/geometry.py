r"""Yarn centrelines of a solved state as 3-D polylines (docs/model.md §1, §2, §7).

Every yarn of the domain is a chain of segments with reference lengths ℓ⁰ᵢ,
angles θᵢ and nodal axial displacements uᵢ (u₀ = 0 at the first node). Its
nodes, from the first one on (docs/model.md §2, the sign convention of
:mod:`woven_nlp.model.chain`)::

    ℓᵢ = ℓ⁰ᵢ + uᵢ₊₁ − uᵢ,    sᵢ₊₁ = sᵢ + ℓᵢ cos θᵢ,    zᵢ₊₁ = zᵢ − ℓᵢ sin θᵢ

s the coordinate along the yarn's axis (x for a warp, y for a weft). A warp k
lies in the vertical plane y = Y_k, a weft j in x = X_j, with X_j the mean over
the warps of the x of their crossing node j (and Y_k likewise from the wefts):
under uniform load every warp puts crossing j at the same x.

* Unit cell (:class:`woven_nlp.model.energy.UnitCell`): one reduced half-wave per
  family. Its whole yarns are rebuilt over the 2 × 2 repeat of the plain
  weave: the half-wave is point-symmetric about its midpoint, so its second
  half repeats the segments (angle, ℓ⁰, stretch) in reverse order, and the
  next half-wave, from trough to crown, has the opposite angles (the signs
  of :func:`woven_nlp.scene.weaves.crossing_signs`). The crown is at z = h/2, h the
  half-wave's rise (the cell's contact condition). The segments are then
  those of :func:`woven_nlp.model.patch.yarn_layout` for a periodic yarn of two
  crossings, whose Hertz weights place the contact forces.
* Patch (:class:`woven_nlp.model.patch.PatchModel`): angles, displacements and the
  heights at the crossings from ``unpack``, ℓ⁰ from ``yarn_values``; the chain
  starts at the solved height of its first crossing (periodic patch) or on
  the mid-plane (finite patch).

Node fields: height z, axial displacement u, and the contact force w_p·N
that the crossing's reaction N puts on each of its contact points (the
crossing node alone for punctual contact; zero on every other node), so
that a yarn's contact forces add up to the sum of its crossings' reactions.
A periodic yarn's polyline ends at the image of its first node one period on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from woven_nlp.model.patch import yarn_layout
from woven_nlp.scene.weaves import crossing_signs

FAMILIES = ("warp", "weft")


@dataclass(frozen=True)
class Centreline:
    """One yarn's nodes: ``points_m`` (n, 3) = (x, y, z), node fields of length n."""

    family: str                      # "warp" (along x) or "weft" (along y)
    index: int                       # k for warp k, j for weft j
    points_m: np.ndarray
    axial_displacement_m: np.ndarray
    contact_force_N: np.ndarray
    crossing_nodes: np.ndarray       # node index of each crossing along the yarn
    crossing_reaction_N: np.ndarray  # reaction of each of those crossings

    @property
    def height_m(self) -> np.ndarray:
        return self.points_m[:, 2]

    @property
    def axis(self) -> int:
        """0 (x) for a warp, 1 (y) for a weft."""
        return FAMILIES.index(self.family)

    @property
    def projected_length_m(self) -> float:
        """End-to-end length along the yarn's axis."""
        s = self.points_m[:, self.axis]
        return float(s[-1] - s[0])


@dataclass(frozen=True)
class Geometry:
    """The centrelines of every yarn of a domain in one state."""

    domain: str
    load_warp_N: float
    load_weft_N: float
    yarns: tuple[Centreline, ...]

    def family(self, name: str) -> list[Centreline]:
        return [y for y in self.yarns if y.family == name]


def _chain(theta, l0, du, z_start):
    """(s, z, u) at the nodes of one chain (module docstring)."""
    theta, l0, du = (np.asarray(v, float).ravel() for v in (theta, l0, du))
    length = l0 + du
    s = np.concatenate([[0.0], np.cumsum(length * np.cos(theta))])
    z = z_start - np.concatenate([[0.0], np.cumsum(length * np.sin(theta))])
    u = np.concatenate([[0.0], np.cumsum(du)])
    return s, z, u


def _stretches(displacements):
    """uᵢ₊₁ − uᵢ from the displacements of nodes 1..M (u₀ = 0), column by column."""
    d = np.asarray(displacements, float)
    return np.diff(np.concatenate([np.zeros((1,) + d.shape[1:]), d]), axis=0)


def _place(chains, layouts, reactions, domain, load_warp, load_weft) -> Geometry:
    """Centrelines from per-yarn (s, z, u), the families' layouts and reactions (J, K)."""
    planes = {}
    for fam, other in (("warp", "weft"), ("weft", "warp")):
        nodes = layouts[other].crossing_nodes
        # the plane of yarn q of `fam`: mean over the other family of its crossing node q
        planes[fam] = np.mean([c[0][nodes] for c in chains[other]], axis=0)
    yarns = []
    for fam in FAMILIES:
        lay = layouts[fam]
        for q, (s, z, u) in enumerate(chains[fam]):
            n = reactions[:, q] if fam == "warp" else reactions[q, :]
            pts = np.zeros((s.size, 3))
            pts[:, FAMILIES.index(fam)] = s
            pts[:, 1 - FAMILIES.index(fam)] = planes[fam][q]
            pts[:, 2] = z
            force = lay.weights.T @ n
            yarns.append(Centreline(fam, q, pts, u, force, lay.crossing_nodes.copy(),
                                    np.asarray(n, float).copy()))
    return Geometry(domain, float(load_warp), float(load_weft), tuple(yarns))


def _unit_cell(result, state, model) -> Geometry:
    sc = result.scene
    distributed = sc.contact.points > 1
    a = np.asarray(state.semi_axes, float) if distributed else np.zeros(2)
    p = model.parameter_vector(
        load_warp_N=state.load_warp, load_weft_N=state.load_weft,
        semi_axis_warp_m=a[0], semi_axis_weft_m=a[1],
        arc_warp_m=result.arc_lengths_m[0], arc_weft_m=result.arc_lengths_m[1],
        rest_projection_warp_m=result.rest_projection_m[0],
        rest_projection_weft_m=result.rest_projection_m[1])
    views = model.unpack(state.solution.x)
    rest_lengths = dict(zip(FAMILIES, (np.asarray(v, float).ravel()
                                       for v in model.reference_lengths(p))))
    n_seg = sc.discretization.segments_per_half_wave
    odd = n_seg % 2
    lay = yarn_layout(2, n_seg, sc.contact.points, periodic=True)
    sign = crossing_signs("plain", 2, 2)  # [weft j, warp k], +1 where the warp is on top
    chains = {}
    for fam in FAMILIES:
        th_r = views[f"angle_{fam}"]
        du_r = _stretches(views[f"displacement_{fam}"])
        half = [np.concatenate([v, v[::-1][odd:]]) for v in (th_r, rest_lengths[fam], du_r)]
        rise = state.values[f"rise_{fam}_m"]
        chains[fam] = []
        for q in range(2):
            signs = sign[:, q] if fam == "warp" else -sign[q, :]
            theta = np.concatenate([s * half[0] for s in signs])
            chains[fam].append(_chain(theta, np.tile(half[1], 2), np.tile(half[2], 2),
                                      0.5 * signs[0] * rise))
    reactions = np.full((2, 2), float(state.values["reaction_N"]))
    return _place(chains, {"warp": lay, "weft": lay}, reactions, result.domain,
                  state.load_warp, state.load_weft)


def _patch(result, state, model) -> Geometry:
    sc = result.scene
    j, k = model.shape
    a = (np.asarray(state.semi_axes, float) if sc.contact.points > 1
         else np.zeros(2 * j * k))
    j_scene, k_scene = result.scene.weave.weft_count, result.scene.weave.warp_count
    along = np.repeat([j_scene / j, k_scene / k], [k, j])  # one repeat may stand for the scene
    p = model.parameter_vector(state.load_warp, state.load_weft, a,
                               state.values.get("rest_arc_pieces_m", result.arc_lengths_m),
                               np.asarray(result.rest_projection_m) / along)
    x = state.solution.x
    views = model.unpack(x)
    l0 = dict(zip(FAMILIES, (np.asarray(v, float) for v in model.yarn_values(x, p))))
    layouts = {"warp": model.layout_warp, "weft": model.layout_weft}
    chains = {}
    for fam in FAMILIES:
        th, du = views[f"angle_{fam}"], _stretches(views[f"displacement_{fam}"])
        heights = views[f"height_{fam}"]
        chains[fam] = [_chain(th[:, q], l0[fam][:, q], du[:, q],
                              heights[0, q] if model.periodic else 0.0)
                       for q in range(th.shape[1])]
    reactions = np.asarray(state.values["reaction_N"], float).reshape(j, k, order="F")
    return _place(chains, layouts, reactions, result.domain, state.load_warp, state.load_weft)


def build_model(result):
    """The symbolic model of the result's domain (no solver), to read its states."""
    if result.domain == "unit-cell":
        from woven_nlp.model.energy import build_unit_cell

        return build_unit_cell(result.scene)
    from woven_nlp.model.patch import build_patch
    from woven_nlp.scene.weaves import one_repeat, repeat_scene

    scene = result.scene
    return build_patch(repeat_scene(scene) if one_repeat(scene) else scene, result.domain)


def centrelines(result, index: int = -1, model=None) -> Geometry:
    """The yarn centrelines of ``result.states[index]`` (module docstring). ``model`` is the
    problem's model (``problem.model``); built again from the scene when not given."""
    state = result.states[index]
    model = model if model is not None else build_model(result)
    if result.domain == "unit-cell":
        return _unit_cell(result, state, model)
    return _patch(result, state, model)


# --------------------------------------------------------------------------- VTK file
def write_vtk(path, loaded: Geometry, rest: Geometry | None = None) -> None:
    """The centrelines of ``loaded`` as a VTK unstructured grid (``.vtu``) written by meshio:
    each yarn a chain of line cells (meshio has no poly-line cell) tagged by the cell
    fields ``yarn`` (0.. over warps then wefts) and ``family`` (0 warp, 1 weft); point
    fields ``height_m``, ``axial_displacement_m``, ``contact_force_N``,
    ``crossing_reaction_N`` (the reaction N on each crossing node, NaN on the other
    nodes), ``yarn`` and, with ``rest``, ``displacement_from_rest_m`` (vector: loaded −
    rest position of the node)."""
    import meshio

    points, lines, yarn_id, family, fields = [], [], [], [], {
        "height_m": [], "axial_displacement_m": [], "contact_force_N": [],
        "crossing_reaction_N": [], "yarn": []}
    start = 0
    for i, y in enumerate(loaded.yarns):
        n = y.points_m.shape[0]
        points.append(y.points_m)
        lines.append(np.column_stack([np.arange(start, start + n - 1),
                                      np.arange(start + 1, start + n)]))
        yarn_id += [i] * (n - 1)
        family += [y.axis] * (n - 1)
        fields["height_m"].append(y.height_m)
        fields["axial_displacement_m"].append(y.axial_displacement_m)
        fields["contact_force_N"].append(y.contact_force_N)
        reaction = np.full(n, np.nan)
        reaction[y.crossing_nodes] = y.crossing_reaction_N
        fields["crossing_reaction_N"].append(reaction)
        fields["yarn"].append(np.full(n, float(i)))
        start += n
    point_data = {k: np.concatenate(v) for k, v in fields.items()}
    if rest is not None:
        point_data["displacement_from_rest_m"] = np.concatenate(
            [a.points_m - b.points_m for a, b in zip(loaded.yarns, rest.yarns)])
    mesh = meshio.Mesh(np.concatenate(points), [("line", np.concatenate(lines))],
                       point_data=point_data,
                       cell_data={"yarn": [np.array(yarn_id, np.int32)],
                                  "family": [np.array(family, np.int32)]})
    meshio.write(str(path), mesh, file_format="vtu")

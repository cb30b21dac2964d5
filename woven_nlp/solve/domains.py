"""Which domain a scene is solved on, and why (docs/model.md §7): the smallest exact model.

* ``unit-cell``: one reduced half-wave per yarn family and their crossing
  (:mod:`woven_nlp.model.energy`); exact for a uniform load on a periodic fabric,
  where all warps are alike and so are all wefts.
* ``periodic-patch``: all warp_count × weft_count yarns, periodic in x and y
  (:mod:`woven_nlp.model.patch`); needed as soon as the yarns carry different
  loads.
* ``finite-patch``: the paper's set of yarns of projected length L, ends on
  the mid-plane, load at the ends (:mod:`woven_nlp.model.patch`).

``kind = "auto"`` picks the unit cell when every load factor is 1 and the
periodic patch otherwise. A weave other than plain (docs/model.md §11) has no
reduced cell: under uniform load ``auto`` picks one repeat of its pattern as a
periodic patch (:mod:`woven_nlp.solve.patch.weave_patch`; the scene's yarn counts must be
multiples of the repeat), under per-yarn loads the periodic patch of every
yarn. Every builder leaves out what the scene does not
use: no compression unknowns when compression is off, no patch-point
segments when NR = 1, no weft-load term when α = 0.
"""

from __future__ import annotations

from woven_nlp.scene.schema import Scene, SceneError
from woven_nlp.scene.weaves import describe, is_plain, require_solved, smallest_repeat


def _non_uniform(scene: Scene) -> str:
    parts = []
    for name, factors in (("warp", scene.load.warp_factors), ("weft", scene.load.weft_factors)):
        if factors is not None:
            odd = [i for i, f in enumerate(factors) if f != 1.0]
            if odd:
                parts.append(f"{name} factors differ from 1 at {name}s {odd}")
    return "; ".join(parts)


def choose_domain(scene: Scene) -> tuple[str, str]:
    """(kind, reason): the domain ``scene`` is solved on and a one-line reason."""
    require_solved(scene)
    kind = scene.domain.kind
    uneven = _non_uniform(scene)
    pattern = scene.weave.pattern
    plain = is_plain(pattern)
    if kind == "auto":
        if uneven:
            return "periodic-patch", (f"auto: {uneven}, so the yarns are not all alike and only "
                                      "a patch of every yarn is exact")
        if not plain:
            rows, cols = smallest_repeat(pattern).shape
            return "periodic-patch", (
                f"auto: uniform load on the weave {describe(pattern)}, every repeat alike: one "
                f"repeat ({rows} warps × {cols} wefts), periodic in x and y, is exact")
        return "unit-cell", ("auto: uniform load on a periodic fabric, all warps alike and all "
                             "wefts alike: one half-wave of each and their crossing are exact")
    if kind == "unit-cell" and uneven:
        raise SceneError(f"domain.kind = 'unit-cell' needs a uniform load ({uneven}); "
                         "use 'periodic-patch' or 'auto'")
    if kind == "unit-cell" and not plain:
        raise SceneError(f"domain.kind = 'unit-cell' is the plain weave's reduced cell; "
                         f"weave.pattern = {describe(pattern)} needs 'auto' or 'periodic-patch'")
    return kind, f"domain.kind = {kind!r} set in the scene"


def nlp_size(problem) -> dict[str, int]:
    """Variables and constraints of a built problem's NLP, and the size of the system its
    Newton steps factorise: a patch's border unknowns (woven_nlp.solve.patch.patch_newton: the
    heights, compressions, multipliers and semi-axes) and the non-zeros of its whole
    Jacobian (those and every yarn's θ and u), else
    the non-zeros of the Lagrangian's Hessian (the triangle CasADi gives IPOPT)."""
    m = problem.model
    newton = problem.newton
    if problem.kind != "unit-cell" and newton is not None:  # a patch by its joint Newton
        return {"variables": int(m.x_mx.numel()), "constraints": int(m.lbg.size),
                "border_unknowns": newton.border_size, "border_nonzeros": newton.border_nonzeros}
    hess = problem.solver.warm.get_function("nlp_hess_l").sparsity_out(0)
    return {"variables": int(m.x.numel()), "constraints": int(m.g.numel()),
            "hessian_nonzeros": int(hess.nnz())}


def explain(problem) -> str:
    """The chosen domain, why, and the NLP size (``woven-nlp sweep --explain``)."""
    sc = problem.full_scene  # a weave's repeat stands for it
    size = nlp_size(problem)
    m = problem.model
    unknowns = {k: (s.stop - s.start if isinstance(s, slice) else len(s))
                for k, s in m.slices.items()}
    parts = ", ".join(f"{k} {n}" for k, n in unknowns.items())
    omitted = []
    if not sc.contact.compression:
        omitted.append("compression unknowns (rigid sections)")
    if sc.contact.points == 1:
        omitted.append("patch-point segments (punctual contact)")
    if sc.load.biaxial_ratio == 0.0:
        omitted.append("weft load term (alpha = 0)")
    lines = [
        f"domain: {problem.kind} ({sc.weave.warp_count} warps × {sc.weave.weft_count} wefts "
        "in the scene)",
        f"why: {problem.reason}",
        f"NLP: {size['variables']} variables, {size['constraints']} "
        f"constraint{'' if size['constraints'] == 1 else 's'}, " + (
            f"{size['hessian_nonzeros']} Hessian non-zeros (one triangle)"
            if "hessian_nonzeros" in size else
            f"joint Newton's border system {size['border_unknowns']} unknowns, "
            f"{size['border_nonzeros']} non-zeros in the Jacobian of the whole system"),
        f"unknowns: {parts}",
        f"left out: {', '.join(omitted) if omitted else 'nothing'}",
        f"build: {problem.build_seconds:.3f} s",
    ]
    return "\n".join(lines)

"""Which scenes share one built model: the topology of a scene, on every domain.

A built problem (:func:`woven_nlp.solve.factory.build_problem`) bakes in only part of
its scene; everything else is read at solve time, so one build serves every
scene that differs only there, pointed at each in turn by the problem's
``rebind`` (the contract of :mod:`woven_nlp.solve.problem_contract`).

* Every domain bakes in its domain (:func:`woven_nlp.solve.domains.choose_domain`'s
  kind, and whether a weave is solved on one repeat; ``domain.kind`` itself
  only chooses it) and the structure (contact points, compression on or off,
  segments per half-wave, the pattern).
* The unit cell also bakes in whether α = 0 leaves out the weft load term
  (:func:`woven_nlp.model.energy.build_unit_cell`). It reads at solve time the NLP
  parameters (:data:`woven_nlp.model.energy.PARAMETERS`: the yarn constants of
  :data:`woven_nlp.model.energy.YARN_KEYS` and the Hertz law's of
  :data:`woven_nlp.model.energy.HERTZ_KEYS`, the weft spacing, the NLP's length
  unit), the warp spacing, the yarn counts (which scale a cell to the scene)
  and the load path.
* A patch (periodic or finite, any weave) bakes in the weft spacing, its
  length unit. It reads at solve time every yarn constant
  (:data:`woven_nlp.model.patch.MATERIALS`, E_T and ν included: p's "materials"),
  the warp spacing, the load path and the per-yarn load factors (p's
  "load_factors"); its yarn counts are its size. One repeat of a weave
  (:func:`woven_nlp.scene.weaves.one_repeat`) has the repeat's size whatever the
  scene's counts, which only scale its results, so they are read at solve time
  too.

``topology_key(scene)`` is the scene with its run-time values blanked, plus the
domain: two scenes with equal keys are solved by one built problem.
:func:`difference` names the first key in which two topologies differ.
"""

from __future__ import annotations

from woven_nlp.scene import shear_scene
from woven_nlp.model.energy import HERTZ_KEYS, YARN_KEYS
from woven_nlp.scene.schema import Scene

#: Scene keys every domain reads at solve time, not when the problem is built.
RUN_TIME_KEYS = (
    "name",
    *(f"{table}.{k}" for table in ("warp", "weft") for k in YARN_KEYS),
    "weave.warp_spacing_m", "load.warp_max_N", "load.steps", "load.biaxial_ratio",
    "domain.kind",
)
_HERTZ = tuple(f"{table}.{k}" for table in ("warp", "weft") for k in HERTZ_KEYS)
#: The unit cell reads these at solve time too: its Hertz constants and weft spacing are
#: NLP parameters, its yarn counts scale a cell to the scene.
CELL_RUN_TIME_KEYS = RUN_TIME_KEYS + _HERTZ + (
    "weave.weft_spacing_m", "weave.warp_count", "weave.weft_count")
#: A patch reads these at solve time too (p's "materials" and "load_factors").
PATCH_RUN_TIME_KEYS = RUN_TIME_KEYS + _HERTZ + ("load.warp_factors", "load.weft_factors")
#: One repeat of a weave reads the scene's yarn counts at solve time as well.
REPEAT_RUN_TIME_KEYS = PATCH_RUN_TIME_KEYS + ("weave.warp_count", "weave.weft_count")


def _frozen(value):
    """Lists (of lists) as tuples (of tuples): hashable."""
    return tuple(_frozen(v) for v in value) if isinstance(value, (list, tuple)) else value


def flat_values(scene: Scene) -> dict:
    """Every scene key, dotted (``"warp.diameter_m"``), with hashable values."""
    data = scene.to_dict()
    flat = {"name": data.pop("name")}
    flat.update({f"{t}.{k}": v for t, values in data.items() for k, v in values.items()})
    # the shear keys are read by the shear path alone (woven_nlp.loading.shear_sweep), never built in
    return {k: _frozen(v) for k, v in flat.items() if k not in shear_scene.RUN_TIME_KEYS}


def domain_of(scene: Scene) -> str:
    """The domain a scene is solved on: ``unit-cell``, ``periodic-patch``, ``finite-patch``,
    or ``repeat`` (one repeat of a weave, periodic, for the whole scene)."""
    from woven_nlp.solve.domains import choose_domain
    from woven_nlp.scene.weaves import one_repeat

    kind, _ = choose_domain(scene)
    return "repeat" if one_repeat(scene) else kind


def run_time_keys(domain: str) -> tuple[str, ...]:
    """The scene keys a problem of ``domain`` (:func:`domain_of`) reads at solve time."""
    return {"unit-cell": CELL_RUN_TIME_KEYS, "repeat": REPEAT_RUN_TIME_KEYS}.get(
        domain, PATCH_RUN_TIME_KEYS)


def topology_key(scene: Scene) -> tuple:
    """A hashable key, equal for scenes one built problem serves (module docstring)."""
    flat = flat_values(scene)
    domain = domain_of(scene)
    blanked = run_time_keys(domain)
    key = {k: (None if k in blanked else v) for k, v in flat.items()}
    # α = 0 leaves the weft load term out of the unit cell's energy (energy.build_unit_cell);
    # a plain patch starts from that cell's rest state, so the flag is kept on every domain
    key["load.biaxial_ratio"] = flat["load.biaxial_ratio"] == 0.0
    key["domain"] = domain
    return tuple(sorted(key.items(), key=lambda kv: kv[0]))


def difference(built: tuple, wanted: tuple) -> str:
    """One line naming the first key in which topology ``wanted`` differs from ``built``
    (empty when they are equal)."""
    a, b = dict(built), dict(wanted)
    for k in sorted(set(a) | set(b)):
        if a.get(k) != b.get(k):
            if k == "load.biaxial_ratio":
                return ("load.biaxial_ratio: the problem was built with the weft load term "
                        f"{'left out (α = 0)' if a.get(k) else 'in (α ≠ 0)'}, the scene has "
                        f"{'α = 0' if b.get(k) else 'α ≠ 0'}")
            return f"{k}: the problem was built for {a.get(k)!r}, the scene has {b.get(k)!r}"
    return ""

"""Which scenes share one built model: the topology of a scene.

A built unit-cell problem (:func:`woven_nlp.loadpath.build_problem`) bakes in
only part of its scene: the structure (contact points, compression on or off,
segments per half-wave, the domain, whether α = 0 leaves out the weft load
term), the length unit of the scaled NLP (the weft spacing) and the Hertz
constants of the joint Newton (E_T and ν of both yarns,
:mod:`woven_nlp.increment`). Everything else is read at solve time: the NLP
parameters (:data:`woven_nlp.energy.PARAMETERS`: the yarn constants in
:data:`woven_nlp.energy.YARN_KEYS`), and what only the sweep and its rows read
(the load path, the warp spacing of the rest state, the yarn counts that scale
a cell to the scene, the name).

``topology_key(scene)`` is the scene with those run-time values blanked: two
scenes with equal keys are solved by the same built problem, pointed at each
in turn by :meth:`woven_nlp.loadpath.Problem.rebind`.
"""

from __future__ import annotations

from . import shear_scene
from .energy import YARN_KEYS
from .scene import Scene

#: Scene keys read at solve time, not when the problem is built (module docstring).
RUN_TIME_KEYS = (
    "name",
    *(f"{table}.{k}" for table in ("warp", "weft") for k in YARN_KEYS),
    "weave.warp_spacing_m", "weave.warp_count", "weave.weft_count",
    "load.warp_max_N", "load.steps", "load.biaxial_ratio",
)


def _frozen(value):
    """Lists (of lists) as tuples (of tuples): hashable."""
    return tuple(_frozen(v) for v in value) if isinstance(value, (list, tuple)) else value


def topology_key(scene: Scene) -> tuple:
    """A hashable key, equal for scenes one built problem serves (module docstring).

    A patch domain bakes in more (its yarns and their load factors), so for a patch
    the key is the whole scene but its name: no reuse across its variants."""
    data = scene.to_dict()
    flat = {"name": data.pop("name")}
    flat.update({f"{t}.{k}": v for t, values in data.items() for k, v in values.items()})
    # the shear keys are read by the shear path alone (woven_nlp.shear_sweep), never built in
    flat = {k: _frozen(v) for k, v in flat.items() if k not in shear_scene.RUN_TIME_KEYS}
    uniform = scene.load.uniform and scene.domain.kind in ("auto", "unit-cell")
    blanked = RUN_TIME_KEYS if uniform else ("name",)
    key = {k: (None if k in blanked else v) for k, v in flat.items()}
    # α = 0 leaves the weft load term out of the energy (energy.build_unit_cell)
    key["load.biaxial_ratio"] = (flat["load.biaxial_ratio"] == 0.0
                                 if uniform else flat["load.biaxial_ratio"])
    return tuple(sorted(key.items()))

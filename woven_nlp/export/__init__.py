"""From the yarns to a crash code: the biaxial response map and fabric material cards.

- :mod:`.response`: the strains as a function of the two yarn loads, with their exact Jacobian.
- :mod:`.biaxial`: the biaxial response map (loads for prescribed strains) and its CSV.
- :mod:`.shear`: the user's measured shear curve (``--shear-data``), never a made-up one.
- :mod:`.lsdyna`: ``*MAT_FABRIC_MAP`` and ``*MAT_FABRIC`` (FORM = 14) cards of the map.
- :mod:`.law158`: OpenRadioss's LAW158 crossing balance, evaluated as its routine does.
- :mod:`.law158_fit`: LAW158's parameters fitted to the map, the misfit per curve.
- :mod:`.openradioss`: the ``/MAT/LAW158`` and ``/FUNCT`` starter block.
- :mod:`.figure`: export.png, the map with the exported law drawn over it.
"""

from .biaxial import BiaxialMap, biaxial_map

__all__ = ["BiaxialMap", "biaxial_map"]

"""From the yarns to a crash code: the biaxial response map and fabric material cards.

- :mod:`.response`: the strains as a function of the two yarn loads, with their exact Jacobian.
- :mod:`.biaxial`: the biaxial response map (loads for prescribed strains) and its CSV.
"""

from .biaxial import BiaxialMap, biaxial_map

__all__ = ["BiaxialMap", "biaxial_map"]

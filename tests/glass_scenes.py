"""The small glass-case1 scenes the Newton-path tests share (12 segments, 5 steps)."""

from woven_nlp.scene import presets

GLASS = presets.get("glass-case1")


def glass(points, **values):
    """glass-case1 with NR = ``points``, 5 load steps, 12 segments, and ``values``."""
    return GLASS.with_values({"contact.points": points, "load.steps": 5,
                              "discretization.segments_per_half_wave": 12, **values})

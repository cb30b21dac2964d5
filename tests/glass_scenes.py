"""The small glass-case1 scenes the Newton-path tests share (12 segments, 5 steps)."""

from woven_nlp.scene import presets

GLASS = presets.get("glass-case1")


def glass(points, **values):
    """glass-case1 with NR = ``points``, 5 load steps, 12 segments, and ``values``."""
    return GLASS.with_values({"contact.points": points, "load.steps": 5,
                              "discretization.segments_per_half_wave": 12, **values})


def study_head(steps="4") -> str:
    """The [study] and [set] tables of the small glass-case1 study files the study tests
    share (a grid, one variant a chunk, NR = 1, 12 segments, ``steps`` load steps)."""
    return f"""
[study]
scene = "glass-case1"
method = "grid"
chunk = 1

[set]
"contact.points" = 1
"load.steps" = {steps}
"discretization.segments_per_half_wave" = 12
"""

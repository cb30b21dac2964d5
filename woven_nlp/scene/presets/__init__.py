"""The paper's fabrics as scene files (Chaouachi, Rahali & Ganghoffer 2014, Tables 1-2).

Each ``<name>.toml`` beside this module cites its table in its header.
"""

from __future__ import annotations

from importlib import resources

from woven_nlp.scene.schema import Scene, SceneError, loads_scene


def names() -> list[str]:
    """The shipped preset names, sorted."""
    return sorted(
        p.name[: -len(".toml")]
        for p in resources.files(__name__).iterdir()
        if p.name.endswith(".toml")
    )


def get(name: str) -> Scene:
    """The preset scene ``name`` (see :func:`names`)."""
    if name not in names():
        raise SceneError(f"unknown preset {name!r}; known presets: {', '.join(names())}")
    text = resources.files(__name__).joinpath(f"{name}.toml").read_text()
    return loads_scene(text, source=f"preset {name}")


def description(name: str) -> str:
    """The first comment line of the preset file (its citation)."""
    text = resources.files(__name__).joinpath(f"{name}.toml").read_text()
    for line in text.splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""

"""What every verb of the command line shares: exit statuses, the scene options and how
they resolve to a scene, and writing a figure (:mod:`woven_nlp.cli.main` and
:mod:`woven_nlp.cli.cli_fit_study` import it; it imports neither)."""

from __future__ import annotations

import argparse
import tomllib

from woven_nlp.scene import presets
from woven_nlp.scene.schema import Scene, load_scene

EXIT_OK, EXIT_BUG, EXIT_BAD_INPUT, EXIT_STOPPED = 0, 1, 2, 3
#: 128 + the signal number, the shells' convention
EXIT_SIGNAL = {"SIGINT": 130, "SIGTERM": 143}


class InputError(Exception):
    """Bad input from the command line (reported as one line, exit 2)."""


def _parse_value(text: str):
    """A --set value read as a TOML value (bare words become strings)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def add_scene_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", nargs="?", help="scene file (TOML)")
    p.add_argument("--preset", help="a built-in scene (see `woven-nlp presets`)")
    p.add_argument("--contact-points", type=int, metavar="N", help="contact.points (NR; 1 = punctual)")
    p.add_argument("--load-max", type=float, metavar="P", help="load.warp_max_N")
    p.add_argument("--steps", type=int, metavar="K", help="load.steps")
    p.add_argument("--alpha", type=float, metavar="A", help="load.biaxial_ratio")
    p.add_argument("--segments", type=int, metavar="S", help="discretization.segments_per_half_wave")
    p.add_argument("--domain", metavar="KIND", help="domain.kind")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scene key by its dotted name (value read as TOML)")


def resolve_scene(args) -> Scene:
    if args.scene and args.preset:
        raise InputError("give a scene file or --preset, not both")
    if args.preset:
        scene = presets.get(args.preset)
    elif args.scene:
        scene = load_scene(args.scene)
    else:
        raise InputError("no scene: give a scene file or --preset NAME")
    overrides = {}
    for key, attr in (("contact.points", "contact_points"), ("load.warp_max_N", "load_max"),
                      ("load.steps", "steps"), ("load.biaxial_ratio", "alpha"),
                      ("discretization.segments_per_half_wave", "segments"),
                      ("domain.kind", "domain")):
        value = getattr(args, attr)
        if value is not None:
            overrides[key] = value
    for item in args.set:
        if "=" not in item:
            raise InputError(f"--set expects KEY=VALUE (got {item!r})")
        key, value = item.split("=", 1)
        overrides[key.strip()] = _parse_value(value.strip())
    return scene.with_values(overrides) if overrides else scene


def save_figure(fig, path) -> None:
    """Write a figure as PNG and close it (a run's figures are not kept open)."""
    import matplotlib.pyplot as plt

    try:
        fig.savefig(path, format="png", dpi=110)
    finally:
        plt.close(fig)

"""The error every module raises for a bad scene (re-exported by :mod:`woven_nlp.scene`),
and the one reader of the text files a user gives (scenes, studies, measured curves)."""

from pathlib import Path


class SceneError(ValueError):
    """A scene that cannot be made: the message names the offending key."""


def read_text(path: str | Path, what: str, error: type[Exception], form: str = "") -> str:
    """The UTF-8 text of ``path``, else ``error`` with one line naming the file and why
    (``what``: "scene file", "study file", ...; ``form``: "TOML", "CSV"; a file that
    is not UTF-8 is named so)."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:  # it has no strerror
        raise error(f"{what} {str(path)!r} is not a {form + ' ' if form else ''}text file "
                    f"(not UTF-8 at byte {exc.start})") from None

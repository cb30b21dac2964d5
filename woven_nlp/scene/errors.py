"""The error every module raises for a bad scene (re-exported by :mod:`woven_nlp.scene.schema`),
and the one reader of the text files a user gives (scenes, studies, measured curves)."""

from pathlib import Path


class SceneError(ValueError):
    """A scene that cannot be made: the message names the offending key."""


#: The largest input file read (scene, study file, table of variants, measured curve):
#: far above any real one, and a bound on the memory a wrong path (/dev/zero) can take.
MAX_INPUT_BYTES = 64 * 2**20


def read_text(path: str | Path, what: str, error: type[Exception], form: str = "") -> str:
    """The UTF-8 text of ``path`` (a leading byte-order mark, as Excel's "CSV UTF-8" writes,
    dropped), else ``error`` with one line naming the file and why (``what``: "scene
    file", "study file", ...; ``form``: "TOML", "CSV"; a file that is not UTF-8 or is
    over MAX_INPUT_BYTES is named so)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_INPUT_BYTES + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from None
    if len(data) > MAX_INPUT_BYTES:
        raise error(f"{what} {str(path)!r} is over {MAX_INPUT_BYTES // 2**20} MiB: not a "
                    f"{form + ' ' if form else ''}file woven-nlp reads")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:  # it has no strerror
        raise error(f"{what} {str(path)!r} is not a {form + ' ' if form else ''}text file "
                    f"(not UTF-8 at byte {exc.start})") from None

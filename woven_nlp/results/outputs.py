"""A run's output files as one set: all of them, or the earlier run's, never a mix.

An output folder holds the files of one run (``scene.toml`` with ``sweep.csv``,
``sweep.png``, ``geometry.png``, ``geometry.vtu`` and a shear sweep's ``shear.png``, or with ``sensitivity.csv``
and ``sensitivity.png``; or a fit's ``fitted-scene.toml``, ``fit.csv``,
``correlation.csv``, ``singular_values.csv`` and ``fit.png``)::

    with OutputSet(folder, ("scene.toml", "sweep.csv", "sweep.png")) as files:
        scene.write(files["scene.toml"])     # a temporary name in the same folder
        result.to_csv(files["sweep.csv"])
    # here every file is in place, or (the block raised) none has changed

Each file is written under a temporary name in the folder itself (same
filesystem, so that ``os.replace`` is atomic), flushed to disk, and only when
every one is complete are they renamed into place together. A later run
replaces the whole set: files that belong to a set of this module
(:data:`SET_FILES`) but not to the new one are removed, so that a sweep's
figure never stays beside a sensitivity run's scene. Other files in the
folder are left alone. If the block raises (an error, a full disk, SIGINT
or SIGTERM while writing), the temporary files are removed and the earlier
set is untouched.

The renames and removals run with SIGINT and SIGTERM blocked (delivered just
after), so that a signal cannot split the set; only a hard kill (SIGKILL,
power loss) within those few renames can. Temporary files left by a run that
was killed outright are removed by the next run's commit.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import signal
from pathlib import Path

#: The files of every output set this module writes (the CLI's sweep, sensitivity and fit).
SET_FILES = ("scene.toml", "sweep.csv", "sweep.png", "geometry.png", "geometry.vtu", "shear.png",
             "shear-pretensions.csv",
             "sensitivity.csv", "sensitivity.png",
             "fitted-scene.toml", "fit.csv", "correlation.csv", "singular_values.csv", "fit.png")
_TMP_MARK = ".tmp-"


class OutputError(OSError):
    """The output folder cannot be written (the message names the folder and why)."""


#: SIGINT / SIGTERM that arrived inside signals_held (the innermost depth and the signal)
_HELD = {"depth": 0, "pending": None}
_HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def signals_held():
    """SIGINT and SIGTERM wait until the block is through, then act as they would have:
    masked for this thread, and, since another thread of the process (a BLAS or pool
    thread) may take the signal and Python runs its handler in the main thread all the
    same, deferred by the handlers that ask :func:`deferred` (the command line's)."""
    masking = hasattr(signal, "pthread_sigmask")
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD_SIGNALS) if masking else None
    _HELD["depth"] += 1
    try:
        yield
    finally:
        _HELD["depth"] -= 1
        if masking:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        pending, _HELD["pending"] = _HELD["pending"], None
        if pending is not None and _HELD["depth"] == 0:
            signal.raise_signal(pending)


def deferred(signum: int) -> bool:
    """For a signal handler: True, and the signal kept until the block is through, while a
    :func:`signals_held` block runs."""
    if _HELD["depth"] and signum in _HELD_SIGNALS:
        _HELD["pending"] = signum
        return True
    return False


def check_folder(folder: str | Path) -> Path:
    """Refuse, before any work, an output folder that cannot be written: an existing file,
    a path under a file, or a place without write permission (probed by creating and
    removing a temporary file in the folder or its nearest existing parent)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"--out {str(folder)!r} is an existing file, not a folder")
    probe_in = folder
    while not probe_in.exists():
        if probe_in.parent == probe_in:
            break
        probe_in = probe_in.parent
    if not probe_in.is_dir():
        raise OutputError(f"--out {str(folder)!r}: {str(probe_in)!r} is a file, not a folder")
    probe = probe_in / f".woven-probe{_TMP_MARK}{secrets.token_hex(4)}"
    # SIGINT / SIGTERM held while the probe exists, so that a signal never leaves it behind
    try:
        with signals_held():
            try:
                os.close(os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
            finally:
                probe.unlink(missing_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {str(folder)!r} cannot be written: "
                          f"{exc.strerror} ({str(probe_in)!r})") from None
    return folder


class OutputSet:
    """Temporary paths for the files of one set; committed together on a clean exit."""

    def __init__(self, folder: str | Path, names):
        self.folder = Path(folder)
        self.names = tuple(names)
        unknown = [n for n in self.names if n not in SET_FILES]
        if unknown:
            raise ValueError(f"not files of an output set: {unknown}")
        token = secrets.token_hex(4)
        #: True once every file is in place (set before a blocked signal is delivered)
        self.committed = False
        self._temp = {}
        for n in self.names:
            p = Path(n)
            # keep the suffix: matplotlib chooses the format from it
            self._temp[n] = self.folder / f".{p.stem}{_TMP_MARK}{token}{p.suffix}"

    def __getitem__(self, name: str) -> Path:
        return self._temp[name]

    def __enter__(self) -> "OutputSet":
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"--out {str(self.folder)!r} cannot be made: {exc.strerror}") from None
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        if kind is not None:
            self._discard()
            return False
        try:
            for n in self.names:
                if not self._temp[n].exists():
                    raise OutputError(f"{n} was not written")
                _sync(self._temp[n])
        except BaseException:
            self._discard()
            raise
        self._commit()
        return False

    def _discard(self) -> None:
        for p in self._temp.values():
            try:
                p.unlink(missing_ok=True)
            except OSError:
                pass

    def _commit(self) -> None:
        with signals_held():
            for n in SET_FILES:
                if n not in self.names:
                    (self.folder / n).unlink(missing_ok=True)
            for n in self.names:
                os.replace(self._temp[n], self.folder / n)
            self.committed = True
            _sync_folder(self.folder)
            for n in SET_FILES:  # temporary files of a run that was killed outright
                p = Path(n)
                for stale in self.folder.glob(f".{p.stem}{_TMP_MARK}*{p.suffix}"):
                    if stale not in self._temp.values():
                        stale.unlink(missing_ok=True)


def _sync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # a platform without directory handles
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)

"""The folder of compiled libraries (woven_nlp.numerics.compiled_code): where, how large, and
how several processes share it.

* Where: ``$WOVEN_NLP_CACHE``, else ``$XDG_CACHE_HOME/woven_nlp``, else
  ``~/.cache/woven_nlp``.
* How large: at most ``$WOVEN_NLP_CACHE_MAX_MB`` megabytes (10⁶ bytes) of libraries,
  :data:`CACHE_MAX_MB` by default. After each library is written the least recently
  used ones are removed until the total is under the limit (:func:`evict`): a
  library's modification time is its last use (:func:`touch` on every load), and the
  library just written is always kept, however small the limit.
* Several processes: a library is written under a temporary name in the folder and
  renamed into place (:func:`store`), an atomic step, so that no reader ever sees a
  partial file; the eviction runs under an exclusive lock on ``.lock`` in the folder
  (two evictions would count the same files), which readers never take. A reader whose
  library is removed between finding and loading it compiles it again
  (woven_nlp.numerics.compiled_code). A partial file older than :data:`STALE_PARTIAL_S` (a
  compile killed before its rename) is removed by the next eviction.
"""

from __future__ import annotations

import contextlib
import math
import os
import struct
import tempfile
import time
from pathlib import Path

try:  # POSIX; elsewhere the eviction runs unlocked (removing a removed file is no error)
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None

#: Size limit of the cache folder's libraries in megabytes (10⁶ bytes), unless
#: ``$WOVEN_NLP_CACHE_MAX_MB`` says otherwise.
CACHE_MAX_MB = 200.0
#: Environment variable of the size limit.
LIMIT_VARIABLE = "WOVEN_NLP_CACHE_MAX_MB"
#: Suffix of a library in the cache, and of a file being written.
LIBRARY, PARTIAL = ".so", ".tmp"
#: Seconds after which a partial file is a compile's remains, not a compile under way
#: (longer than woven_nlp.numerics.compiled_code.COMPILE_TIMEOUT_S).
STALE_PARTIAL_S = 3600.0


def cache_dir() -> Path:
    """The folder of the compiled libraries."""
    if os.environ.get("WOVEN_NLP_CACHE"):
        return Path(os.environ["WOVEN_NLP_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "woven_nlp"


def limit_bytes() -> int:
    """The size limit in bytes: ``$WOVEN_NLP_CACHE_MAX_MB`` × 10⁶, else
    :data:`CACHE_MAX_MB` × 10⁶. A value that is not a number ≥ 0 is a ValueError
    naming the variable."""
    raw = os.environ.get(LIMIT_VARIABLE, "").strip()
    if not raw:
        return int(CACHE_MAX_MB * 1e6)
    try:
        mb = float(raw)
    except ValueError:
        mb = math.nan
    if not math.isfinite(mb) or mb < 0:
        raise ValueError(f"{LIMIT_VARIABLE} = {raw!r}: the cache's size limit in megabytes, "
                         "a number ≥ 0")
    return int(mb * 1e6)


def whole(library: Path) -> bool:
    """Whether ``library`` holds every byte its ELF header says it has: its program
    headers' segments and its section header table inside the file (a truncated library
    would pass ``dlopen`` and fault when a page beyond its end is touched). A file that
    is not ELF (another platform's format, or garbage ``dlopen`` refuses) passes."""
    try:
        with open(library, "rb") as fh:
            data = fh.read()
    except OSError:
        return False
    if data[:4] != b"\x7fELF" or len(data) < 64:
        return data[:4] != b"\x7fELF"
    wide, order = data[4] == 2, "<" if data[5] == 1 else ">"
    if wide:
        phoff, shoff = struct.unpack_from(order + "QQ", data, 32)
        phentsize, phnum, shentsize, shnum = struct.unpack_from(order + "HHHH", data, 54)
        segment = order + "IIQQQQ"  # type, flags, offset, vaddr, paddr, filesz
    else:
        phoff, shoff = struct.unpack_from(order + "II", data, 28)
        phentsize, phnum, shentsize, shnum = struct.unpack_from(order + "HHHH", data, 42)
        segment = order + "IIIII"  # type, offset, vaddr, paddr, filesz
    size = len(data)
    if phoff + phnum * phentsize > size or shoff + shnum * shentsize > size:
        return False
    for k in range(phnum):
        fields = struct.unpack_from(segment, data, phoff + k * phentsize)
        offset, filesz = (fields[2], fields[5]) if wide else (fields[1], fields[4])
        if offset + filesz > size:
            return False
    return True


def touch(library: Path) -> None:
    """Mark ``library`` as used now (its modification time: the eviction's order)."""
    with contextlib.suppress(OSError):  # removed meanwhile: the next store writes it
        os.utime(library)


def store(write, library: Path) -> None:
    """Write ``library`` atomically: ``write(path)`` writes a partial file in the same
    folder, which is then renamed to ``library`` (removed if ``write`` raises)."""
    library.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{library.name}.", suffix=PARTIAL,
                                    dir=library.parent)
    os.close(handle)
    partial = Path(name)
    try:
        write(partial)
        os.replace(partial, library)
    finally:
        partial.unlink(missing_ok=True)


@contextlib.contextmanager
def _locked(folder: Path):
    """An exclusive lock on ``folder/.lock`` for the block (blocking)."""
    with open(folder / ".lock", "a+b") as lock:
        if fcntl is not None:
            fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            if fcntl is not None:
                fcntl.flock(lock, fcntl.LOCK_UN)


def _entries(folder: Path, now: float):
    """(mtime, size, path) of every library in ``folder``; stale partial files removed."""
    found = []
    for path in folder.iterdir():
        try:
            st = path.stat()
        except FileNotFoundError:  # removed meanwhile
            continue
        if path.name.endswith(PARTIAL) and now - st.st_mtime > STALE_PARTIAL_S:
            path.unlink(missing_ok=True)
        elif path.suffix == LIBRARY:
            found.append((st.st_mtime_ns, st.st_size, path))
    return found


def evict(keep: Path, limit: int | None = None) -> list[Path]:
    """Remove the least recently used libraries of ``keep``'s folder, oldest first, until
    their total size is at most ``limit`` bytes (default :func:`limit_bytes`), never
    ``keep`` itself; under the folder's lock. Returns the removed paths."""
    limit = limit_bytes() if limit is None else limit
    folder = keep.parent
    removed = []
    with _locked(folder):
        entries = sorted(_entries(folder, time.time()))
        total = sum(size for _, size, _ in entries)
        for _, size, path in entries:
            if total <= limit:
                break
            if path == keep:
                continue
            path.unlink(missing_ok=True)
            removed.append(path)
            total -= size
    return removed


def size_bytes(folder: Path | None = None) -> int:
    """Total size of the libraries in ``folder`` (default :func:`cache_dir`)."""
    folder = cache_dir() if folder is None else folder
    if not folder.exists():
        return 0
    return sum(size for _, size, _ in _entries(folder, time.time()))

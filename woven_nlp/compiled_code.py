"""CasADi Functions as C code built by the system's C compiler, kept in a disk cache.

CasADi evaluates a Function in its virtual machine, at some 3 ns an operation;
the same operations as C code compiled with ``-O2`` run two to four times faster.
:func:`compiled` generates the C code of a Function (``casadi.CodeGenerator``),
names the library by the SHA-256 of that code, the compiler, its flags and the
CasADi version, compiles it once into the cache folder (``$WOVEN_NLP_CACHE``, else
``$XDG_CACHE_HOME/woven_nlp``, else ``~/.cache/woven_nlp``; written under a
temporary name and renamed, so a concurrent or interrupted compile never leaves a
partial library) and loads it (``casadi.external``). The C code performs the same
floating-point operations in the same order (no ``-ffast-math``), so it gives the
virtual machine's results.

The compiler is ``$CC``, else ``cc`` or ``gcc`` on the PATH; without one, or if it
fails, :func:`compiled` returns None and the caller keeps the virtual machine.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

#: Flags of the compile (position independent shared library, optimised without
#: reordering floating-point operations or fusing a multiply and an add on any target).
FLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")
#: Seconds a compile may take before it is abandoned.
COMPILE_TIMEOUT_S = 600


def cache_dir() -> Path:
    """The folder of the compiled libraries."""
    if os.environ.get("WOVEN_NLP_CACHE"):
        return Path(os.environ["WOVEN_NLP_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "woven_nlp"


def compiler() -> str | None:
    """The C compiler: ``$CC``, else ``cc`` or ``gcc`` on the PATH, else None."""
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def compiled(function: ca.Function) -> ca.Function | None:
    """``function`` as compiled C code (from the cache, or compiled now), or None where
    no compiler is found or the compile fails (logged)."""
    cc = compiler()
    if cc is None:
        log.info("no C compiler found: %s runs in CasADi's virtual machine", function.name())
        return None
    name = function.name()
    with tempfile.TemporaryDirectory(prefix="woven_nlp_") as tmp:
        cg = ca.CodeGenerator(f"{name}.c")
        cg.add(function)
        cg.generate(tmp + os.sep)
        source = Path(tmp, f"{name}.c")
        key = hashlib.sha256(b"\0".join([source.read_bytes(), cc.encode(), " ".join(FLAGS).encode(),
                                         ca.__version__.encode()])).hexdigest()[:32]
        library = cache_dir() / f"{name}-{key}.so"
        if not library.exists():
            partial = library.with_name(f".{library.name}.{os.getpid()}.tmp")
            try:
                library.parent.mkdir(parents=True, exist_ok=True)
                subprocess.run([cc, *FLAGS, str(source), "-o", str(partial), "-lm"], check=True,
                               capture_output=True, timeout=COMPILE_TIMEOUT_S)
                os.replace(partial, library)
            except (OSError, subprocess.SubprocessError) as exc:
                partial.unlink(missing_ok=True)
                detail = getattr(exc, "stderr", b"") or b""
                log.warning("compiling %s failed (%s%s): it runs in CasADi's virtual machine",
                            name, exc, f": {detail.decode(errors='replace')[:200]}" if detail else "")
                return None
            log.info("compiled %s into %s", name, library)
    return ca.external(name, str(library))

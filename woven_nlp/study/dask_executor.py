"""A study on a Dask cluster: the scheduler's handshake checked, its workers awaited, and
a study whose workers are all lost stopped with what it finished kept.

* Handshake (``tcp://`` addresses): a Dask scheduler writes its handshake as
  soon as a connection opens, a frame of 8 bytes giving the message's length
  (tens of bytes). Before distributed.Client is made, the address must answer
  so within HANDSHAKE_S: a silent socket, or an HTTP server (which waits for a
  request, and whose answer Client would read as a length of exabytes), is
  refused in one line instead of a hang or a MemoryError.
* Workers: the study waits WORKER_WAIT_S for a first worker, then refuses
  ("no worker"), and stops (a BrokenExecutor: exit 3, every finished variant
  kept) when the scheduler has had no worker for WORKER_WAIT_S while variants
  are outstanding.
"""

from __future__ import annotations

import socket
import struct
import time
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, wait
from typing import Callable, Iterator
from urllib.parse import urlsplit

from .study_file import StudyError

#: Seconds to connect and to read the scheduler's first bytes.
HANDSHAKE_S = 10.0
#: Seconds a study waits for a worker (at the start, or after every worker was lost).
WORKER_WAIT_S = 60.0
#: Seconds between two looks at the cluster while no chunk finishes.
POLL_S = 1.0
#: A handshake message longer than this is not a Dask scheduler's.
MAX_HANDSHAKE_BYTES = 2**20


def check_handshake(address: str, timeout_s: float | None = None) -> None:
    """A StudyError unless ``address`` (tcp://host:port) opens with a Dask handshake
    frame within ``timeout_s`` (default HANDSHAKE_S); other schemes are left to Client."""
    timeout_s = HANDSHAKE_S if timeout_s is None else timeout_s
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme != "tcp":
        return
    where = f"--scheduler {address}"
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or port is None:
        raise StudyError(f"{where}: not an address like tcp://host:8786")
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            sock.settimeout(timeout_s)
            head = b""
            while len(head) < 8:
                data = sock.recv(8 - len(head))
                if not data:
                    raise StudyError(f"{where}: the connection was closed without a Dask "
                                     "handshake (not a Dask scheduler)")
                head += data
    except TimeoutError:
        raise StudyError(f"{where}: no Dask handshake within {timeout_s:g} s (a silent "
                         "socket or another service, e.g. an HTTP server, not a Dask "
                         "scheduler)") from None
    except OSError as exc:
        raise StudyError(f"{where}: cannot connect ({exc.strerror or exc})") from None
    (length,) = struct.unpack("<Q", head)
    if not 0 < length <= MAX_HANDSHAKE_BYTES:
        raise StudyError(f"{where}: its first message is not a Dask handshake (a length of "
                         f"{length} bytes): not a Dask scheduler")


def connect(address: str):
    """(executor, closer) of the Dask scheduler at ``address``, with a worker."""
    try:
        from distributed import Client
    except ImportError:
        raise StudyError("--scheduler needs Dask: pip install 'woven_nlp[dask]'") from None
    check_handshake(address)
    try:
        client = Client(address, timeout=HANDSHAKE_S)
    except (OSError, TimeoutError, ValueError, MemoryError) as exc:
        raise StudyError(f"--scheduler {address}: cannot connect ({exc})") from None
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except Exception:  # distributed's WorkerStartTimeoutError, a TimeoutError
        client.close()
        raise StudyError(f"--scheduler {address}: the scheduler has no worker after "
                         f"{WORKER_WAIT_S:g} s: start one with 'dask worker {address}'") from None
    return client.get_executor(), client.close


def workers_of(executor) -> Callable[[], int] | None:
    """A function counting the workers of a Dask executor's cluster, else None."""
    client = getattr(executor, "_client", None)
    if client is None:
        return None
    return lambda: len(client.nthreads())


def completed(futures: list, workers: Callable[[], int] | None,
              wait_s: float | None = None) -> Iterator:
    """The futures as they complete (concurrent.futures.as_completed), and, with
    ``workers``, a BrokenExecutor once ``workers()`` has been 0 for ``wait_s`` (default
    WORKER_WAIT_S) while some are outstanding."""
    wait_s = WORKER_WAIT_S if wait_s is None else wait_s
    pending, alone_since = set(futures), None
    while pending:
        done, pending = wait(pending, timeout=POLL_S if workers else None,
                             return_when=FIRST_COMPLETED)
        yield from done
        if done or workers is None:
            alone_since = None
            continue
        if workers() > 0:
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since >= wait_s:
            raise BrokenExecutor(f"every Dask worker was lost: none for {wait_s:g} s "
                                 f"with {len(pending)} chunks outstanding")

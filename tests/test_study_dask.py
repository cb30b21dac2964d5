"""--scheduler: what is not a Dask scheduler is refused in one line (exit 2, nothing
written) instead of a hang or a MemoryError; a scheduler with no worker is refused after
a wait; a study whose workers are all lost stops (exit 3) with its finished variants kept.

Every server here listens on the loopback address and is closed by the test.
"""

import socket
import socketserver
import threading
import time
from concurrent.futures import BrokenExecutor, Future

import pytest

from woven_nlp.cli import main as cli
from woven_nlp.study import dask_executor, loads_study, run_study
from woven_nlp.study.folder import JOURNAL
from woven_nlp.study.table import read_rows
from glass_scenes import study_head


distributed = pytest.importorskip("distributed")
#: a dashboard on the loopback address (dashboard_address=None binds every interface)
LOOPBACK = "127.0.0.1:0"

STUDY = study_head() + """
[vary]
"warp.bending_stiffness_Nm2" = { values = [2.5e-7, 2.8e-7, 3.1e-7, 3.4e-7] }

[outputs]
columns = ["du_warp_m"]
curves = false
"""


class _Quiet(socketserver.BaseRequestHandler):
    def handle(self):  # a silent socket: it accepts, then neither reads nor writes
        self.server.closing.wait(30)


class _Talker(socketserver.BaseRequestHandler):
    def handle(self):  # a service that greets first, but not as Dask does
        self.request.sendall(b"HTTP/1.0 400 Bad Request\r\n\r\n")


@pytest.fixture
def server(request):
    srv = socketserver.ThreadingTCPServer(("127.0.0.1", 0), request.param)
    srv.daemon_threads, srv.closing = True, threading.Event()
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{srv.server_address[1]}"
    srv.closing.set()
    srv.shutdown()
    srv.server_close()


def _one_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


@pytest.mark.parametrize("server, needle", [(_Quiet, "no Dask handshake within 0.5 s"),
                                            (_Talker, "not a Dask handshake")],
                         indirect=["server"], ids=["silent", "http-like"])
def test_something_else_than_a_scheduler_is_refused_in_one_line(tmp_path, capsys, monkeypatch,
                                                                server, needle):
    monkeypatch.setattr(dask_executor, "HANDSHAKE_S", 0.5)
    (tmp_path / "study.toml").write_text(STUDY)
    t0 = time.monotonic()
    rc = cli.main(["study", str(tmp_path / "study.toml"), "--scheduler", server,
                   "--out", str(tmp_path / "o")])
    assert rc == 2
    line = _one_line(capsys)
    assert f"--scheduler {server}" in line and needle in line
    assert time.monotonic() - t0 < 5
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def scheduler_alone():
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://",
                                  host="127.0.0.1", dashboard_address=LOOPBACK) as cluster:
        yield cluster.scheduler_address


def test_a_scheduler_without_workers_is_refused_after_the_wait(tmp_path, capsys, monkeypatch,
                                                               scheduler_alone):
    dask_executor.check_handshake(scheduler_alone)  # a real scheduler passes the handshake
    monkeypatch.setattr(dask_executor, "WORKER_WAIT_S", 0.5)
    (tmp_path / "study.toml").write_text(STUDY)
    rc = cli.main(["study", str(tmp_path / "study.toml"), "--scheduler", scheduler_alone,
                   "--out", str(tmp_path / "o")])
    assert rc == 2
    assert "the scheduler has no worker after 0.5 s" in _one_line(capsys)
    assert not (tmp_path / "o").exists()


def test_waiting_stops_when_no_worker_is_left(monkeypatch):
    monkeypatch.setattr(dask_executor, "POLL_S", 0.02)
    never, done = Future(), Future()
    done.set_result("chunk")
    seen = dask_executor.completed([done, never], lambda: 0, wait_s=0.2)
    assert next(seen) is done
    t0 = time.monotonic()
    with pytest.raises(BrokenExecutor, match="every Dask worker was lost"):
        next(seen)
    assert 0.2 <= time.monotonic() - t0 < 2
    # a worker still there: the wait goes on (stopped here by the future completing)
    later = Future()
    threading.Timer(0.3, later.set_result, ["late"]).start()
    assert list(dask_executor.completed([later], lambda: 1, wait_s=0.05)) == [later]


def test_a_study_whose_workers_are_all_lost_stops_keeping_the_finished(tmp_path, monkeypatch):
    monkeypatch.setattr(dask_executor, "WORKER_WAIT_S", 0.5)
    monkeypatch.setattr(dask_executor, "POLL_S", 0.05)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=LOOPBACK) as cluster, \
            distributed.Client(cluster) as client:
        def lose_the_workers(progress):  # as a machine lost: the scheduler drops it
            if progress.computed == 1:
                for address in list(cluster.scheduler.workers):
                    cluster.sync(cluster.scheduler.remove_worker, address,
                                 stimulus_id="test", close=True)

        slow = STUDY.replace('"load.steps" = 4', '"load.steps" = 2000')  # 0.15 s a variant
        with pytest.raises(BrokenExecutor, match="every Dask worker was lost"):
            run_study(loads_study(slow), tmp_path / "o", executor=client,
                      progress=lose_the_workers)
    header, rows = read_rows(tmp_path / "o" / JOURNAL)
    assert 1 <= len(rows) < 4 and all(r[header.index("status")] == "ok" for r in rows)


def test_a_closed_port_is_refused(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    with pytest.raises(dask_executor.StudyError, match="cannot connect"):
        dask_executor.check_handshake(f"tcp://127.0.0.1:{port}", 0.5)

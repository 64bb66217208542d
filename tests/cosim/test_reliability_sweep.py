"""Sweeps: a --scheduler address that answers something other than Dask (an HTTP server) is bad
input, tasks carry only what runs need (not the submitting shell's environment), and a task result
that is not plain run data is recorded as an error, not trusted."""
from __future__ import annotations

import http.server
import socketserver
import subprocess
import threading

import pytest

from cosim.paths import ROOT
from cosim.sweeps import backends
from cosim.cli import main
from tests.support import TWO_MASS


@pytest.fixture
def http_server():
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *a):
            pass

        def handle(self):                      # answer whatever arrives with an HTTP reply
            try:
                self.request.recv(65536)
                self.request.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello" * 50)
            except OSError:
                pass

    srv = socketserver.ThreadingTCPServer(("127.0.0.1", 0), Quiet)
    srv.daemon_threads = True
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    yield srv.server_address[1]
    srv.shutdown()
    srv.server_close()


def test_http_server_as_scheduler_is_bad_input(tmp_path, http_server, capsys):
    rc = main(["sweep", TWO_MASS, "--grid", "experiment.stop_time=0.01,0.02",
               "--scheduler", f"tcp://127.0.0.1:{http_server}", "--out", str(tmp_path / "sw")])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith("error: --scheduler") and "Traceback" not in err and err.count("\n") == 1


def test_tasks_carry_only_what_runs_need(monkeypatch):
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", "do-not-ship")
    monkeypatch.setenv("COSIM_CASADI_CACHE", "/tmp/some-cache")
    env = backends.task_env()
    assert "AWS_SECRET_ACCESS_KEY" not in env and env["COSIM_CASADI_CACHE"] == "/tmp/some-cache"
    assert env["PYTHONPATH"].split(":")[0] == str(ROOT)
    assert set(env) <= {"PYTHONPATH", "XDG_CACHE_HOME", "OMP_NUM_THREADS"} | {
        k for k in env if k.startswith("COSIM_")}


def test_run_task_returns_plain_data_and_results_are_checked(tmp_path):
    import sys

    r = backends.run_task([sys.executable, "-c", "import sys; sys.exit(3)"], str(tmp_path), {}, 30)
    assert r == {"returncode": 3, "stderr": "", "args": r["args"], "timeout": None}
    assert backends.checked_task_result(r) is r
    t = backends.run_task([sys.executable, "-c", "import time; time.sleep(5)"], str(tmp_path), {}, 0.2)
    assert t["timeout"] == 0.2 and t["returncode"] is None
    for bad in (subprocess.CompletedProcess(["x"], 0), {"returncode": "0", "stderr": "", "args": [],
                                                        "timeout": None}, None, [1]):
        with pytest.raises(ValueError):
            backends.checked_task_result(bad)

"""A local pool of long-lived sweep workers: start-up is paid once per worker, not once per run.

* **Worker**: ``python -m cosim.sweeps.pool``, a child process that imports the framework once and then
  runs one scenario per request it reads from its stdin (one JSON line: scenario, run folder,
  ``key=value`` overrides, report or not), answering one JSON line on its own channel (the
  original stdout; its fd 1 is pointed at stderr, so whatever a component prints cannot corrupt
  the channel). The answer has the shape of :func:`cosim.sweeps.backends.run_task`'s result (exit code,
  stderr text, a description of the command, the timeout if it struck), so the sweep reads back
  plain data and checks it the same way.
* **Isolation**: each run builds its system afresh (new block objects and FMU instances, fresh
  controller, plant and sensor state, the RNG seeded as the scenario says) and terminates it; what
  a worker keeps between runs is what does not depend on a run's values: imported modules,
  extracted FMU archives and loaded FMU libraries (:func:`cosim.components.fmu.extracted_fmu`),
  compiled-law caches, and the package versions and git state its runs' provenance records
  (:func:`cosim.results.provenance.pin_process_state`: the code a worker runs is what it imported). Warnings are reset per run, so each run's stderr carries its own.
* **Faults**: a worker that dies during a run (``os._exit``, a segfault in a component) or does not
  answer within the per-run timeout is killed; that run alone is recorded (``error`` with the
  reason) and a new worker takes the next run.
* **Interrupt**: the workers run in their own sessions (a terminal's Ctrl-C reaches the sweep only);
  the sweep kills them and re-raises (``cosim sweep`` turns SIGTERM and SIGHUP into the same
  interrupt), the runs in flight keep ``metrics.json`` = ``running`` and are redone on resume. A
  worker whose sweep is gone without killing it (SIGKILL) ends itself (:func:`_end_with_parent`).
"""
from __future__ import annotations

import io
import json
import os
import queue
import select
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path
from typing import Callable, Sequence

__all__ = ["WorkerPool", "WorkerDied"]

#: s a worker may take to start and warm up before it counts as broken
START_TIMEOUT_S = 600.0


class WorkerDied(Exception):
    """The worker process ended, by itself or by a signal, without answering."""


class _Worker:
    """One worker process and its answer channel; its stderr goes to a file read back on a crash."""

    def __init__(self, cwd: str, env: dict[str, str]):
        self.err = tempfile.TemporaryFile(prefix="cosim_worker_err_")
        self.proc = subprocess.Popen([sys.executable, "-m", "cosim.sweeps.pool"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self.err, cwd=cwd, env=env,
                                     start_new_session=True, bufsize=0)
        self._buf = b""

    def request(self, msg: dict, timeout: float | None) -> dict:
        """Send one request, return its answer; :class:`WorkerDied` if the process ends first,
        :class:`TimeoutError` if it does not answer within ``timeout`` s (the worker is then killed)."""
        start = os.fstat(self.err.fileno()).st_size
        try:
            self.proc.stdin.write((json.dumps(msg) + "\n").encode())
        except (BrokenPipeError, OSError):
            raise WorkerDied(self._death(start)) from None
        fd = self.proc.stdout.fileno()
        deadline = None if timeout is None else time.monotonic() + timeout
        while b"\n" not in self._buf:
            wait = None if deadline is None else deadline - time.monotonic()
            if wait is not None and wait <= 0:
                self.kill()
                raise TimeoutError(timeout)
            ready, _, _ = select.select([fd], [], [], wait)
            if not ready:
                continue
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                raise WorkerDied(self._death(start))
            self._buf += chunk
        line, _, self._buf = self._buf.partition(b"\n")
        return json.loads(line)

    def _death(self, err_from: int) -> str:
        """The reason a worker ended: its exit code or signal and the last line it wrote."""
        rc = self.proc.wait()
        if rc < 0:
            try:
                how = f"killed by {signal.Signals(-rc).name}"
            except ValueError:
                how = f"killed by signal {-rc}"
        else:
            how = f"exited with code {rc}"
        tail = os.pread(self.err.fileno(), 4000, err_from).decode("utf-8", "replace")
        lines = [ln.strip() for ln in tail.splitlines() if ln.strip()]
        last = f" (last output: {lines[-1][:300]})" if lines else ""
        return f"worker process {how} during the run{last}; worker replaced"

    def alive(self) -> bool:
        return self.proc.poll() is None

    def kill(self) -> None:
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)   # its own session: the run's children too
            except ProcessLookupError:
                pass
        self.proc.wait()
        self.close_files()

    def stop(self, grace: float = 5.0) -> None:
        """Ask it to end (stdin closed), then kill it if it does not within ``grace`` s."""
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(timeout=grace)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self.kill()

    def close_files(self) -> None:
        for f in (self.proc.stdin, self.proc.stdout, self.err):
            try:
                f.close()
            except OSError:
                pass


class WorkerPool:
    """``n`` long-lived workers on this machine; :meth:`map` runs requests on them.

    ``warm``: a request each new worker runs first (imports, FMU loading, compiled caches), outside
    any run's timeout and result. ``env`` is the workers' whole environment.
    """

    def __init__(self, n: int, *, cwd: str, env: dict[str, str], warm: dict | None = None):
        if n < 1:
            from cosim.errors import InputError
            raise InputError(f"--workers: must be >= 1, got {n}")
        self.cwd, self.env, self.warm = cwd, env, warm
        self.replaced = 0
        self._workers: list[_Worker | None] = [None] * n
        self._lock = threading.Lock()
        self._closed = False
        threads = [threading.Thread(target=self._start, args=(i,), daemon=True) for i in range(n)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()

    @property
    def size(self) -> int:
        return len(self._workers)

    def _start(self, i: int) -> _Worker:
        w = _Worker(self.cwd, self.env)
        if self.warm is not None:
            try:
                w.request(self.warm, START_TIMEOUT_S)
            except (WorkerDied, TimeoutError):
                w.kill()
                w = _Worker(self.cwd, self.env)    # the runs themselves report what is wrong
        with self._lock:
            if self._closed:
                w.kill()
                raise WorkerDied("pool closed")
            self._workers[i] = w
        return w

    def _slot(self, i: int, tasks: "queue.Queue", results: "queue.Queue", timeout: float | None,
              stop: threading.Event) -> None:
        while not stop.is_set():
            try:
                key, msg = tasks.get_nowait()
            except queue.Empty:
                return
            w = self._workers[i]
            try:
                if w is None or not w.alive():
                    if w is not None:
                        w.kill()
                    w = self._start(i)
                ans = w.request(msg, timeout)
            except TimeoutError:
                ans = {"returncode": None, "stderr": "", "args": _describe(msg), "timeout": timeout}
                self._replace(i, stop)
            except WorkerDied as exc:
                if stop.is_set():
                    return
                ans = {"returncode": _code(w), "stderr": f"error: {exc}", "args": _describe(msg),
                       "timeout": None}
                self._replace(i, stop)
            except Exception as exc:  # noqa: BLE001 - an unreadable answer: that run's error
                ans = {"returncode": None, "stderr": f"error: worker answer unreadable: {exc}",
                       "args": _describe(msg), "timeout": None}
                self._replace(i, stop)
            if stop.is_set():
                return
            results.put((key, ans))

    def _replace(self, i: int, stop: threading.Event) -> None:
        w = self._workers[i]
        if w is not None:
            w.kill()
        self._workers[i] = None
        if not stop.is_set():
            self.replaced += 1
            try:
                self._start(i)
            except WorkerDied:
                pass

    def map(self, requests: Sequence[tuple[object, dict]], timeout: float | None,
            on_result: Callable[[object, dict], None]) -> None:
        """Run every ``(key, request)``; ``on_result(key, answer)`` in this thread as each ends.
        A KeyboardInterrupt here kills the workers (the pool is closed) and propagates."""
        tasks: queue.Queue = queue.Queue()
        for r in requests:
            tasks.put(r)
        results: queue.Queue = queue.Queue()
        stop = threading.Event()
        threads = [threading.Thread(target=self._slot, args=(i, tasks, results, timeout, stop),
                                    daemon=True) for i in range(self.size)]
        for t in threads:
            t.start()
        done = 0
        try:
            while done < len(requests):
                try:
                    key, ans = results.get(timeout=0.2)
                except queue.Empty:
                    if not any(t.is_alive() for t in threads) and results.empty():
                        break
                    continue
                done += 1
                on_result(key, ans)
        except BaseException:
            stop.set()
            self.close(kill=True)
            raise
        for t in threads:
            t.join()

    def close(self, kill: bool = False) -> None:
        with self._lock:
            self._closed = True
            workers, self._workers = list(self._workers), [None] * self.size
        for w in workers:
            if w is not None:
                w.kill() if kill else w.stop()

    def __enter__(self) -> "WorkerPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close(kill=exc[0] is not None)


def _code(w: _Worker | None) -> int | None:
    if w is None:
        return None
    rc = w.proc.poll()
    return rc


def _describe(msg: dict) -> list[str]:
    """What a run is, as the command line that would run it in a fresh process."""
    return ["cosim-worker", str(msg.get("scenario")), str(msg.get("out")),
            *[str(s) for s in msg.get("sets", [])]]


# -- the worker process ------------------------------------------------------------------------
def _run_request(msg: dict) -> tuple[int, str]:
    """One run in this process: the exit code ``cosim run`` would give, and the run's Python-level
    stderr."""
    import warnings

    from cosim.runs.exit import run_to_exit_code

    buf = io.StringIO()
    old = sys.stderr
    sys.stderr = buf
    try:
        with warnings.catch_warnings():      # restored filters: each run warns afresh
            warnings.simplefilter("default")
            rc = run_to_exit_code(msg["scenario"], msg["out"], msg.get("sets", []),
                                  bool(msg.get("report")), bool(msg.get("prediction", True)))
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # noqa: BLE001 - as an uncaught exception ends a fresh process: exit 1
        traceback.print_exc(file=buf)
        rc = 1
    finally:
        sys.stderr = old
    return int(rc), buf.getvalue()


def _warm(msg: dict) -> None:
    """Import what runs need and open the scenario's components once: the scenario with the
    request's overrides for a few steps, its folder written (the writers' imports, the criteria)
    in a temporary folder that is then removed."""
    import shutil

    from cosim.scenario.schema import load_scenario

    sets = list(msg.get("sets", []))
    sc = load_scenario(msg["scenario"], sets)
    stop = sc.experiment.start_time + 3 * sc.experiment.step_size
    tmp = tempfile.mkdtemp(prefix="cosim_worker_warm_")
    try:
        _run_request({"scenario": msg["scenario"], "out": str(Path(tmp) / "run"),
                      "sets": sets + [f"experiment.stop_time={stop!r}"],
                      "report": msg.get("report", False)})
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


#: s between a worker's looks at whether the sweep that started it still runs
PARENT_POLL_S = 0.5


def _end_with_parent() -> None:
    """End this worker (its process group: the run's children too) once the sweep that started it
    is gone, however it ended (SIGKILL included), so no orphaned worker goes on computing. A
    thread that needs the GIL: a run stuck in native code that holds it is ended by the sweep's
    own kill, not here."""
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os.killpg(os.getpgid(0), signal.SIGKILL)

    threading.Thread(target=watch, name="cosim-worker-parent", daemon=True).start()


def worker_main() -> int:
    _end_with_parent()
    channel = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)                     # what a component prints goes to stderr, not the channel
    sys.stdout = os.fdopen(1, "w", buffering=1, closefd=False)
    from cosim.results.provenance import pin_process_state

    pin_process_state()
    for line in sys.stdin:
        try:
            msg = json.loads(line)
        except ValueError:
            return 2
        if msg.get("op") == "warm":
            try:
                _warm(msg)
            except BaseException:  # noqa: BLE001 - the runs report what is wrong with the scenario
                pass
            channel.write(json.dumps({"warm": True}) + "\n")
            continue
        rc, err = _run_request(msg)
        channel.write(json.dumps({"returncode": rc, "stderr": err[-20000:],
                                  "args": _describe(msg), "timeout": None}) + "\n")
    return 0


if __name__ == "__main__":
    from cosim.process import exit_process

    exit_process(worker_main())

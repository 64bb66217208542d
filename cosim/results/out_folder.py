"""The one validated path to a run's output folder: checked, locked and marked before simulating.

:func:`default_out` turns a scenario ``name`` into ``reports/<name>`` and refuses a name that would
leave the runs folder. :class:`RunFolder` (``RunFolder.open(out)``) then

* refuses an output folder that cannot hold a run (an existing file, a device, a read-only or
  over-long path) with :class:`~cosim.errors.InputError` (exit 2) before anything is simulated;
* takes an exclusive lock (``.cosim.lock``, ``fcntl.flock``: released by the kernel when the process
  ends, however it ends), so a second run into a folder in use is refused with exit 2 instead of
  interleaving its files;
* once the system is built (:meth:`RunFolder.start`), removes the previous run's files and writes ``metrics.json`` with ``status: running``. The final
  ``metrics.json`` replaces it atomically once the run's files are written, so a folder whose
  ``metrics.json`` says ``running`` is visibly incomplete (killed hard) and one that says
  ``failed`` names why (:meth:`RunFolder.mark_failed`).

:data:`COMPLETED` lists the folders this process finished (:meth:`RunFolder.complete`), so a command
interrupted after its folder was complete can say so instead of calling the run failed.
"""
from __future__ import annotations

import errno
import json
import os
import signal
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from cosim.errors import InputError

__all__ = ["COMPLETED", "LOCK_NAME", "RUN_FILES", "RunFolder", "clear_run_files", "default_out",
           "signals_deferred"]

LOCK_NAME = ".cosim.lock"
RUNNING = "running"

#: folders whose final metrics and every file this process wrote (in order of completion)
COMPLETED: list[Path] = []

#: files of a previous run that a new run into the same folder removes first
RUN_FILES = ("results.parquet", "results.partial.parquet", "metrics.json", "stats.json",
             "resolved.yaml", "report.html", "provenance.json")

def clear_run_files(out: Path) -> None:
    """Remove a previous run's files so a crash cannot leave an old, complete-looking table."""
    for n in RUN_FILES:
        try:
            (out / n).unlink()
        except FileNotFoundError:
            pass
        except IsADirectoryError:
            raise InputError(f"--out {str(out)!r}: {n} is a directory") from None


def default_out(name: str | None, root: Path | str = "reports", source: str = "scenario") -> Path:
    """``root/<name>`` for a scenario's ``name``; a name that is not one plain folder name (empty,
    absolute, ``..``, a path separator, a NUL) is refused, so the folder the run clears always lies
    inside ``root``."""
    name = name or "run"
    bad = (not isinstance(name, str) or name in (".", "..") or "/" in name or "\\" in name
           or "\x00" in name or name != name.strip() or len(name.encode()) > 255)
    if bad:
        raise InputError(f"{source}: name: {name!r} is not a plain folder name (letters, digits, "
                         f"'-', '_', '.'), so it cannot name the default output folder; pass --out")
    return Path(root) / name


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP while a short, final write runs (delivered afterwards), so a
    second Ctrl-C cannot cut the record of the first one short."""
    sigs = {signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", signal.SIGTERM)}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    except (AttributeError, ValueError, OSError):
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class RunFolder:
    """An output folder validated, locked and marked ``running`` (see the module docstring)."""

    def __init__(self, path: Path, fd: int):
        self.path, self._fd = path, fd
        self.metrics: dict[str, Any] | None = None   # the final metrics, once computed
        self.started = False                         # the previous run's files are cleared

    @classmethod
    def open(cls, out: Path | str) -> "RunFolder":
        """Validate ``out`` (created if missing) and lock it; nothing in it is changed yet
        (:meth:`start`). Raises InputError naming the folder and the reason."""
        path = Path(out)
        label = f"--out {str(path)!r}"
        if "\x00" in str(path):
            raise InputError(f"{label}: contains a NUL character")
        try:
            if path.exists() and not path.is_dir():
                raise InputError(f"{label}: exists and is not a folder")
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{label}: cannot create the folder ({_why(exc)})") from None
        try:
            fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
        except OSError as exc:
            raise InputError(f"{label}: cannot write in the folder ({_why(exc)})") from None
        import fcntl

        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _read_pid(fd)
            os.close(fd)
            who = f" (process {holder})" if holder else ""
            raise InputError(f"{label}: in use by another run{who}; wait for it or pick another "
                             f"--out") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        return cls(path, fd)

    def start(self, clear=None) -> None:
        """Clear the previous run (``clear(path)``, default :func:`clear_run_files`) and write ``metrics.json`` =
        ``{"status": "running"}``: called once the run is about to start, so bad input found while
        building leaves the previous run untouched."""
        if clear is None:
            clear = clear_run_files
        try:
            clear(self.path)
            _remove_debris(self.path)
            self.write_metrics({"status": RUNNING})
        except OSError as exc:
            raise InputError(f"--out {str(self.path)!r}: cannot write in the folder ({_why(exc)})") from None
        self.started = True

    def write_metrics(self, metrics: dict[str, Any]) -> None:
        from cosim.atomic import write_json_atomic

        write_json_atomic(self.path / "metrics.json", metrics)

    def mark_failed(self, reason: str, stats: dict[str, Any] | None = None) -> bool:
        """Record in ``metrics.json`` that the run failed (``reason``), keeping what was computed
        (the final metrics if any, else ``stats``). Signals are held meanwhile. Returns False if even
        that write fails (``metrics.json`` then still says ``running``: visibly incomplete)."""
        if not self.started:     # the previous run is still there, untouched: leave it so
            return False
        m = dict(self.metrics or stats or {})
        prior = m.get("reason") if m.get("status") == "failed" else None
        m["status"] = "failed"
        m["reason"] = f"{prior}; then {reason}" if prior else reason
        with signals_deferred():
            try:
                self.write_metrics(m)
            except OSError:
                return False
        self.metrics = m
        return True

    def complete(self) -> None:
        """Note that every file of the run is written and ``metrics.json`` holds its final word."""
        COMPLETED.append(self.path)

    def release(self) -> None:
        """Drop the lock (the lock file stays: removing it would let two runs lock two files)."""
        if self._fd is not None:
            try:
                os.close(self._fd)
            finally:
                self._fd = None


def _read_pid(fd: int) -> str:
    try:
        return os.pread(fd, 32, 0).decode(errors="replace").strip()
    except OSError:
        return ""


def _remove_debris(path: Path) -> None:
    """Remove temporary files (``.<name>.<pid>.<random>.part``) that a killed writer left behind;
    the lock guarantees no live writer owns them."""
    for p in path.glob("*.part"):          # (pathlib's * matches hidden names too)
        try:
            p.unlink()
        except OSError:
            pass


def _why(exc: OSError) -> str:
    if exc.errno == errno.ENAMETOOLONG:
        return "name too long"
    return exc.strerror or type(exc).__name__


def read_status(path: Path) -> str | None:
    """``metrics.json``'s status in run folder ``path`` (None if unreadable)."""
    try:
        d = json.loads((Path(path) / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    return d.get("status") if isinstance(d, dict) else None

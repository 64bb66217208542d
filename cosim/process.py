"""How a command-line process ends, and what it removes on the way: the extracted FMU copies it
made, then its exit code, without the interpreter's finalisation once an FMU hosting Python is
loaded into it (:func:`exit_process`).

It imports nothing of the project, so every command can load it first, before anything that an
interrupt could cut short.
"""
from __future__ import annotations

import os
import sys

__all__ = ["note_fmu_opened", "remove_at_exit", "remove_now", "exit_process"]

_fmu_opened = False     # see note_fmu_opened


def note_fmu_opened() -> None:
    """Record that an FMU is loaded into this process (:func:`exit_process` then skips the
    interpreter's finalisation)."""
    global _fmu_opened
    _fmu_opened = True


_REMOVE_AT_EXIT: list[str] = []


def remove_at_exit(folder: str) -> None:
    """Remove ``folder`` (an extracted FMU) when the process ends: :func:`exit_process`, or the
    interpreter's exit for library use."""
    if not _REMOVE_AT_EXIT:
        import atexit

        atexit.register(_remove_all)
    _REMOVE_AT_EXIT.append(folder)


def remove_now(folder: str) -> None:
    import shutil

    shutil.rmtree(folder, ignore_errors=True)
    if folder in _REMOVE_AT_EXIT:
        _REMOVE_AT_EXIT.remove(folder)


def _remove_all() -> None:
    # a loaded library stays mapped after its file is removed (Linux), so this is safe at exit
    while _REMOVE_AT_EXIT:
        remove_now(_REMOVE_AT_EXIT[-1])


def _die_by_signal(signum: int) -> None:
    import signal

    sys.stdout.flush()
    sys.stderr.flush()
    signal.signal(signum, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signum})
    os.kill(os.getpid(), signum)
    os._exit(128 + signum)      # a signal whose default action does not end the process


def exit_process(code: int) -> None:
    """End a command-line process with ``code``, without the interpreter's finalisation: every
    result file is already written atomically at this point, and finalisation can change the code.

    * When pythonfmu FMUs were loaded, finalisation can abort in their native library (SIGABRT,
      heap corruption while tearing down the Python objects it hosts): -6 for a finished run.
    * CPython (``python -m``, or a script that ends without ``SystemExit``) kills itself with
      SIGINT (-2) at exit once a KeyboardInterrupt has left an ``exec`` of source text
      (``dataclasses`` and ``namedtuple`` build their methods so), even when the interrupt was
      then handled: a run interrupted while writing, recorded as failed, would not exit 1.

    So the streams are flushed, the ``atexit`` handlers run (none when FMUs were loaded) and the
    process leaves with ``os._exit``. A negative ``code`` -N ends the process by signal N (its
    default action), as a program interrupted by that signal ends, so a shell sees 128 + N and
    stops its loop on Ctrl-C.
    """
    _remove_all()
    if code < 0:
        _die_by_signal(-code)
    if not _fmu_opened:
        import atexit

        atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)

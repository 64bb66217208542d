"""``cosim`` command line: one subcommand per concern, each in ``cosim/cli/<name>.py``.

Each command module exposes ``register(app)``; packages above the framework add theirs as entry
points of the group ``cosim.commands`` (``stability`` from :mod:`analysis.cli`, ``bench`` from
:mod:`benchmarks.cli`), so the framework imports neither. Library code never reads ``sys.argv``; errors become
exit codes here: :class:`InputError` -> 2 (one line, no traceback), :class:`SimulationFailed` -> 1,
an interrupt (SIGINT, SIGTERM, SIGHUP) anywhere -> 1, never 0; one that lands once ``cosim run``'s
folder is complete and ``ok`` ends the process by that signal instead (the folder stands).

The application and its commands (:mod:`cosim.cli.commands`, ``cosim.cli.app``) load inside
:func:`main`, so an interrupt while they import is an interrupted command like any other.
"""
from __future__ import annotations

import sys

from cosim.errors import InputError, SimulationFailed


def __getattr__(name: str):
    if name == "app":       # the Typer application, loaded with its commands
        from cosim.cli.commands import app

        return app
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def main(argv: list[str] | None = None) -> int:
    try:
        import cosim.process  # noqa: F401 - entry's exit, loaded while interrupts are handled
        from cosim.cli.commands import app
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 1
    import typer

    from cosim.cli.run import begin_command, interrupt_exit_code

    begin_command()
    try:
        rv = app(args=argv, standalone_mode=False)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SimulationFailed as exc:
        print(f"failed: {exc}", file=sys.stderr)
        return 1
    except typer.Exit as exc:
        return exc.exit_code
    except KeyboardInterrupt:
        return interrupt_exit_code()
    except Exception as exc:  # click usage errors carry their own exit code
        code = getattr(exc, "exit_code", None)
        if code is not None:
            show = getattr(exc, "show", None)
            if show:
                show()
            return 2 if code == 2 else code
        raise
    if rv == INTERRUPTED:     # Typer's code for a KeyboardInterrupt it caught
        return interrupt_exit_code()
    return rv if isinstance(rv, int) else 0


#: the exit code Typer returns (standalone_mode=False) for a KeyboardInterrupt
INTERRUPTED = 130


def entry() -> None:
    """Console-script entry (``cosim``, ``python -m cosim``): :func:`main`, then a safe exit."""
    code = main()
    from cosim.process import exit_process   # loaded by main

    exit_process(code)


if __name__ == "__main__":
    entry()

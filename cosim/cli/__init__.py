"""``cosim`` command line: one subcommand per concern, each in ``cosim/cli/<name>.py``.

Each command module exposes ``register(app)``; packages above the framework add theirs as entry
points of the group ``cosim.commands`` (``stability`` from :mod:`analysis.cli`, ``bench`` from
:mod:`benchmarks.cli`), so the framework imports neither. Library code never reads ``sys.argv``; errors become
exit codes here: :class:`InputError` -> 2 (one line, no traceback), :class:`SimulationFailed` -> 1,
an interrupt (SIGINT, SIGTERM, SIGHUP) anywhere -> 1, never 0; one that lands once ``cosim run``'s
folder is complete and ``ok`` ends the process by that signal instead (the folder stands).
"""
from __future__ import annotations

import importlib
import sys
from importlib.metadata import entry_points

import typer

from cosim.cli.run import begin_command, interrupt_exit_code
from cosim.errors import InputError, SimulationFailed

COMMAND_MODULES = ("build", "run", "scenarios", "report", "sweep", "export", "vars", "plot")

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  context_settings={"help_option_names": ["-h", "--help"]},
                  help="Co-simulation workbench for compliant robot-tissue contact.")


def _print_version(value: bool) -> None:
    if value:
        from cosim.cli.conventions import version_line

        typer.echo(version_line())
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", is_eager=True, callback=_print_version,
                                       help="print the package version and git commit, then exit"),
          log_level: str = typer.Option("warning", "--log-level",
                                        help="debug | info | warning | error"),
          verbose: int = typer.Option(0, "--verbose", "-v", count=True,
                                      help="more detail (-v: info, -vv: debug)")) -> None:
    """Co-simulation workbench for compliant robot-tissue contact."""
    from cosim.cli.conventions import configure_logging

    configure_logging(log_level, verbose)


for _name in COMMAND_MODULES:
    importlib.import_module(f"cosim.cli.{_name}").register(app)
for _ep in entry_points(group="cosim.commands"):
    _ep.load()(app)


def main(argv: list[str] | None = None) -> int:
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
    from cosim.fmi.runtime import exit_process

    exit_process(main())


if __name__ == "__main__":
    entry()

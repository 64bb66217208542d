"""The ``cosim`` application: the root options and every command registered on it (see
:mod:`cosim.cli`, which imports this module inside its interrupt handling)."""
from __future__ import annotations

import importlib
from importlib.metadata import entry_points

import typer

COMMAND_MODULES = ("build", "run", "scenarios", "report", "sweep", "certify", "export", "vars", "plot",
                   "cache")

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

"""``cosim list``: the named scenarios, one line each."""
from __future__ import annotations

import typer


def scenario_lines() -> list[str]:
    """``name  description`` for every scenario file in cosim/scenarios/ (descriptions shortened)."""
    from cosim.paths import SCENARIO_DIR
    from cosim.scenario.schema import load_scenario

    lines = []
    paths = sorted(SCENARIO_DIR.glob("*.yaml"))
    width = max((len(p.stem) for p in paths), default=0)
    for p in paths:
        sc = load_scenario(p)
        text = " ".join(sc.description.split()) or "(no description)"
        if len(text) > 120:
            text = text[:117].rstrip() + "..."
        lines.append(f"{p.stem:<{width}}  {text}")
    return lines


def register(app: typer.Typer) -> None:
    @app.command("list")
    def list_():
        """List the named scenarios (cosim/scenarios/*.yaml), one line each."""
        for line in scenario_lines():
            typer.echo(line)

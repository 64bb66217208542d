"""``cosim certify SCENARIO --samples N``: certify a controller over the scenario's uncertainty set
(see :mod:`cosim.certification`)."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from cosim.errors import InputError


def register(app: typer.Typer) -> None:
    @app.command("certify")
    def certify(scenario: str = typer.Argument(..., help="scenario name or YAML path"),
                samples: int = typer.Option(..., "--samples", help="Monte-Carlo samples (runs)"),
                out: Optional[Path] = typer.Option(None, "--out",
                                                   help="certification folder (default certify/<name>)"),
                scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                                        help="address of an existing Dask scheduler"),
                workers: int = typer.Option(2, "--workers", help="local worker processes"),
                seed: int = typer.Option(0, "--seed", help="seed of the samples"),
                confidence: float = typer.Option(0.95, "--confidence",
                                                 help="confidence of the lower bound, in (0, 1)"),
                uncertainty: Optional[List[str]] = typer.Option(
                    None, "--uncertainty", help="KEY=DIST(...) adds or replaces an uncertain parameter"),
                falsify: int = typer.Option(0, "--falsify", help="CMA-ES search for the worst case in "
                                                                  "BUDGET runs (0: none)"),
                design: str = typer.Option("mc", "--design",
                                           help="mc: independent samples, Spearman sensitivity; sobol: "
                                                "a Saltelli design, Sobol indices"),
                stop_time: Optional[float] = typer.Option(None, "--stop-time", help="stop time of every run (s)"),
                set_: Optional[List[str]] = typer.Option(None, "--set", help="fixed override key=value"),
                timeout: Optional[float] = typer.Option(None, "--timeout", help="per-run timeout (s)"),
                quiet: bool = typer.Option(False, "--quiet", "-q")):
        """Monte-Carlo over the scenario's uncertainty: set: the fraction of patients meeting every
        criterion with its Clopper-Pearson lower bound, the worst case and its replay command,
        the sensitivity; certify.json and certify.html (resumable, deterministic for a seed).

        Exit codes: 0 every sample met every criterion, 1 a run failed (or the certification was
        interrupted), 2 bad input, 3 a sample or the falsification's worst case failed one."""
        from cosim.cli.run import install_signal_handlers, restore_signal_handlers

        old = install_signal_handlers()
        try:
            _certify(scenario, samples, out, scheduler, workers, seed, confidence, uncertainty,
                     falsify, design, stop_time, set_, timeout, quiet)
        finally:
            restore_signal_handlers(old)


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f} %"


def _certify(scenario, samples, out, scheduler, workers, seed, confidence, uncertainty, falsify,
             design, stop_time, set_, timeout, quiet) -> None:
    from cosim.certification import certify, exit_code
    from cosim.cli.conventions import terminal_bar
    from cosim.scenario.schema import load_scenario

    if workers < 1:
        raise InputError(f"--workers: must be >= 1, got {workers}")
    if out is None:
        from cosim.results.out_folder import default_out
        sc0 = load_scenario(scenario)
        out = default_out(sc0.name or "certify", "certify", source=str(sc0.path or scenario))
    bar = None if quiet else terminal_bar(samples + falsify, unit="run", leave=False)

    def prog(stage, rec):
        if bar is not None:
            if rec["status"] != "ok":
                bar.write(f"  {stage} {rec['id']}  {rec['status']}  {rec['error']}")
            bar.update(1)

    try:
        r = certify(scenario, samples, out=out, seed=seed, confidence=confidence,
                    uncertainty=list(uncertainty or []), sets=list(set_ or []), stop_time=stop_time,
                    workers=workers, scheduler=scheduler, falsify=falsify, design=design,
                    timeout=timeout, progress=prog)
    finally:
        if bar is not None:
            bar.close()
    conf = _pct(r["confidence"]).replace(".0 %", " %")
    typer.echo(f"criteria met in {r['met']} of {r['samples']} runs: at least "
               f"{_pct(r['lower_bound'])} of patients in this set ({conf} confidence)")
    if r["crashed"]:
        typer.echo(f"{r['crashed']} runs failed (crashed or bad input): see {out}/certify.html")
    w = r.get("worst")
    if w:
        typer.echo(f"worst sample: margin {w['margin']:+.3g} ({w['criterion']}), {w['run']}")
        typer.echo(f"  replay: {w['replay']}")
    f = r.get("falsification")
    if f and f.get("worst"):
        fw = f["worst"]
        typer.echo(f"falsification ({f['runs']} runs, {f['method']}): worst margin {fw['margin']:+.3g} "
                   f"({fw['criterion']}){': a VIOLATION' if f['violation'] else ''}, {fw['run']}")
        typer.echo(f"  replay: {fw['replay']}")
    s = r.get("sensitivity") or {}
    if s.get("parameters"):
        top = s["parameters"][:3]
        val = (lambda p: f"rho {p['spearman']:+.2f}" if p.get("spearman") is not None else "rho n/a") \
            if s["method"] == "spearman" else (lambda p: f"ST {p['ST']:.2f}")
        typer.echo(f"sensitivity ({s['method']}): " +
                   ", ".join(f"{p['key'].split('.parameters.')[-1]} {val(p)}" for p in top))
    for c in r["claims"]:
        typer.echo(f"to claim {_pct(c['level']).replace('.0 %', ' %')} at {conf} confidence with no "
                   f"failure: {c['runs']} runs")
    t = r.get("throughput") or {}
    if t.get("runs_per_min"):
        typer.echo(f"throughput: {t['runs_per_min']:.1f} runs/min on {t['workers']} workers "
                   f"({t['executed']} runs in {t['wall_s']:.0f} s); per-run start-up "
                   f"{_pct(t.get('setup_fraction'))} of the run, all its time outside the simulation "
                   f"{_pct(t['overhead_fraction'])}"
                   + (f"; load average {t['load_average'][0]:.1f}" if t.get("load_average") else ""))
    typer.echo(f"{out}/certify.json, {out}/certify.html")
    code = exit_code(r)
    if code:
        raise typer.Exit(code)

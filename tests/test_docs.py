"""The user documentation cannot rot: its examples run, its schema tables cover every key, and the
generated parameter reference matches the blocks."""
from __future__ import annotations

import dataclasses
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.glob("*.md"))
FENCE = re.compile(r"```(\w+)\n(.*?)```", re.S)


def _blocks(lang: str):
    for page in PAGES:
        for m in FENCE.finditer(page.read_text()):
            if m.group(1) == lang:
                yield page.name, m.group(2)


def _console_commands():
    cmds = []
    for page, body in _blocks("console"):
        for line in body.splitlines():
            if line.startswith("$ "):
                cmds.append(pytest.param(line[2:], id=f"{page}: {line[2:60]}"))
    return cmds


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A scratch working directory that sees the repository's docs/ (run folders land here)."""
    d = tmp_path_factory.mktemp("docs-run")
    (d / "docs").symlink_to(DOCS)
    (d / "examples").symlink_to(ROOT / "examples")
    return d


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.mark.parametrize("command", _console_commands())
def test_console_example_runs(command, workdir):
    argv = shlex.split(command)
    assert argv[0] == "cosim", f"console examples are cosim commands: {command}"
    r = subprocess.run([sys.executable, "-m", "cosim", *argv[1:]], cwd=workdir, env=_env(),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"{command}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    if argv[1] == "run":
        out = Path(workdir, argv[argv.index("--out") + 1])
        assert (out / "metrics.json").is_file() and (out / "report.html").is_file()


@pytest.mark.slow
def test_bash_examples_run(workdir):
    """Shell examples (loops over runs), executed with ``cosim`` bound to this interpreter."""
    blocks = [body for _page, body in _blocks("bash")]
    assert blocks, "the guide shows at least one shell example"
    prelude = f'cosim() {{ "{sys.executable}" -m cosim "$@"; }}\nset -euo pipefail\n'
    for body in blocks:
        r = subprocess.run(["bash", "-c", prelude + body], cwd=workdir, env=_env(),
                           capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, f"{body}\n{r.stderr[-2000:]}"


def test_python_excerpts_are_verbatim_from_the_examples():
    source = (DOCS / "examples" / "my_models.py").read_text().splitlines()
    blocks = [body for page, body in _blocks("python") if page != "python.md"]
    assert blocks
    for body in blocks:
        lines = [ln for ln in body.splitlines() if ln.strip()]
        pos = 0
        for ln in lines:  # every excerpt line appears in the file, in order
            while pos < len(source) and source[pos] != ln:
                pos += 1
            assert pos < len(source), f"docs excerpt line not in my_models.py: {ln!r}"


def test_python_api_page_runs(tmp_path, monkeypatch):
    """The API page's blocks, executed in order in one namespace (they build on each other)."""
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    for page, body in _blocks("python"):
        if page == "python.md":
            exec(compile(body, "docs/python.md", "exec"), ns)
    assert ns["run"].status == "ok" and (tmp_path / "liver-7N.html").is_file()
    assert ns["run"].verdict == "pass" and ns["short"].verdict is None
    assert ns["units"]["plant.contact.force_normal"] == "N" and len(ns["df"]) == 17001


def test_scenario_page_describes_every_schema_key():
    from cosim.scenario import schema as scenario
    from cosim.results.metrics.config import MetricsConfig
    from cosim.results.metrics.energy import PassivitySpec

    text = (DOCS / "scenarios.md").read_text()
    specs = [scenario.Scenario, scenario.SystemSpec, scenario.ComponentSpec, scenario.ExperimentSpec,
             scenario.AdaptiveSpec, scenario.BondSpec, MetricsConfig, PassivitySpec]
    missing = []
    for spec in specs:
        for f in dataclasses.fields(spec):
            if f.name in ("path", "sections", "connectors"):
                continue  # not keys of the file
            if f"`{f.name}`" not in text:
                missing.append(f"{spec.__name__}.{f.name}")
    for key in ("from", "to", "initial", "force", "velocity", "seeds", "passivity"):
        if f"{key}:" not in text and f"`{key}`" not in text:
            missing.append(key)
    assert not missing, f"keys not described in docs/scenarios.md: {missing}"


def test_metric_reference_is_up_to_date():
    from cosim.docgen import metrics_markdown

    assert (DOCS / "metrics.md").read_text() == metrics_markdown(), \
        "docs/metrics.md is stale: run `python -m cosim.docgen metrics > docs/metrics.md`"


def test_parameter_reference_is_up_to_date():
    from cosim.docgen import parameters_markdown

    assert (DOCS / "parameters.md").read_text() == parameters_markdown(), \
        "docs/parameters.md is stale: run `python -m cosim.docgen > docs/parameters.md`"

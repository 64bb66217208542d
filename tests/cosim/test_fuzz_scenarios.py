"""Fuzz (Hypothesis) over scenario files and ``--set`` overrides: every input either runs or exits 2
with a one-line message -- never a traceback, never exit 1 from an unexpected exception, never a
hang (per-example alarm).

Mutations of valid scenarios (two-mass, multirate-demo, case2, case1): dropped keys, unknown keys,
wrong types, NaN/inf/negative/huge numbers, wrong strings, malformed YAML text, bad connection
names, bad step sizes, bad plant/controller parameter names and values; and random ``--set``
overrides. Runs are tiny (the stop time is cut to 0.005 s when an input would run long).

Counts: ``FUZZ_EXAMPLES=2000 .venv/bin/python -m pytest -q -s tests/cosim/test_fuzz_scenarios.py``
prints the number of inputs tried per outcome (default 100 examples per test).
"""
from __future__ import annotations

import collections
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.cli import main
from cosim.scenario.schema import resolve_scenario_path
from tests.support import MULTIRATE, TWO_MASS

ROOT = Path(__file__).resolve().parents[2]
N = int(os.environ.get("FUZZ_EXAMPLES", "100"))
BASES = (TWO_MASS, MULTIRATE, "case2", "case1")
BAD = [None, "", "abc", "nan", float("nan"), float("inf"), -float("inf"), -1, 0, -1e-3, 1e308,
       -1e308, True, False, [], {}, [1, 2], {"a": 1}, "1e-3", 10 ** 30, "plant.nowhere", "x.y[*]",
       0.5, 3, "gauss-seidel", "fmu", "block", "none", "module:Nothing"]
COUNTS: collections.Counter = collections.Counter()
FINDINGS: list[str] = []


def base(name):
    d = yaml.safe_load(resolve_scenario_path(name).read_text())
    d["experiment"]["stop_time"] = 0.005
    return d


def paths(node, prefix=()):
    """All key paths (dict keys and list indices) of a nested structure."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append(prefix + (k,))
            out += paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append(prefix + (i,))
            out += paths(v, prefix + (i,))
    return out


def parent(d, path):
    for p in path[:-1]:
        d = d[p]
    return d


class Alarm(Exception):
    pass


def _alarm(signum, frame):
    raise Alarm("example took longer than 60 s")


def run_cli(argv, capsys):
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(60)
    try:
        rc = main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return rc, capsys.readouterr().err


def long_run_guard(path, sets):
    """Options that keep a valid-but-long input short (the fuzz is about input handling)."""
    from cosim.scenario.schema import load_scenario
    try:
        sc = load_scenario(path, sets)
        ex = sc.experiment
        n = (ex.stop_time - ex.start_time) / ex.step_size
    except Exception:  # noqa: BLE001 - the run itself will report it
        return []
    if not math.isfinite(n) or n > 200 or ex.adaptive.enabled:
        return ["--stop-time", repr(ex.start_time + 0.005), "--step-size", "0.001"]
    return []


def check(argv, capsys, label):
    sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
    argv = argv + long_run_guard(argv[1], sets)
    try:
        rc, err = run_cli(argv, capsys)
    except Alarm:
        FINDINGS.append(f"hang: {label}")
        raise
    except BaseException as exc:
        FINDINGS.append(f"exception {type(exc).__name__}: {exc}: {label}")
        raise
    COUNTS[rc] += 1
    assert "Traceback" not in err, err
    if rc == 2:
        assert err.startswith("error: ") and err.count("\n") == 1, err
    elif rc == 1:                               # a legitimate simulation failure, reported
        COUNTS["1:" + err.split(":", 3)[-1][:60]] += 1
        assert err.startswith("failed: "), err
    else:                                       # 3: completed, failing the scenario's criteria
        assert rc in (0, 3), (rc, err)


mutation = st.sampled_from(["drop", "add", "replace", "replace", "param", "conn", "step"])


@pytest.mark.slow
@settings(max_examples=N, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(name=st.sampled_from(BASES), data=st.data())
def test_mutated_scenario_files(tmp_path_factory, capsys, name, data):
    d = base(name)
    for _ in range(data.draw(st.integers(1, 3))):
        kind = data.draw(mutation)
        ps = paths(d)
        if kind == "drop" and ps:
            p = data.draw(st.sampled_from(ps))
            par = parent(d, p)
            del par[p[-1]]
        elif kind == "add":
            dicts = [()] + [p for p in ps if isinstance(_get(d, p), dict)]
            p = data.draw(st.sampled_from(dicts))
            _get(d, p)[data.draw(st.sampled_from(["bogus", "stop_time", "fmu", "parameters",
                                                  "use", "initial", "k", "name"]))] = \
                data.draw(st.sampled_from(BAD))
        elif kind == "replace" and ps:
            p = data.draw(st.sampled_from(ps))
            parent(d, p)[p[-1]] = data.draw(st.sampled_from(BAD))
        elif kind == "param":
            comps = d.get("system", {}).get("components") if isinstance(d.get("system"), dict) else None
            if isinstance(comps, dict) and comps:
                c = data.draw(st.sampled_from(sorted(comps)))
                if isinstance(comps[c], dict):
                    params = comps[c].setdefault("parameters", {})
                    if isinstance(params, dict):
                        keys = sorted(params) + ["no.such.param", "tissue.stiffness", "ds.kind",
                                                 "controller.mode", "sensor.seed", "plant.substeps"]
                        params[data.draw(st.sampled_from(keys))] = data.draw(st.sampled_from(BAD))
        elif kind == "conn":
            conns = d.get("system", {}).get("connections") if isinstance(d.get("system"), dict) else None
            if isinstance(conns, list) and conns and isinstance(conns[0], dict):
                i = data.draw(st.integers(0, len(conns) - 1))
                if isinstance(conns[i], dict):
                    conns[i][data.draw(st.sampled_from(["from", "to"]))] = data.draw(st.sampled_from(
                        ["nope.x", "plant", "plant.", ".x", "plant.nothing[*]", "controller.x[*]",
                         "plant.probe.position[*]", "mass1.v", "spring.F", "plant.x", 3, None]))
        elif kind == "step":
            ex = d.get("experiment")
            if isinstance(ex, dict):
                ex[data.draw(st.sampled_from(["step_size", "stop_time", "start_time",
                                              "record_every", "step_timeout_s"]))] = \
                    data.draw(st.sampled_from([0, -0.001, 1e-12, 0.0007, 0.003, 1e9, float("nan"),
                                               float("inf"), "fast", None, 2]))
    text = yaml.safe_dump(d, sort_keys=False)
    if data.draw(st.integers(0, 9)) == 0:        # malformed YAML text
        cut = data.draw(st.integers(0, len(text)))
        text = text[:cut] + data.draw(st.sampled_from(["\n  : :\n", "\t", "{", "[", "'", "- - -", ""])) \
            + text[cut:]
    f = tmp_path_factory.mktemp("fz") / f"{Path(name).stem}.yaml"
    f.write_text(text)
    check(["run", str(f), "--out", str(f.parent / "out"), "-q"], capsys, text)


def _get(d, p):
    for k in p:
        d = d[k]
    return d


def _set_value(v):
    return yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()


@settings(max_examples=N, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(name=st.sampled_from(BASES), data=st.data())
def test_set_overrides(tmp_path_factory, capsys, name, data):
    d = base(name)
    keys = [".".join(map(str, p)) for p in paths(d) if all(isinstance(x, str) for x in p)]
    keys = [k.removeprefix("system.") for k in keys]
    keys += ["bogus", "experiment.bogus", "components.nope.parameters.x", "safety.max_contact_force_N",
             "safety.limits", "safety.action", "experiment.step_timeout_s", "components",
             "components.plant.parameters.no.such", "experiment.adaptive.enabled", "metrics.bogus"]
    sets = []
    for _ in range(data.draw(st.integers(1, 3))):
        k = data.draw(st.sampled_from(keys))
        v = data.draw(st.sampled_from(BAD))
        sets += ["--set", f"{k}={_set_value(v)}"]
    if data.draw(st.integers(0, 9)) == 0:
        sets += ["--set", data.draw(st.sampled_from(["noequals", "=3", "a..b=1", ".=.", "k=["]))]
    f = tmp_path_factory.mktemp("fz") / f"{Path(name).stem}.yaml"
    f.write_text(yaml.safe_dump(d, sort_keys=False))
    check(["run", str(f), "--out", str(f.parent / "out"), "-q", *sets], capsys, " ".join(sets))


@pytest.mark.parametrize("argv", [
    ["run", TWO_MASS, "--set", "experiment.step_size=-1"],
    ["run", TWO_MASS, "--set", "components.mass1.parameters.m=abc"],
    ["run", "nonexistent-scenario"],
])
def test_subprocess_sample_exits_2_without_traceback(tmp_path, argv):
    p = subprocess.run([sys.executable, "-m", "cosim.cli", *argv, "--out", str(tmp_path / "o"), "-q"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("error: ") and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr


def teardown_module(module):
    print(f"\nfuzz: {sum(v for k, v in COUNTS.items() if isinstance(k, int))} inputs, outcomes "
          f"{dict(COUNTS)}; findings: {FINDINGS or 'none'}")

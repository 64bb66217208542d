"""Values that cannot make a sensible run are refused up front (exit 2, one line naming the key),
not run for 0 steps, hung on, or turned into tracebacks; the boundary values next to them load."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from cosim.cli import main
from cosim.scenario.schema import load_scenario
from tests.support import MULTIRATE, TWO_MASS

BIG = int("9" * 400)
BAD = [  # (scenario, dotted key, value, words in the message)
    (TWO_MASS, "experiment.step_size", 1e300, "experiment.step_size: must be in (0"),
    (TWO_MASS, "experiment.step_size", 1e-300, "experiment.step_size: 1e-300 s makes"),
    (TWO_MASS, "experiment.stop_time", BIG, "experiment.stop_time: number out of range"),
    (TWO_MASS, "experiment.start_time", -BIG, "experiment.start_time: number out of range"),
    (MULTIRATE, "system.components.slow.step_multiple", 10 ** 9, "step_multiple: must be in [1, 100000]"),
    (MULTIRATE, "system.components.slow.step_size", float("inf"), "step_size: must be > 0 and finite"),
    (TWO_MASS, "experiment.adaptive.h_min", float("inf"), "adaptive.h_min: must be > 0 and finite"),
    (TWO_MASS, "experiment.adaptive.max_growth", float("nan"), "adaptive.max_growth: must be in (1, 100]"),
    (TWO_MASS, "experiment.adaptive.max_growth", 1.0, "adaptive.max_growth: must be in (1, 100]"),
    (TWO_MASS, "experiment.adaptive.safety", -1, "adaptive.safety: must be in (0, 1]"),
    (TWO_MASS, "experiment.adaptive.safety", 1.5, "adaptive.safety: must be in (0, 1]"),
    (TWO_MASS, "experiment.adaptive.tolerance", float("inf"), "adaptive.tolerance: must be > 0 and finite"),
    (TWO_MASS, "experiment.adaptive.energy_tolerance", float("nan"), "energy_tolerance: must be > 0"),
    (TWO_MASS, "experiment.adaptive.h_max", 1e-6, "adaptive.h_max: must be >= h_min"),
    (TWO_MASS, "experiment.record_every", 0, "record_every: must be >= 1"),
]


def put(d, dotted, value):
    *head, last = dotted.split(".")
    for k in head:
        d = d.setdefault(k, {})
    d[last] = value


def scenario_with(tmp_path, base, key, value, extra=()):
    d = yaml.safe_load(Path(base).read_text())
    for k, v in extra:
        put(d, k, v)
    put(d, key, value)
    p = tmp_path / "s.yaml"
    p.write_text(yaml.dump(d))
    return p


def component(base):
    d = yaml.safe_load(Path(base).read_text())
    return next(iter(d["system"]["components"]))


@pytest.mark.parametrize("base,key,value,words", BAD, ids=[f"{k}={v!r}"[:40] for _, k, v, _ in BAD])
def test_refused_up_front(tmp_path, capsys, base, key, value, words):
    if ".slow." in key:
        key = key.replace(".slow.", f".{component(base)}.")
    extra = [("experiment.adaptive.h_min", 1e-3)] if key.endswith("h_max") else []
    p = scenario_with(tmp_path, base, key, value, extra)
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {p}: ") and words in err, err
    assert err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize("key,value", [("experiment.adaptive.safety", 1.0),
                                       ("experiment.adaptive.max_growth", 100),
                                       ("experiment.adaptive.tolerance", 1e-12),
                                       ("experiment.step_size", 0.01)])
def test_boundary_values_load(tmp_path, key, value):
    sc = load_scenario(scenario_with(tmp_path, TWO_MASS, key, value))
    assert sc.experiment.stop_time > 0


def test_step_size_equal_to_the_span_runs_one_step(tmp_path):
    p = scenario_with(tmp_path, TWO_MASS, "experiment.step_size", 0.01,
                      [("experiment.stop_time", 0.01)])
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "-q"]) == 0


def test_multirate_pattern_too_long_is_bad_input(tmp_path, capsys):
    d = yaml.safe_load(Path(MULTIRATE).read_text())
    names = list(d["system"]["components"])
    assert len(names) >= 2
    for n, m in zip(names, (99991, 99989)):                    # coprime: period ~1e10
        d["system"]["components"][n].pop("step_size", None)
        d["system"]["components"][n]["step_multiple"] = m
    p = tmp_path / "s.yaml"
    p.write_text(yaml.dump(d))
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "-q"]) == 2
    assert "repeat only every" in capsys.readouterr().err

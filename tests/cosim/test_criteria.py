"""Acceptance criteria: the ``criteria:`` section, the verdict in metrics.json, the report banner,
exit code 3 of ``cosim run`` and the verdict per sweep run."""
from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from cosim.cli import main
from cosim.errors import InputError
from cosim.results.criteria import UNMEASURED_MARGIN, CriterionSpec, evaluate, run_margin
from cosim.paths import SCENARIO_DIR
from cosim.scenario.schema import load_scenario

TRIVIAL = """name: crit-demo
system:
  components:
    src:
      block: benchmarks.trivial:Integrator
      parameters: {x0: 1.0}
  connections: []
experiment: {stop_time: 0.1, step_size: 0.01}
criteria:
  - {metric: steps, min: 10, why: "at least ten steps"}
"""


def _scenario(tmp_path, text=TRIVIAL):
    p = tmp_path / "crit-demo.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("entry, words", [
    ("{metric: no_such_metric, max: 1}", ["criteria[0].metric", "no_such_metric"]),
    ("{metric: steps, mx: 1}", ["criteria[0].mx", "unknown key"]),
    ("{metric: steps}", ["criteria[0]", "needs 'min', 'max' or 'equals'"]),
    ("{metric: steps, min: 3, max: 1}", ["criteria[0]", "exceeds"]),
    ("{metric: steps, max: abc}", ["criteria[0].max"]),
    ("{metric: verdict, equals: pass}", ["criteria[0].metric", "'verdict'"]),
])
def test_criteria_section_is_strict(tmp_path, entry, words):
    p = _scenario(tmp_path, TRIVIAL.replace('{metric: steps, min: 10, why: "at least ten steps"}', entry))
    with pytest.raises(InputError) as exc:
        load_scenario(p)
    for w in words:
        assert w in str(exc.value)
    assert str(p) in str(exc.value)


def test_every_named_scenario_ships_criteria():
    for path in sorted(SCENARIO_DIR.glob("*.yaml")):
        sc = load_scenario(path)
        crit = sc.sections.get("criteria")
        assert crit and all(isinstance(c, CriterionSpec) for c in crit), path.name


def test_evaluate_bounds_equals_lists_and_nulls():
    m = {"a": 1.0, "b": None, "c": [0.1, 0.4], "d": [0.1, None], "e": [], "f": "passive"}
    c = lambda **kw: CriterionSpec(**kw)  # noqa: E731
    assert evaluate(m, None) == (None, None)
    v, rows = evaluate(m, [c(metric="a", max=1.0), c(metric="a", min=0.5, max=2.0)])
    assert v == "pass" and [r["passed"] for r in rows] == [True, True]
    assert evaluate(m, [c(metric="a", max=0.99)])[0] == "fail"
    assert evaluate(m, [c(metric="b", max=1e9)])[0] == "fail"          # null: not shown to hold
    assert evaluate(m, [c(metric="c", max=0.5)])[0] == "pass"
    assert evaluate(m, [c(metric="c", max=0.3)])[0] == "fail"
    assert evaluate(m, [c(metric="d", max=0.5)])[0] == "fail"          # a null entry fails
    assert evaluate(m, [c(metric="e", max=0.5)])[0] == "pass"          # no setpoint change
    assert evaluate(m, [c(metric="f", equals="passive")])[0] == "pass"
    assert evaluate(m, [c(metric="f", equals="not passive")])[0] == "fail"
    assert evaluate(m, [c(metric="f", max=1.0)])[0] == "fail"          # a string has no bound
    v, rows = evaluate({**m, "status": "failed"}, [c(metric="a", max=1.0)])
    assert v == "fail" and rows[0]["metric"] == "status" and rows[1]["passed"] is True
    row = evaluate(m, [c(metric="a", max=0.5, why="w")])[1][0]
    assert row == {"metric": "a", "value": 1.0, "min": None, "max": 0.5, "equals": None,
                   "why": "w", "passed": False, "margin": -1.0}


def test_run_margin_is_the_worst_criterions_and_a_failure_without_number_counts_minus_one():
    m = {"a": 1.0, "b": None, "c": [0.1, 0.4], "f": "passive"}
    c = lambda **kw: CriterionSpec(**kw)  # noqa: E731
    _, rows = evaluate(m, [c(metric="a", max=2.0), c(metric="c", min=0.05)])
    assert [r["margin"] for r in rows] == [0.5, 1.0]             # (2 - 1) / 2; (0.1 - 0.05) / 0.05
    assert run_margin(rows) == 0.5
    _, rows = evaluate(m, [c(metric="a", max=2.0), c(metric="f", equals="passive")])
    assert rows[1]["margin"] is None and run_margin(rows) == 0.5     # an equals that holds: no say
    _, rows = evaluate(m, [c(metric="a", max=2.0), c(metric="f", equals="active")])
    assert run_margin(rows) == UNMEASURED_MARGIN
    _, rows = evaluate(m, [c(metric="a", max=2.0), c(metric="b", max=1.0)])     # null: fails
    assert run_margin(rows) == UNMEASURED_MARGIN
    _, rows = evaluate(m, [c(metric="a", max=0.8)])
    assert run_margin(rows) == (0.8 - 1.0) / 0.8 < 0
    assert run_margin(None) is None and run_margin([]) is None


def test_run_fails_its_criteria_exit_3_and_passes_when_met(tmp_path, capsys):
    """case2, shortened: a criterion built to fail (RMS force error <= 1 uN) gives exit 3 and
    verdict fail; the same run with the criterion met exits 0 with verdict pass."""
    def run(out, crit, *extra):
        code = main(["run", "case2", "--stop-time", "3", "--out", str(tmp_path / out), "-q",
                     "--set", f"criteria={crit}", *extra])
        return code, json.loads((tmp_path / out / "metrics.json").read_text())

    code, m = run("fail", "[{metric: force_rms_error_N, max: 1.0e-6}]")
    assert code == 3
    assert m["status"] == "ok" and m["verdict"] == "fail"
    (row,) = m["criteria"]
    assert row["metric"] == "force_rms_error_N" and row["max"] == 1e-6 and row["passed"] is False
    assert row["value"] == pytest.approx(m["force_rms_error_N"]) and row["value"] > 0.01
    out = capsys.readouterr().out
    assert "verdict: FAIL (0/1 criteria)" in out and "force_rms_error_N" in out
    html = (tmp_path / "fail" / "report.html").read_text()
    assert 'id="verdict-banner" data-verdict="fail"' in html
    assert 'data-passed="false"' in html and "force_rms_error_N" in html

    code, m = run("pass", "[{metric: force_rms_error_N, max: 1.0}]")
    assert code == 0 and m["verdict"] == "pass" and m["criteria"][0]["passed"] is True
    assert 'data-verdict="pass"' in (tmp_path / "pass" / "report.html").read_text()

    code, m = run("skip", "[{metric: force_rms_error_N, max: 1.0e-6}]", "--no-criteria")
    assert code == 0 and m["verdict"] is None and m["criteria"] is None
    assert "verdict-banner" not in (tmp_path / "skip" / "report.html").read_text()


def test_run_without_criteria_has_null_verdict(tmp_path):
    p = _scenario(tmp_path, TRIVIAL.split("criteria:")[0])
    assert main(["run", str(p), "--out", str(tmp_path / "r"), "-q"]) == 0
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert m["verdict"] is None and m["criteria"] is None


@pytest.mark.parametrize("report", [True, False])
def test_sweep_records_the_verdict_per_run(tmp_path, report):
    """0.05 s at 0.01 s is 5 steps (fails 'steps >= 10'), 0.2 s is 20 (passes); the failing run
    exits 3 (through ``cosim run`` or the sweep's own child) and stays status ok."""
    from cosim.sweeps import run_sweep

    out = tmp_path / "sw"
    run_sweep(str(_scenario(tmp_path)), ["experiment.stop_time=0.05,0.2"], out=out, workers=1,
                report=report, html=False)
    rows = {r["experiment.stop_time"]: r for r in pq.read_table(out / "sweep.parquet").to_pylist()}
    assert rows[0.05]["verdict"] == "fail" and rows[0.05]["exit_code"] == 3
    assert rows[0.05]["status"] == "ok" and rows[0.05]["error"] is None
    assert rows[0.2]["verdict"] == "pass" and rows[0.2]["exit_code"] == 0
    assert json.loads(rows[0.05]["criteria"])[0]["value"] == 5

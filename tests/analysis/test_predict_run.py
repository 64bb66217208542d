"""`cosim run` with the installed analysis predictor (entry point cosim.predictors:stability):
short runs record the prediction, an unstable configuration is warned about, others are not."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.support import ROOT, TWO_MASS


def _run(tmp_path, scenario, *args):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "cosim.cli", "run", scenario, "-q", "--stop-time", "0.05",
                        "--no-criteria", "--out", str(out), *args],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return p, json.loads((out / "metrics.json").read_text()), (out / "report.html").read_text()


@pytest.mark.parametrize("scenario", ["case2", "liver-scan"])
def test_a_short_run_of_a_named_scenario_records_and_prints_its_prediction(tmp_path, scenario):
    p, m, html = _run(tmp_path, scenario)
    pred = m["prediction"]
    assert pred["applicable"] is True and pred["predictor"] == "stability" and pred["stable"] is True
    assert pred["spectral_radius"] < 1 and pred["master"] == m["master"]
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("predicted:")]
    assert lines == [f"predicted: {pred['summary']}"]
    assert "warning" not in p.stderr
    assert 'id="prediction"' in html


def test_an_unstable_configuration_is_warned_about_recorded_and_still_run(tmp_path):
    p, m, _ = _run(tmp_path, "case2", "--set", "components.controller.parameters.adapt.K_r=5")
    assert m["status"] == "ok" and m["steps"] == 50
    assert m["prediction"]["stable"] is False and m["prediction"]["spectral_radius"] >= 1
    assert m["prediction"]["gain_margin"] < 1
    warnings = [ln for ln in p.stderr.splitlines() if ln.startswith("warning: predicted UNSTABLE")]
    assert len(warnings) == 1


def test_a_system_the_analysis_does_not_model_gets_no_line_and_no_prediction_skips_it(tmp_path):
    p, m, _ = _run(tmp_path, TWO_MASS)
    assert m["prediction"]["applicable"] is False and "mass1, spring" in m["prediction"]["reason"]
    assert "predicted" not in p.stdout and "warning" not in p.stderr
    p, m, _ = _run(tmp_path, "case2", "--no-prediction")
    assert "prediction" not in m and "predicted" not in p.stdout

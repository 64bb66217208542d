"""The prediction hook (cosim.prediction): predictors found through the entry-point group, asked
before the master starts, their answer validated, recorded, warned about; never failing a run."""
from __future__ import annotations

import json
import math

import pytest

import cosim
from cosim import prediction as P
from cosim.report.prediction import observed_verdict, panel
from tests.support import TWO_MASS

STABLE = {"applicable": True, "stable": True, "spectral_radius": 0.5, "summary": "fake: stable",
          "gain_margin": 3.0, "critical_K_r_m_per_Ns": 1.0, "K_r_margin": 2.0}
UNSTABLE = {"applicable": True, "stable": False, "spectral_radius": 1.5, "summary": "fake: unstable",
            "gain_margin": 0.5}


def _install(monkeypatch, *answers, calls=None):
    """Predictors named p0, p1, ... answering ``answers`` (a callable is called as the predictor)."""
    def make(a):
        def fn(data, file):
            if calls is not None:
                calls.append((data, file))
            return a(data, file) if callable(a) else a
        return lambda: fn

    monkeypatch.setattr(P, "predictors", lambda: [(f"p{i}", make(a)) for i, a in enumerate(answers)])


def _run(**kw):
    return cosim.run(TWO_MASS, stop_time=0.02, criteria=False, **kw)


def test_the_answer_is_recorded_with_the_predictor_name_and_no_warning(monkeypatch, capsys):
    calls = []
    _install(monkeypatch, STABLE, calls=calls)
    r = _run()
    assert r.metrics["prediction"] == {**STABLE, "predictor": "p0"}
    data, file = calls[0]
    assert data["experiment"]["stop_time"] == 0.02          # the resolved scenario, overrides applied
    assert file.endswith("two-mass.yaml")
    assert "warning" not in capsys.readouterr().err


def test_an_unstable_prediction_warns_and_the_run_still_proceeds(monkeypatch, capsys):
    _install(monkeypatch, UNSTABLE)
    r = _run()
    err = capsys.readouterr().err
    assert "warning: predicted UNSTABLE (fake: unstable)" in err and len(err.strip().splitlines()) == 1
    assert r.status == "ok" and r.metrics["prediction"]["stable"] is False


def test_the_prediction_is_made_before_the_master_starts(monkeypatch):
    order = []
    _install(monkeypatch, STABLE)
    _run(on_prediction=lambda p: order.append(("prediction", p["summary"])),
         on_start=lambda m: order.append(("start", None)))
    assert order == [("prediction", "fake: stable"), ("start", None)]


def test_no_prediction_leaves_the_key_out_and_asks_no_predictor(monkeypatch):
    calls = []
    _install(monkeypatch, STABLE, calls=calls)
    r = _run(prediction=False)
    assert "prediction" not in r.metrics and calls == []


def test_a_raising_predictor_warns_in_one_line_and_does_not_fail_the_run(monkeypatch, capsys):
    def boom(data, file):
        raise ZeroDivisionError("division by zero\nsecond line")
    _install(monkeypatch, boom)
    r = _run()
    err = capsys.readouterr().err
    assert r.status == "ok"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines == ["warning: prediction p0 failed (ZeroDivisionError: division by zero); the run goes on without it"]
    assert r.metrics["prediction"] == {"applicable": False, "reason": "p0 failed: ZeroDivisionError: division by zero"}


@pytest.mark.parametrize("bad", [
    [1, 2], {"stable": True}, {"applicable": "yes"}, {"applicable": False},
    {**STABLE, "spectral_radius": math.nan}, {**STABLE, "spectral_radius": -1.0},
    {**STABLE, "stable": None}, {**STABLE, "summary": "two\nlines"}, {**STABLE, "extra": object()},
    {**STABLE, "extra": {1: 2}},
])
def test_answers_of_another_shape_are_rejected(bad):
    with pytest.raises(P.PredictionError):
        P.validate(bad, "p0")


def test_a_wrong_shape_counts_as_not_applicable_and_the_next_predictor_is_asked(monkeypatch, capsys):
    _install(monkeypatch, {"applicable": True}, {"applicable": False, "reason": "not mine"}, STABLE)
    r = _run()
    assert r.metrics["prediction"]["predictor"] == "p2"
    assert "warning: prediction p0 failed (PredictionError: p0: 'stable' must be true or false)" \
        in capsys.readouterr().err


def test_not_applicable_answers_are_joined_and_printed_nowhere(monkeypatch, capsys):
    _install(monkeypatch, {"applicable": False, "reason": "no tissue"}, {"applicable": False, "reason": "no robot"})
    r = _run(on_prediction=lambda p: print(P.line(p)))
    assert r.metrics["prediction"] == {"applicable": False, "reason": "p0: no tissue; p1: no robot"}
    out = capsys.readouterr()
    assert out.out.strip() == "None" and "warning" not in out.err


def test_without_predictors_the_prediction_is_not_applicable(monkeypatch):
    monkeypatch.setattr(P, "predictors", lambda: [])
    assert _run().metrics["prediction"] == {"applicable": False,
                                           "reason": "no predictor installed (entry-point group cosim.predictors)"}


def test_the_cli_prints_the_line_and_records_it_in_the_run_folder(monkeypatch, tmp_path, capsys):
    from typer.testing import CliRunner

    from cosim.cli import app

    _install(monkeypatch, STABLE)
    res = CliRunner().invoke(app, ["run", TWO_MASS, "--stop-time", "0.02", "--no-criteria", "-q",
                                   "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "predicted: fake: stable" in res.output
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["prediction"]["predictor"] == "p0"
    html = (tmp_path / "r" / "report.html").read_text()
    assert 'id="prediction"' in html and "0.5" in html.split('id="prediction"')[1].split("</section>")[0]
    assert '<td class="key">prediction</td>' not in html        # its own panel, not a metrics row
    res = CliRunner().invoke(app, ["run", TWO_MASS, "--stop-time", "0.02", "--no-criteria", "-q",
                                   "--no-prediction", "--out", str(tmp_path / "n")])
    assert res.exit_code == 0 and "predicted" not in res.output
    assert "prediction" not in json.loads((tmp_path / "n" / "metrics.json").read_text())
    assert 'id="prediction"' not in (tmp_path / "n" / "report.html").read_text()


# -- the report's panel ------------------------------------------------------------------------
OSC = {"force_error_oscillation_amplitude_N": 2.0, "force_error_sign_change_rate_Hz": 40.0}
CALM = {"force_error_oscillation_amplitude_N": 0.05, "force_error_sign_change_rate_Hz": 0.5}
#: an unstable loop chattering at the surface: barely touching, the error large but neither ringing
#: nor crossing zero (case 2 at K_r = 5 m/(N s))
CHATTER = {"force_error_oscillation_amplitude_N": 0.08, "force_error_sign_change_rate_Hz": 0.0,
           "force_rms_error_N": 4.9}


def test_observed_verdict_uses_the_scenario_thresholds_else_the_defaults():
    assert observed_verdict(CALM)[0] == "no sustained oscillation"
    assert observed_verdict(OSC)[0] == "oscillates"
    tight = {"criteria": [{"metric": "force_error_oscillation_amplitude_N", "max": 0.01}]}
    verdict, why = observed_verdict(CALM, tight)
    assert verdict == "oscillates" and why == ["force_error_oscillation_amplitude_N = 0.05 > 0.01"]
    assert observed_verdict({"force_error_oscillation_amplitude_N": None})[0] is None
    assert observed_verdict(CHATTER) == ("does not hold the force", ["force_rms_error_N = 4.9 > 1"])
    assert observed_verdict({**CHATTER, "force_rms_error_N": 0.3})[0] == "no sustained oscillation"
    loose = {"criteria": [{"metric": "force_rms_error_N", "max": 6.0}]}
    assert observed_verdict(CHATTER, loose)[0] == "no sustained oscillation"


@pytest.mark.parametrize("pred, obs, agree, note", [
    (STABLE, CALM, True, None),
    (UNSTABLE, OSC, True, None),
    (STABLE, OSC, False, "predicted stable, but the run oscillates"),
    (UNSTABLE, CALM, False, "predicted unstable, but the run shows no sustained oscillation"),
    (STABLE, {}, None, None),
    (UNSTABLE, CHATTER, True, None),
    (STABLE, CHATTER, False, "predicted stable, but the run does not hold the force"),
])
def test_the_panel_notes_when_predicted_and_observed_disagree(pred, obs, agree, note):
    p = panel({"prediction": pred, **obs})
    assert p["agree"] is agree
    assert (p["note"] is None) if note is None else p["note"].startswith(note)
    assert dict(p["predicted"])["verdict"] == ("stable" if pred["stable"] else "unstable")
    assert dict(p["observed"])["acceptance criteria"] == "not judged"


def test_the_observed_column_carries_the_run_s_own_verdict():
    assert dict(panel({"prediction": STABLE, "verdict": "fail", **OSC})["observed"])["acceptance criteria"] == "fail"


def test_the_panel_is_absent_without_a_prediction_and_says_why_when_not_applicable():
    assert panel({}) is None
    p = panel({"prediction": {"applicable": False, "reason": "no tissue"}, **OSC})
    assert p["applicable"] is False and p["reason"] == "no tissue" and p["note"] is None


def test_a_run_without_an_applicable_prediction_says_why_at_verbose_only(monkeypatch, tmp_path):
    from typer.testing import CliRunner

    from cosim.cli import app

    _install(monkeypatch, {"applicable": False, "reason": "no tissue"})
    args = ["run", TWO_MASS, "--stop-time", "0.02", "--no-criteria", "-q", "--out", str(tmp_path / "r")]
    import logging

    from cosim.cli import conventions

    root, state = logging.getLogger(), dict(conventions._STATE)
    level, handlers = root.level, list(root.handlers)
    try:
        quiet = CliRunner().invoke(app, args)
        loud = CliRunner().invoke(app, ["-v", *args])
    finally:       # -v sets the process's root log level; the next tests expect it as it was
        root.setLevel(level)
        root.handlers[:] = handlers
        conventions._STATE.clear()
        conventions._STATE.update(state)
    assert quiet.exit_code == loud.exit_code == 0
    assert "no prediction" not in quiet.output and "predicted" not in quiet.output
    assert "no prediction: p0: no tissue" in loud.output

"""CLI conventions: --version, -h, --log-level/-v, --use with --controller as deprecated alias,
`cosim run` closing with status/verdict and the report's path, default output under reports/."""
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.cli import main
from cosim.cli.conventions import component_source, configure_logging, run_summary, verbosity
from cosim.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
TWO_MASS = ROOT / "examples" / "two-mass.yaml"


def test_version_and_short_help(capsys):
    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("cosim-tissue 0.1.0") and "(git " in out
    assert main(["-h"]) == 0
    assert "--log-level" in capsys.readouterr().out
    assert main(["run", "-h"]) == 0
    out = capsys.readouterr().out
    assert "--use" in out and "--controller" not in out     # the alias is hidden


def test_log_level_and_verbose():
    configure_logging("warning", 0)
    assert verbosity() == 30
    configure_logging("warning", 1)
    assert verbosity() == 20
    configure_logging("error", 5)
    assert verbosity() == 10
    with pytest.raises(InputError, match="--log-level"):
        configure_logging("loud", 0)
    configure_logging("warning", 0)


def test_bad_log_level_exits_2(capsys):
    assert main(["--log-level", "loud", "list"]) == 2
    assert "--log-level" in capsys.readouterr().err


def test_use_and_deprecated_controller(capsys):
    assert component_source("fmu", None) == "fmu"
    assert component_source(None, None) is None
    assert capsys.readouterr().err == ""
    assert component_source(None, "python") == "block"
    assert "deprecated" in capsys.readouterr().err
    assert component_source("fmu", "fmu") == "fmu"
    with pytest.raises(InputError, match="contradict"):
        component_source("block", "fmu")
    with pytest.raises(InputError, match="--use"):
        component_source("python", None)


def test_run_ends_with_status_and_report_path(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(TWO_MASS), "--stop-time", "0.05", "-q", "--use", "block", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert "sim s / wall s" in lines[-3]
    assert lines[-2] == "status: ok, verdict: none (no acceptance criteria)"
    assert lines[-1] == f"report: {out / 'report.html'}" and (out / "report.html").is_file()
    # a deprecated alias has the same effect and says so
    assert main(["run", str(TWO_MASS), "--stop-time", "0.05", "-q", "--controller", "python",
                 "--out", str(tmp_path / "alias")]) == 0
    assert "--controller is deprecated; use --use block" in capsys.readouterr().err


def test_run_summary_reads_a_verdict(tmp_path):
    (tmp_path / "metrics.json").write_text('{"verdict": "fail"}')
    assert run_summary(tmp_path, "ok") == ["status: ok, verdict: fail", "report: (not written)"]


def test_run_without_out_writes_reports_name(tmp_path):
    p = subprocess.run([sys.executable, "-m", "cosim", "run", str(TWO_MASS), "--stop-time", "0.02", "-q"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "reports" / "two-mass" / "results.parquet").is_file()
    assert p.stdout.strip().endswith("report: " + str(Path("reports") / "two-mass" / "report.html"))

"""A synthetic report in headless Chromium: no console errors, every plot rendered, a screenshot.

Needs Chromium (Debian: ``apt-get update && apt-get install -y chromium``); skipped otherwise.
"""
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.report import write_comparison, write_report
from tests.support.browser_check import check, find_chromium
from cosim.report.html import count_plot_divs
from tests.support.synthetic import make_run

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = find_chromium()
pytestmark = [pytest.mark.browser, pytest.mark.skipif(
    CHROMIUM is None,
    reason="chromium not installed (apt-get update && apt-get install -y chromium)")]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    d = make_run(tmp_path_factory.mktemp("browser") / "run", duration_s=15.0,
                 setpoints=((0, 5.0), (5, 9.0), (10, 13.0)))
    return write_report(d)


def test_report_renders_without_console_errors(report, tmp_path):
    shot = tmp_path / "report.png"
    res = check(report, shot)
    assert res.ok, res.summary()
    n = count_plot_divs(report.read_text(encoding="utf-8"))
    assert res.plots == n and res.rendered == n and n >= 5
    assert res.main_svgs >= n
    assert res.screenshot == shot.resolve() and shot.stat().st_size > 10_000


def test_comparison_renders(report, tmp_path):
    b = make_run(tmp_path / "b", duration_s=6.0, setpoints=((0, 3.0),))
    out = write_comparison([report.parent, b], tmp_path / "cmp.html")
    res = check(out)
    assert res.ok, res.summary()
    assert res.rendered == res.plots >= 2


def test_check_detects_script_errors(tmp_path):
    bad = tmp_path / "bad.html"
    bad.write_text('<html><body><div class="plotly-graph-div"></div>'
                   '<script>console.error("boom"); undefinedFunction();</script></body></html>')
    res = check(bad)
    assert not res.ok
    assert any("Uncaught" in e for e in res.console_errors), res.summary()
    assert res.rendered == 0


def test_script_entry_point(report):
    p = subprocess.run([sys.executable, str(ROOT / "tests" / "support" / "browser_check.py"), str(report)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout.startswith("OK ")

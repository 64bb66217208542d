"""Names from a scenario (metrics.* keys) and from a shared run folder's resolved.yaml reach the
report escaped: no element or script of theirs survives into report.html."""
from __future__ import annotations

from pathlib import Path

import yaml

from cosim.cli import main
from tests.support import TWO_MASS

EVIL = '<script>alert(1)</script><img src=x onerror=alert(2)>'


def test_metrics_signal_names_are_escaped_in_the_report(tmp_path):
    d = yaml.safe_load(Path(TWO_MASS).read_text())
    d["metrics"] = {"force_measured": EVIL, "po_energy": f"x{EVIL}"}
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--stop-time", "0.02", "-q"]) == 0
    html = (out / "report.html").read_text()
    assert "not shown: missing column(s) <code>&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<script>alert(1)" not in html and "<img src=x" not in html

    # the same through `cosim report` on a folder whose resolved.yaml was edited by someone else
    sc = yaml.safe_load((out / "resolved.yaml").read_text())
    sc["metrics"] = {"force_measured": EVIL.replace("alert(1)", "alert(3)")}
    (out / "resolved.yaml").write_text(yaml.safe_dump(sc))
    assert main(["report", str(out)]) == 0
    html = (out / "report.html").read_text()
    assert "&lt;script&gt;alert(3)" in html and "<script>alert(3)" not in html


def test_plain_text_notes_are_escaped_once(tmp_path):
    from markupsafe import Markup

    from cosim.report.plots import _missing

    note = _missing("a<b", "c")
    assert isinstance(note, Markup)
    assert str(note) == "not shown: missing column(s) <code>a&lt;b</code>, <code>c</code>"

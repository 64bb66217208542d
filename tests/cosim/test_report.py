"""Reports from synthetic run folders (cosim.report), and ``cosim report`` through subprocess."""
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from cosim.errors import InputError
from cosim.report import load_run, write_comparison, write_report
from cosim.report.bundle import plotly_script
from cosim.report.figure import MAX_POINTS, values
from cosim.report.html import count_plot_divs
from cosim.report.key_plots import KEY_PLOTS
from cosim.report.plots import DETAIL_PLOTS, decimate
from tests.support.synthetic import make_run

SECTIONS = [k.id for k in KEY_PLOTS] + [d[0] for d in DETAIL_PLOTS]

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    return {
        "ok": make_run(base / "ok", duration_s=12.0, setpoints=((0, 5.0), (6, 9.0))),
        "failed": make_run(base / "failed", duration_s=12.0, status="failed", fail_at_s=7.5,
                           fail_component="plant"),
        "bare": make_run(base / "bare", duration_s=4.0, write_metrics=False, write_extras=False,
                         drop=("controller.blf", "controller.po", "controller.robot", "plant.probe",
                               "controller.ds")),
    }


def _html(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def test_report_has_every_plot_parameters_and_metrics(runs):
    out = write_report(runs["ok"])
    assert out == runs["ok"] / "report.html"
    h = _html(out)
    drawn = [k for k in SECTIONS if f'id="plot-{k}"' in h]
    for key in SECTIONS:
        assert f'<section id="{key}">' in h, key
    missing = set(SECTIONS) - set(drawn)          # the synthetic run records no joint positions
    assert missing == {"joint-position"}, missing
    assert count_plot_divs(h) == len(drawn)
    # the verdict and the key plots come before every table
    first_table = h.index('<section id="prediction"') if 'id="prediction"' in h else h.index('id="summary"')
    assert h.index('id="status-banner"') < h.index('id="plot-force"') < h.index('id="plot-limits"') \
        < h.index('id="plot-energy"') < h.index('id="plot-probe-path"') < h.index('id="details"') < first_table
    assert 'id="status-banner" data-status="ok"' in h
    for word in ("adapt.K_r", "blf.gamma[1]", "tissue.stiffness", "force_rms_error_N",
                 "force_settle_time_s", "po_energy_J", "rejected_steps",
                 "{00000000-0000-0000-0000-000000000001}", "git_commit"):
        assert word in h, word
    assert "body surface" in h  # surface.json drawn
    assert re.search(r"first contact \(\|F\| &gt; 0\.1 N\) at t = 1\.0\d* s; force metrics over t ≥ 2\.0\d* s", h)
    assert "±1 N" in h
    assert "results.parquet" in h and "cosim plot " in h      # where the full data is, and how


def test_report_is_self_contained_offline(runs):
    h = _html(write_report(runs["ok"]))
    assert not re.search(r"<script[^>]+src=", h, re.I)
    assert not re.search(r"<link[^>]+href=[\"']https?:", h, re.I)
    js = str(plotly_script("basic"))
    assert h.count(js) == 1 and h.count('id="cosim-plotly"') == 1      # plotly.js embedded once
    assert "cdn.plot.ly" not in h.replace(js, "")


def test_failed_run_banner_names_time_and_component(runs):
    h = _html(write_report(runs["failed"]))
    assert 'data-status="failed"' in h
    m = re.search(r'id="status-banner"[^>]*>([^<]*)<', h)
    assert m and "FAILED" in m.group(1)
    assert "t = 7.5 s" in m.group(1) and "component plant" in m.group(1)
    assert "solver did not converge" in m.group(1)


def test_missing_columns_and_files_are_noted_not_fatal(runs):
    h = _html(write_report(runs["bare"]))
    assert 'id="plot-force"' in h
    assert 'id="plot-passivity"' not in h and 'id="plot-probe-path"' not in h
    assert "not shown: missing column(s)" in h
    assert "metrics.json not recorded; computed from the results" in h
    assert "resolved scenario not recorded" in h and "provenance not recorded" in h
    assert "stats.json not recorded" in h
    assert 'data-status="unknown"' in h


def test_values_are_html_escaped(tmp_path):
    import yaml
    d = make_run(tmp_path / "esc", duration_s=2.0)
    sc = yaml.safe_load((d / "resolved.yaml").read_text())
    sc["description"] = "<script>alert(1)</script>"
    (d / "resolved.yaml").write_text(yaml.safe_dump(sc))
    h = _html(write_report(d))
    assert "<script>alert(1)</script>" not in h and "&lt;script&gt;alert(1)" in h


def test_empty_results_only_time(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq
    pq.write_table(pa.table({"time": np.arange(10) * 0.1}), tmp_path / "results.parquet")
    h = _html(write_report(tmp_path))
    assert count_plot_divs(h) == 0
    assert h.count("not shown: missing column(s)") == len(SECTIONS) - 1
    assert "no other recorded signals" in h


def test_load_run_errors_name_the_path(tmp_path):
    with pytest.raises(InputError, match=str(tmp_path / "nope")):
        load_run(tmp_path / "nope")
    with pytest.raises(InputError, match="results.parquet"):
        load_run(tmp_path)
    (tmp_path / "results.parquet").write_text("not parquet")
    with pytest.raises(InputError, match="cannot read parquet"):
        load_run(tmp_path)


def test_master_style_stats_from_parquet_metadata(tmp_path):
    """The master writes flat failure keys and also stores stats in the parquet metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    stats = {"status": "failed", "master": "jacobi", "steps": 9, "failed_time_s": 0.9,
             "failed_component": "controller", "reason": "doStep returned error"}
    tab = pa.table({"time": np.arange(10) * 0.1}).replace_schema_metadata({"cosim.stats": json.dumps(stats)})
    pq.write_table(tab, tmp_path / "results.parquet")
    h = _html(write_report(tmp_path))
    assert "FAILED at t = 0.9 s in component controller: doStep returned error" in h


def test_comparison_report(runs, tmp_path):
    out = write_comparison([runs["ok"], runs["failed"], runs["bare"]], tmp_path / "cmp.html",
                           labels=["F_d=5", "failed", "bare"])
    h = _html(out)
    assert 'id="plot-cmp-force"' in h and 'id="plot-cmp-path"' in h
    assert "<th>F_d=5</th><th>failed</th><th>bare</th>" in h
    row = re.search(r'<td class="key">force_rms_error_N</td><td>N</td>((?:<td class="num">[^<]*</td>)+)', h)
    assert row and row.group(1).count("<td") == 3
    assert "fail_component" not in h and 'data-status="failed"' not in h  # runs table uses classes
    assert "banner failed" in h
    assert not re.search(r"<script[^>]+src=", h, re.I)
    with pytest.raises(InputError, match="labels"):
        write_comparison([runs["ok"], runs["bare"]], tmp_path / "x.html", labels=["one"])


def test_comparison_lists_differing_parameters(tmp_path):
    a = make_run(tmp_path / "a", duration_s=3.0, setpoints=((0, 3.0),))
    b = make_run(tmp_path / "b", duration_s=3.0, setpoints=((0, 7.0),))
    h = _html(write_comparison([a, b], tmp_path / "c.html"))
    assert "force.setpoints" in h and "<th>a</th><th>b</th>" in h


def test_surface_from_tissue_parameters(tmp_path):
    import yaml
    d = make_run(tmp_path / "abd", duration_s=3.0)
    (d / "surface.json").unlink()
    sc = yaml.safe_load((d / "resolved.yaml").read_text())
    sc["components"]["plant"]["parameters"].update({"tissue.environment": "abdomen",
                                                    "tissue.abdomen_center[1]": 0.5,
                                                    "tissue.abdomen_center[2]": 0.0,
                                                    "tissue.abdomen_center[3]": -0.2,
                                                    "tissue.abdomen_radius": 0.25})
    (d / "resolved.yaml").write_text(yaml.safe_dump(sc))
    run = load_run(d)
    assert run.surface_source == "tissue parameters (abdomen)"
    assert max(run.surface["z"]) == pytest.approx(0.05)
    assert "body surface from tissue parameters (abdomen)" in _html(write_report(d))


def test_surface_sources():
    from cosim.report.surface import find_surface
    s, src = find_surface({"x": [0, 1], "z": [0, 0]}, {"report": {"surface": {"x": [0], "y": [1]}}})
    assert src == "surface.json" and s["z"] == [0.0, 0.0]
    s, src = find_surface(None, {"report": {"surface": {"x": [0, 1], "y": [1, 2]}}})
    assert src == "scenario report.surface"
    s, src = find_surface(None, {"p": {"tissue.environment": "irregular"}})
    assert set(s) == {"x", "y"} and max(s["x"]) == pytest.approx(0.27)
    s, src = find_surface(None, {"p": {"tissue.environment": "flat", "tissue.surface_height": 0.1}})
    assert s["z"] == [0.1, 0.1]
    assert find_surface(None, {}) == (None, "not recorded")


def test_decimation_long_series_in_report(tmp_path):
    from cosim.report import plots
    from cosim.report.key_plots import force_against_desired
    d = make_run(tmp_path / "long", duration_s=30.0, h=5e-4)  # 60001 rows
    run = load_run(d)
    n = 0
    for key, _, fn in [(k.id, k.title, k.build) for k in KEY_PLOTS] + list(plots.DETAIL_PLOTS):
        fig, _ = fn(run)
        for tr in (fig.data if fig is not None else []):
            if tr.get("mode") == "lines" and "dx" in tr or len(values(tr, "y")) > 1500:
                assert len(values(tr, "y")) <= MAX_POINTS, (key, tr["name"])
            n += 1
    assert n > 20
    fig, _ = force_against_desired(run)
    err = run.columns["plant.contact.force_normal"] - run.columns["controller.force.desired_normal"]
    tr = next(t for t in fig.data if t["name"].startswith("F_e −"))
    y = values(tr)
    assert float(np.nanmin(y)) == pytest.approx(err.min(), rel=1e-6)  # the transient peak survives
    assert float(np.nanmax(y)) == pytest.approx(err.max(), rel=1e-6)
    assert len(y) <= MAX_POINTS and "x" not in tr        # a uniform grid sends no time array
    t = values(tr, "x")
    assert t[0] >= 0 and t[-1] <= 30.0
    h = _html(write_report(d))
    assert len(h) < 2_000_000


def test_envelope_keeps_each_columns_extremes_in_order():
    """A one-sample spike survives the envelope, at its own column, on a uniform and on a
    non-uniform time grid; a short series is drawn as it is."""
    from cosim.report.figure import envelope

    t = np.arange(100_001) * 1e-3
    y = np.sin(t)
    y[54_321] = 9.0
    y[12_345] = -9.0
    e = envelope(t, y, 1000)
    yy = values(e)
    assert len(yy) == 2000 and yy.max() == 9.0 and yy.min() == -9.0
    x = e["x0"] + e["dx"] * np.arange(len(yy))
    assert abs(x[np.argmax(yy)] - 54.321) < 100.0 / 1000 and abs(x[np.argmin(yy)] - 12.345) < 0.1
    t2 = np.sort(np.random.default_rng(0).uniform(0, 100, 100_001))
    e2 = envelope(t2, y, 1000)
    assert "x" in e2 and values(e2).max() == 9.0 and values(e2).min() == -9.0
    assert np.all(np.diff(values(e2, "x")) >= 0)
    short = envelope(t[:50], y[:50])
    assert np.allclose(values(short), y[:50].astype(np.float32)) and len(values(short, "x")) == 50


def test_provenance_record(tmp_path):
    import zipfile
    from cosim.results.provenance import collect, fmu_info, write_provenance
    fmu = tmp_path / "m.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", '<fmiModelDescription fmiVersion="2.0" modelName="m" '
                   'guid="{abc}" generationTool="pythonfmu"/>')
    info = fmu_info(fmu)
    assert info["guid"] == "{abc}" and info["fmi_version"] == "2.0" and len(info["sha256"]) == 64
    assert fmu_info(tmp_path / "none.fmu")["guid"] is None
    p = collect({"plant": fmu})
    assert p["packages"]["numpy"] == np.__version__ and p["fmus"]["plant"]["guid"] == "{abc}"
    d = make_run(tmp_path / "run", duration_s=2.0)
    write_provenance(d, {"plant": fmu}, ["cosim", "run", "x"])
    h = _html(write_report(d))
    assert "fmus.plant.guid" in h and "{abc}" in h and "packages.exudyn" in h


def test_a_block_that_names_no_sources_leaves_the_scenario_the_only_source(tmp_path):
    """Block.parameter_sources names none by default: provenance.json's parameters stay empty and
    every row of the parameter table says scenario (the sensor's datasheet rows:
    tests/plant/test_sensor_model.py)."""
    import json

    import cosim
    from tests.support import ROOT

    cosim.run(str(ROOT / "examples" / "two-mass.yaml"), stop_time=0.01, check=False, out=tmp_path / "r")
    assert json.loads((tmp_path / "r" / "provenance.json").read_text())["parameters"] == {}
    h = (tmp_path / "r" / "report.html").read_text().split('id="parameters"')[1].split("</section>")[0]
    assert 'data-source="scenario"' in h and 'data-source="component"' not in h
    assert "mass1.parameters.m</td>" in h


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 30000), st.integers(10, 3000), st.integers(0, 2**31 - 1))
def test_decimate_keeps_extremes_and_order(n, max_points, seed):
    rng = np.random.default_rng(seed)
    x = np.arange(n, dtype=float)
    y = rng.normal(size=n)
    xd, yd = decimate(x, y, max_points)
    assert len(xd) <= max(max_points, 2)
    assert np.all(np.diff(xd) > 0)
    assert xd[0] == 0 and xd[-1] == n - 1
    assert yd.max() == y.max() and yd.min() == y.min()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "cosim.cli", "report", *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


def test_cli_report_single_and_comparison(runs, tmp_path):
    (runs["ok"] / "report.html").unlink(missing_ok=True)
    p = _cli(runs["ok"])
    assert p.returncode == 0, p.stderr
    assert (runs["ok"] / "report.html").is_file()
    assert p.stdout.strip().endswith("report.html")
    out = tmp_path / "cmp.html"
    p = _cli(runs["ok"], runs["failed"], "--out", out, "--label", "a", "--label", "b")
    assert p.returncode == 0, p.stderr
    assert "<th>a</th><th>b</th>" in _html(out)


def test_cli_report_missing_folder_exit_2(tmp_path):
    p = _cli(tmp_path / "missing-run")
    assert p.returncode == 2
    assert str(tmp_path / "missing-run") in p.stderr and "Traceback" not in p.stderr
    p = _cli(tmp_path)
    assert p.returncode == 2 and "results.parquet" in p.stderr

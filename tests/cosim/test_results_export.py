"""`cosim export DIR --format csv|mat`, `cosim vars`, `cosim plot`: results in other tools' formats,
read back by FMPy's CSV reader and scipy.io.loadmat, values identical to results.parquet."""
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import scipy.io

from cosim.cli import main
from cosim.results.export import read_mat

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "run"
    assert main(["run", str(ROOT / "examples" / "two-mass.yaml"), "--stop-time", "0.2", "-q",
                 "--out", str(out)]) == 0
    return out


def _parquet(run):
    return pq.read_table(run / "results.parquet").to_pydict()


def test_csv_in_fmpy_layout_with_units_beside(run, tmp_path, capsys):
    from fmpy.util import read_csv

    out = tmp_path / "r.csv"
    assert main(["export", str(run), "--format", "csv", "--vars", "mass1.*,spring.F", "--out", str(out)]) == 0
    assert capsys.readouterr().out.split() == [str(out), str(tmp_path / "r.units.csv")]
    assert out.read_text().splitlines()[0] == '"time","mass1.F","mass1.x","mass1.v","spring.F"'
    r = read_csv(out)
    ref = _parquet(run)
    assert len(r) == 201
    for n in r.dtype.names:
        assert np.array_equal(r[n], np.asarray(ref[n])), n     # full precision: bit for bit
    units = (tmp_path / "r.units.csv").read_text().splitlines()
    assert units[0] == '"name","unit","description"'
    assert '"mass1.v","m/s","velocity"' in units and '"time","s","simulation time"' in units


def test_mat_is_a_trajectory_file_scipy_reads(run, tmp_path):
    out = tmp_path / "r.mat"
    assert main(["export", str(run), "--format", "mat", "--out", str(out)]) == 0
    m = scipy.io.loadmat(str(out))
    assert m["Aclass"][0] == "Atrajectory" and m["Aclass"][3].strip() == "binTrans"
    ref = _parquet(run)
    d = read_mat(out)
    assert list(d) == list(ref)
    assert m["data_2"].shape == (len(ref), 201)
    for n, v in ref.items():
        assert np.array_equal(d[n], np.asarray(v, dtype=float)), n
    desc = ["".join(c).rstrip() for c in scipy.io.loadmat(str(out), chars_as_strings=False)["description"].T]
    assert desc[list(ref).index("mass1.v")] == "velocity [m/s]"


def test_vars_lists_names_units_descriptions(run, capsys):
    assert main(["vars", str(run)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "unit", "type", "description"]
    assert lines[1].split()[:3] == ["time", "s", "Real"]
    assert any(line.split()[:3] == ["spring.F", "N", "Real"] for line in lines)
    assert main(["vars", str(run), "--vars", "spring.?"]) == 0
    assert [ln.split()[0] for ln in capsys.readouterr().out.splitlines()[1:]] == ["spring.F", "spring.x",
                                                                                 "spring.v", "spring.d"]


def test_bad_input_exits_2(run, tmp_path, capsys):
    assert main(["export", str(run), "--format", "xlsx"]) == 2
    assert main(["export", str(run), "--format", "csv", "--vars", "nothing.*"]) == 2
    assert "matches no variable" in capsys.readouterr().err
    assert main(["vars", str(tmp_path / "missing")]) == 2
    assert main(["export", str(tmp_path), "--format", "csv"]) == 2
    assert main(["plot", str(run), "mass1.x", "--out", str(tmp_path / "a.pdf")]) == 2


def test_plot_html_one_panel_per_unit(run, tmp_path, capsys):
    from cosim.cli.plot import figure

    out = tmp_path / "p.html"
    assert main(["plot", str(run), "mass1.x", "spring.d", "spring.F", "--out", str(out)]) == 0
    assert out.is_file() and "plotly" in out.read_text()[:20000].lower()
    fig = figure(run, ["mass1.x", "spring.d", "spring.F"])
    assert [t.name for t in fig.data] == ["mass1.x [m]", "spring.d [m]", "spring.F [N]"]
    assert {t.yaxis for t in fig.data} == {"y", "y2"}


def test_user_guide_python_example_reads_results(run, tmp_path):
    """The guide's `py` example, pointed at a run folder of the two-mass demo."""
    import re

    text = (ROOT / "docs" / "README.md").read_text()
    (code,) = re.findall(r"```py\n(.*?)```", text, re.S)
    code = code.replace("runs/case2-short", str(run)).replace("plant.contact.force_normal", "spring.F")
    ns: dict = {}
    exec(compile(code, "docs/README.md", "exec"), ns)
    assert ns["unit"] == "N" and len(ns["t"]) == 201

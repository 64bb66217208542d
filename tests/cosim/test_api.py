"""The Python API (cosim.run, load_run, compare, sweep, stability, scenarios) against the CLI."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cosim
from tests.support import FAILING_AT_50MS, ROOT

SET = {"components.controller.parameters.adapt.K_r": 0.25}
NONDETERMINISTIC = {"wall_time_s", "realtime_factor", "setup_wall_s"}


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "cosim", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd or ROOT, timeout=300)


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """case2 for 1.5 s through the CLI (a run folder) and through the API (in memory)."""
    out = tmp_path_factory.mktemp("cli") / "case2"
    p = _cli("run", "case2", "--stop-time", "1.5", "--set", "components.controller.parameters.adapt.K_r=0.25",
             "--out", out, "-q")
    assert p.returncode == 0, p.stderr
    return cosim.load_run(out), cosim.run("case2", set=SET, stop_time=1.5)


def test_api_and_cli_give_bitwise_the_same_results_and_metrics(pair):
    cli, api = pair
    assert list(cli.columns) == list(api.columns) and len(api.columns) > 10
    for name, col in cli.columns.items():
        assert col.tobytes() == np.ascontiguousarray(api.columns[name], dtype=col.dtype).tobytes(), name
    keys = set(cli.metrics) - NONDETERMINISTIC
    assert keys == set(api.metrics) - NONDETERMINISTIC
    assert {k: cli.metrics[k] for k in keys} == {k: api.metrics[k] for k in keys}
    assert cli.units == api.units and cli.units["plant.contact.force_normal"] == "N"


def test_results_is_a_dataframe_indexed_by_time_with_units(pair):
    _, run = pair
    df = run.results
    assert df.index.name == "time" and df.index[0] == 0.0 and df.index[-1] == pytest.approx(1.5)
    assert df.shape == (len(run.columns["time"]), len(run.columns) - 1)
    assert df.attrs["units"]["plant.contact.force_normal"] == "N"
    assert np.array_equal(df["plant.contact.force_normal"].to_numpy(), run.columns["plant.contact.force_normal"])


def test_a_run_in_memory_writes_its_report_and_plots(pair, tmp_path):
    _, run = pair
    assert run.folder is None and run.status == "ok"
    page = run.report(tmp_path / "r.html")
    assert page.is_file() and "plotly" in page.read_text()
    fig = run.plot("plant.contact.force_normal", "controller.force.desired_normal", out=tmp_path / "f.html")
    assert [t.name for t in fig.data] == ["plant.contact.force_normal [N]", "controller.force.desired_normal [N]"]
    assert (tmp_path / "f.html").is_file()
    with pytest.raises(cosim.InputError, match="'nope'"):
        run.plot("nope")
    saved = cosim.load_run(run.save(tmp_path / "saved"))
    assert saved.columns["plant.contact.force_normal"].tobytes() == run.columns["plant.contact.force_normal"].tobytes()


def test_bad_input_raises_the_message_the_cli_prints():
    p = _cli("run", "case2", "--set", "components.plant.parameters.tissue.stiffnes=900", "-q")
    assert p.returncode == 2
    with pytest.raises(cosim.InputError) as exc:
        cosim.run("case2", set=["components.plant.parameters.tissue.stiffnes=900"])
    assert p.stderr.strip() == f"error: {exc.value}"
    with pytest.raises(cosim.InputError, match="use: expected fmu or block"):
        cosim.run("case2", use="python")


def test_a_failed_run_raises_run_failed_with_the_results_so_far(tmp_path):
    sc = tmp_path / "fail.yaml"
    sc.write_text(FAILING_AT_50MS)
    with pytest.raises(cosim.RunFailed) as exc:
        cosim.run(sc)
    r = exc.value.run
    assert r.status == "failed" and "deliberate failure" in str(exc.value)
    assert 0.0 < r.columns["time"][-1] < 0.1
    assert cosim.run(sc, check=False).status == "failed"


def test_scenarios_compare_and_sweep(pair, tmp_path):
    assert {"case1", "case2", "liver-scan"} <= set(cosim.scenarios())
    cli, _ = pair
    page = cosim.compare([cli, cli.folder], ["a", "b"], out=tmp_path / "cmp.html")
    assert page.is_file()
    df = cosim.sweep(ROOT / "examples" / "two-mass.yaml", {"components.mass1.parameters.k": [5, 10]},
                     stop_time=0.05, workers=1)
    assert len(df) == 2 and set(df["status"]) == {"ok"}
    assert sorted(df["components.mass1.parameters.k"]) == [5, 10]


def test_stability_returns_what_the_cli_writes(tmp_path):
    res = cosim.stability("case2", master="gauss-seidel")
    p = _cli("stability", "case2", "--master", "gauss-seidel", "--out", tmp_path)
    assert p.returncode == 0, p.stderr
    import json
    on_disk = json.loads((tmp_path / "stability.json").read_text())
    assert on_disk["spectral_radius"] == pytest.approx(res["spectral_radius"])
    assert on_disk["critical"]["K_r"] == res["critical"]["K_r"]


@pytest.mark.slow
def test_the_example_notebook_runs():
    from tests.support.notebook import run_notebook

    values = run_notebook(ROOT / "examples" / "api-tour.ipynb")
    stab = values[1]
    assert set(stab) == {"gauss-seidel", "jacobi"} and all(ok for _, ok in stab.values())
    assert values[2] == {3: "pass", 5: "pass", 7: "pass"}
    assert (values[3].loc["scan_distance_m"] >= 0.15).all()
    assert len(values[4]) == 2 and set(values[4]["status"]) == {"ok"}

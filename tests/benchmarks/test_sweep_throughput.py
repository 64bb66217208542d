"""``cosim bench-sweep``: the same sweep timed with one and with two local workers."""
import pytest

from benchmarks.sweep_throughput import throughput
from tests.cosim.test_sweep import K, TWO_MASS


@pytest.mark.slow
def test_throughput_alternates_passes_and_keeps_each_counts_best(tmp_path):
    r = throughput(TWO_MASS, [f"{K}=900,1100"], stop_time=0.02, out=tmp_path, repeat=2)
    assert r["repeat"] == 2 and set(r["workers"]) == {1, 2}
    for w in (1, 2):
        v = r["workers"][w]
        assert v["runs"] == 2 and v["by_status"] == {"ok": 2}
        assert v["runs_per_s"] == pytest.approx(2 / v["wall_s"])
        assert (tmp_path / f"workers-{w}" / "pass-1").is_dir()
        assert (tmp_path / f"workers-{w}" / "pass-2").is_dir()
        assert v["runs_per_s"] == max(p["runs_per_s"] for p in r["passes"] if p["workers"] == w)
    assert [p["workers"] for p in r["passes"]] == [1, 2, 1, 2]
    assert r["ratio"] == pytest.approx(r["workers"][2]["runs_per_s"] / r["workers"][1]["runs_per_s"])

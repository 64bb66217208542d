"""``cosim bench-sweep``: the same sweep timed with one and with two local workers."""
import pytest

from benchmarks.sweep_throughput import print_throughput, throughput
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
    one, two = r["workers"][1]["sim_s"], r["workers"][2]["sim_s"]
    assert r["cores"] == pytest.approx(2 * one / two)
    assert r["pool_share"] == pytest.approx(r["ratio"] / r["cores"])


def test_the_printed_ratio_says_what_the_cores_gave_and_what_the_sweep_reached():
    def workers(rps, sim):
        return {"runs": 24, "wall_s": 24 / rps, "runs_per_s": rps, "by_status": {"ok": 24},
                "sim_s": sim, "per_worker": rps * 0.2}
    # two runs at once each 15 % slower: the cores allow 1.74, and the sweep reaches 1.70 of it
    r = {"workers": {1: workers(4.0, 0.2), 2: workers(6.8, 0.23)}, "repeat": 3, "load": [0.5, 1.1],
         "sim_s": 0.2, "ratio": 1.7, "cores": 2 * 0.2 / 0.23, "pool_share": 1.7 / (2 * 0.2 / 0.23)}
    lines = []
    print_throughput(r, "case2", "pool", echo=lines.append)
    assert "ratio 2 workers / 1 worker   1.70   goal >= 1.9  MISS" in lines
    assert lines[-1] == ("  the runs' own simulation: 0.230 s with 2 workers, 0.200 s with 1: the cores "
                         "allowed 1.74, and the sweep reached 0.98 of that")

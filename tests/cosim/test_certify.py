"""cosim certify: the Clopper-Pearson bound, a safe set and a set reaching into liver-scan's ringing
(tissue damping beyond ~40 s/m at F_d = 5 N), the falsification and its replay, determinism,
resume, and bad input naming the key."""
from __future__ import annotations

import json
import shlex
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.stats import beta

from cosim.certification import certify, exit_code
from cosim.certification.bound import lower_bound, runs_needed
from cosim.certification.sampling import make_samples, saltelli_base
from cosim.cli import main
from cosim.errors import InputError
from cosim.paths import SCENARIO_DIR
from cosim.scenario.uncertainty import parse_distribution

DAMPING = "components.plant.parameters.tissue.damping"
FRICTION = "components.plant.parameters.tissue.friction"
STOP = 6.0     # s: contact at 3.86 s, the ringing of a stiffly damped contact shows by 6 s


@pytest.fixture(scope="module")
def scenario(tmp_path_factory) -> str:
    """liver-scan up to 6 s, judged by its two stability criteria only (its scan criteria need
    the full 17 s), its uncertainty set replaced by the tissue damping in 4-6 s/m."""
    d = yaml.safe_load((SCENARIO_DIR / "liver-scan.yaml").read_text())
    d["name"] = "liver-ring"
    d["experiment"]["stop_time"] = STOP
    d["criteria"] = [c for c in d["criteria"] if c["metric"] in (
        "force_error_oscillation_amplitude_N", "force_error_sign_change_rate_Hz")]
    d["uncertainty"] = {"parameters": {DAMPING: {"dist": "uniform(4, 6)", "why": "safe"}},
                        "seeds": ["components.plant.parameters.sensor.seed"]}
    p = tmp_path_factory.mktemp("scen") / "liver-ring.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return str(p)


# -- the bound ------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 4, 59, 299])
def test_all_met_bound_is_alpha_to_the_one_over_n(n):
    assert lower_bound(n, n, 0.95) == 0.05 ** (1 / n)
    assert lower_bound(n, n, 0.99) == 0.01 ** (1 / n)


@pytest.mark.parametrize("k, n", [(1, 4), (290, 300), (17, 20), (3, 3000)])
def test_some_failed_bound_is_scipys_beta_quantile(k, n):
    assert lower_bound(k, n, 0.95) == beta.ppf(0.05, k, n - k + 1)
    assert lower_bound(k, n, 0.95) < k / n
    assert lower_bound(0, n) == 0.0


def test_runs_needed_for_a_claim():
    assert runs_needed(0.99, 0.95) == 299        # 0.05 ** (1 / 299) = 0.99003
    assert lower_bound(298, 298) < 0.99 <= lower_bound(299, 299)
    assert runs_needed(0.9, 0.95) == 29 and runs_needed(0.95, 0.95) == 59


# -- samples --------------------------------------------------------------------------------
def test_samples_are_deterministic_and_a_prefix_of_a_larger_set():
    dists = {DAMPING: parse_distribution("normal(5, 1)", "x"), FRICTION: parse_distribution(
        "choice(0.05, 0.1, 0.2)", "y")}
    a, _ = make_samples(dists, ["s"], 5, 7)
    b, _ = make_samples(dists, ["s"], 8, 7)
    c, _ = make_samples(dists, ["s"], 5, 8)
    assert a == b[:5] and a != c
    assert all(r["values"][FRICTION] in (0.05, 0.1, 0.2) for r in b)
    assert all(float(r["set"][DAMPING]) == r["values"][DAMPING] for r in a)   # repr reads back
    runs, pts = make_samples(dists, [], 100, 0, design="sobol")
    assert saltelli_base(100, 2) == 16 and len(runs) == 16 * (2 * 2 + 2) == len(pts)


# -- end to end -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def safe(scenario, tmp_path_factory):
    out = tmp_path_factory.mktemp("safe") / "c"
    return out, certify(scenario, 4, out=out, seed=3, workers=2)


def test_a_safe_set_meets_every_criterion_with_the_exact_bound(safe):
    out, r = safe
    assert (r["samples"], r["met"], r["crashed"], exit_code(r)) == (4, 4, 0, 0)
    assert r["lower_bound"] == 0.05 ** (1 / 4)
    assert all(c["fraction_met"] == 1.0 and c["lower_bound"] == 0.05 ** 0.25 for c in r["criteria"])
    assert r["worst"]["margin"] > 0 and r["worst"]["margin"] == min(c["worst_margin"] for c in r["criteria"])
    saved = json.loads((out / "certify.json").read_text())
    assert saved["lower_bound"] == r["lower_bound"] and (out / "certify.html").is_file()
    m = json.loads((Path(r["worst"]["run"]) / "metrics.json").read_text())
    assert m["margin"] == r["worst"]["margin"] == min(c["margin"] for c in m["criteria"])
    # the run's start-up (loading, building) is timed apart from its simulation and is part of
    # what a worker spends outside it
    assert 0.0 < m["setup_wall_s"] < m["wall_time_s"]
    t = r["throughput"]
    assert 0.0 < t["setup_fraction"] < t["overhead_fraction"] < 1.0


def test_resumed_and_grown_certifications_equal_an_uninterrupted_one(scenario, safe, tmp_path):
    out, r = safe
    # the same seed into a new folder, grown from 2 samples to 4 and interrupted in between
    # (one run's metrics.json gone, as a run in flight leaves it)
    part = certify(scenario, 2, out=tmp_path / "c", seed=3, workers=2, html=False)
    assert part["throughput"]["executed"] == 2
    first = sorted((tmp_path / "c" / "samples" / "runs").iterdir())[0]
    (first / "metrics.json").unlink()
    grown = certify(scenario, 4, out=tmp_path / "c", seed=3, workers=2, html=False)
    assert grown["throughput"]["executed"] == 3            # the lost run and the two new ones
    from cosim.certification.api import load_certification

    a = load_certification(out).samples
    b = load_certification(tmp_path / "c").samples
    cols = ["run_id", DAMPING, "components.plant.parameters.sensor.seed", "margin", "met"] + \
        [c for c in a.columns if c.startswith("margin:")]
    assert a[cols].equals(b[cols])
    for k in ("met", "lower_bound", "criteria", "worst"):
        wa, wb = json.dumps(r[k]).replace(str(out), "X"), json.dumps(grown[k]).replace(str(tmp_path / "c"), "X")
        assert wa == wb


def test_a_set_reaching_into_the_ringing_is_falsified_and_its_worst_case_replays(scenario, tmp_path,
                                                                                 capsys):
    code = main(["certify", scenario, "--samples", "2", "--falsify", "6", "--out", str(tmp_path / "c"),
                 "--uncertainty", f"{DAMPING}=uniform(5, 60)", "-q"])
    printed = capsys.readouterr().out
    assert code == 3
    r = json.loads((tmp_path / "c" / "certify.json").read_text())
    f = r["falsification"]
    assert f["runs"] == 6 and f["violation"] and f["worst"]["margin"] < 0
    assert f["worst"]["parameters"][DAMPING] > 30.0          # the ringing lies at high damping
    assert f"criteria met in {r['met']} of 2 runs" in printed and "VIOLATION" in printed
    # the replay command repeats the worst case: the same margin
    args = shlex.split(f["worst"]["replay"])
    assert args[:3] == ["cosim", "run", scenario]
    assert main(args[1:] + ["--out", str(tmp_path / "replay"), "-q", "--no-prediction"]) == 3
    m = json.loads((tmp_path / "replay" / "metrics.json").read_text())
    assert m["margin"] == f["worst"]["margin"]


def test_a_safe_set_is_not_falsified(scenario, tmp_path):
    r = certify(scenario, 1, out=tmp_path / "c", falsify=4, workers=2, html=False)
    assert not r["falsification"]["violation"] and r["falsification"]["worst"]["margin"] > 0
    assert exit_code(r) == 0


# -- bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize("entry, words", [
    ("components.plant.parameters.tissue.stiffnes=uniform(1, 2)", "tissue.stiffnes"),
    (f"{DAMPING}=gauss(1, 2)", f"--uncertainty {DAMPING}: unknown distribution 'gauss'"),
    (f"{DAMPING}=uniform(6, 4)", f"--uncertainty {DAMPING}: uniform(a, b): needs a < b"),
    (f"{DAMPING}=normal(5, -1)", f"--uncertainty {DAMPING}: normal: sigma must be > 0"),
    (f"{DAMPING}=truncnormal(5, 1, 6)", f"--uncertainty {DAMPING}: truncnormal: expected 4 arguments"),
    (f"{DAMPING}=uniform(-10, 4)", f"uncertainty {DAMPING}: -10.0 gives no valid run"),
])
def test_bad_input_exits_2_naming_the_key(scenario, tmp_path, capsys, entry, words):
    code = main(["certify", scenario, "--samples", "2", "--out", str(tmp_path / "c"),
                 "--uncertainty", entry, "-q"])
    err = capsys.readouterr().err
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "c").exists()


def test_a_bad_entry_in_the_scenarios_section_names_its_key(scenario, tmp_path, capsys):
    d = yaml.safe_load(Path(scenario).read_text())
    d["uncertainty"]["parameters"][DAMPING]["dist"] = "lognormal(1, 0)"
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(d))
    assert main(["certify", str(p), "--samples", "2", "--out", str(tmp_path / "c")]) == 2
    assert f"uncertainty.parameters.{DAMPING}.dist: lognormal: sigma must be > 0" in capsys.readouterr().err
    with pytest.raises(InputError, match="--confidence"):
        certify(scenario, 2, out=tmp_path / "c", confidence=1.0)


def test_sensitivity_ranks_the_parameter_that_moves_the_margin():
    """On a margin that depends on one parameter only, both methods put it first; Sobol's total
    index of the others is near 0."""
    import pandas as pd

    from cosim.certification.sensitivity import sensitivity

    d = {"a": parse_distribution("uniform(0, 1)", "a"), "b": parse_distribution("normal(0, 1)", "b")}
    for design, n in (("sobol", 200), ("mc", 50)):
        runs, pts = make_samples(d, [], n, 0, design)
        t = pd.DataFrame([r["values"] for r in runs])
        t["margin"] = 4 * t["a"] - 1
        s = sensitivity(t, list(d), d, design, pts)
        assert s["method"] == ("sobol" if design == "sobol" else "spearman")
        first, other = s["parameters"]
        assert first["key"] == "a"
        if design == "sobol":
            assert first["ST"] > 0.9 and abs(other["ST"]) < 0.05
        else:
            assert first["spearman"] == pytest.approx(1.0) and abs(other["spearman"]) < 0.3


def test_a_relative_out_from_another_directory_counts_every_run(scenario, tmp_path, monkeypatch):
    """The workers run in the project's folder: a relative ``--out`` given from elsewhere is the
    caller's, and the certification counts the runs written there."""
    monkeypatch.chdir(tmp_path)
    r = certify(scenario, 2, out=Path("c"), seed=3, workers=2, html=False)
    assert (r["samples"], r["met"], r["crashed"]) == (2, 2, 0)
    runs = sorted((tmp_path / "c" / "samples" / "runs").iterdir())
    assert len(runs) == 2 and all((d / "metrics.json").is_file() for d in runs)

"""cosim bench: the printed comparison lines (no wall-time assertions: docs/design.md, How performance is measured)."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.memory import rss_bytes
from benchmarks.profiling import profile_cosim
from benchmarks.replay import capture_inputs
from benchmarks.variants import load_variant
from cosim.paths import SCENARIO_DIR
from tests.support import TWO_MASS

ROOT = Path(__file__).resolve().parents[2]


def _cosim(*args, timeout=180):
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=timeout)


def test_bench_two_mass_prints_ratios(tmp_path):
    js = tmp_path / "b.json"
    p = _cosim("bench", TWO_MASS, "--stop-time", "0.05", "--repeat", "1", "--trivial-steps", "200",
               "--json", str(js))
    assert p.returncode == 0, p.stderr
    out = p.stdout
    for line in ("bench: two-mass, 1 ms communication step", "co-sim (master;",
                 "monolithic (direct loop over the blocks, no master)", "mass1 alone", "spring alone",
                 "ratio co-sim / monolithic", "goal <= 1.15", "ratio co-sim / plant alone",
                 "realtime factor (sim s / wall s)", "goal >= 10",
                 "master overhead (this scenario)", "co-sim split (instrumented run", "master overhead per step per component", "master overhead (trivial blocks)", "master overhead (trivial FMUs)"):
        assert line in out, line
    r = json.loads(js.read_text())
    assert r["cosim"]["steps"] == 50 and r["alone:mass1"]["steps"] == 50
    for k in ("ratio_cosim_monolithic", "ratio_cosim_plant_alone", "realtime_factor",
              "master_overhead_us_per_step"):
        assert isinstance(r[k], float)
    # the host's speed before and after the timings, as printed
    before, after = r["host_loop_s"]
    assert 0.0 < before < 60.0 and 0.0 < after < 60.0
    assert (f"host: a pure-Python loop of 10,000,000 additions took {before:.2f} s before the timings "
            f"and {after:.2f} s after") in out


def test_bench_replays_the_captured_inputs():
    """The plant-alone replay steps the component with exactly the inputs the master gave it."""
    sc = load_variant(TWO_MASS, None, 0.02, None)
    cap = capture_inputs(sc)
    assert cap["ok"] and len(cap["log"]["mass1"]) == 20
    assert all(vals is not None and len(vals) == 1 for _, _, vals in cap["log"]["mass1"])
    assert [round(t, 9) for t, _, _ in cap["log"]["spring"]] == [round(0.001 * k, 9) for k in range(20)]


@pytest.mark.skipif(not (SCENARIO_DIR / "liver-scan.yaml").is_file(), reason="liver-scan not present")
def test_bench_liver_scan_monolithic_exudyn():
    p = _cosim("bench", "liver-scan", "--stop-time", "0.03", "--repeat", "1", "--trivial-steps", "0",
               "--no-fmu")
    assert p.returncode == 0, p.stderr
    for line in ("bench: liver-scan, 1 ms communication step",
                 "monolithic (one Exudyn SolveDynamic, controller in PreStepUserFunction)",
                 "plant alone", "Exudyn step alone", "controller alone",
                 "ratio co-sim / monolithic", "ratio co-sim / plant alone", "realtime factor",
                 "ratio co-sim / hand-written loop", "goal <= 1.25",
                 "prediction before the run", "s first run of a configuration"):
        assert line in p.stdout, line


def test_bench_memory_prints_rss_samples():
    p = _cosim("bench", TWO_MASS, "--memory", "--stop-time", "0.2", "--record-every", "10")
    assert p.returncode == 0, p.stderr
    assert "RSS from /proc/self/statm" in p.stdout
    assert "RSS growth after the first chunk" in p.stdout and "non-recorder RSS growth" in p.stdout


@pytest.mark.skipif(not (SCENARIO_DIR / "liver-scan.yaml").is_file(), reason="liver-scan not present")
def test_bench_memory_of_a_run_that_stops_early_is_incomplete_not_ok():
    """liver-scan with a force limit below its F_d: the safety monitor retracts and fails the run
    after first contact; the memory verdict covers only the time run and says so."""
    p = _cosim("bench", "liver-scan", "--memory", "--no-fmu", "--stop-time", "50",
               "--set", "safety.max_contact_force_N=4")
    assert p.returncode == 0, p.stderr
    failed = float(re.search(r"note: the run failed at t = ([\d.]+) s", p.stdout).group(1))
    over = float(re.search(r"INCOMPLETE \(over ([\d.]+) of 50 s\)", p.stdout).group(1))
    assert 3.0 < failed < 50.0 and over == pytest.approx(failed, abs=0.01)
    assert "  OK (recorder memory" not in p.stdout


def test_bench_bad_input_exit_2():
    p = _cosim("bench", TWO_MASS, "--stop-time", "-1")
    assert p.returncode == 2 and "--stop-time" in p.stderr
    p = _cosim("bench", "no-such-scenario")
    assert p.returncode == 2 and "no-such-scenario" in p.stderr


def test_rss_reader():
    assert rss_bytes() > 1 << 20


@pytest.mark.fmu
@pytest.mark.skipif(not (SCENARIO_DIR / "liver-scan.yaml").is_file(), reason="liver-scan not present")
def test_bench_liver_scan_with_every_component_as_its_fmu(tmp_path):
    """--fmu: the plant FMU row and the all-FMU row (the main job's configuration), with their
    ratios to the monolithic run (FMUs built into a temporary folder when fmus/ has none)."""
    js = tmp_path / "b.json"
    p = _cosim("bench", "liver-scan", "--stop-time", "0.02", "--repeat", "2", "--trivial-steps", "0",
               "--fmu", "--json", str(js))
    assert p.returncode == 0, p.stderr
    for line in ("co-sim (master; plant=fmu, controller=block", "co-sim (master; plant=fmu, controller=fmu",
                 "ratio co-sim(FMU) / monolithic", "ratio co-sim(all FMUs) / monolithic",
                 "realtime factor (plant FMU)", "realtime factor (all FMUs)",
                 "Exudyn step inside the main job", "ratio co-sim(all FMUs) / its own Exudyn steps"):
        assert line in p.stdout, line
    r = json.loads(js.read_text())
    # the floor is the best of the repeats' replays, not the replay of the best plant-alone run
    assert len(r["floor_replays_s"]) == 2 and r["solvesteps_wall_s"] == min(r["floor_replays_s"])
    assert r["ratio_cosim_all_fmu_solvesteps"] == r["cosim_all_fmu"]["wall_s"] / min(r["floor_replays_s"])
    per = r["ratio_cosim_all_fmu_solvesteps_per_repeat"]
    assert per == [m / f for m, f in zip(r["main_job_runs_s"], r["floor_replays_s"])]
    assert min(r["main_job_runs_s"]) == r["cosim_all_fmu"]["wall_s"] and "one repeat alone" in p.stdout
    # the in-run floor times the plant FMU's own Exudyn steps, one per communication step
    assert r["floor_in_run"]["steps"] == 20 and 0 < r["floor_in_run"]["wall_s"] < r["floor_in_run"]["cosim_wall_s"]
    assert r["cosim_all_fmu"]["sources"] == {"plant": "fmu", "controller": "fmu"}
    assert r["cosim_all_fmu"]["steps"] == r["cosim"]["steps"] == 20
    assert r["cosim_fmu"]["sources"]["controller"] == "block"
    assert isinstance(r["ratio_cosim_all_fmu_monolithic"], float)
    # what a run pays for its stability prediction is measured with the run
    assert r["prediction_s"]["cold"] > 0 and r["prediction_s"]["warm"] > 0
    # libcosim steps the same FMUs (the system exported as SSP), timed after its first step
    assert r["libcosim"]["steps"] == 19 and r["libcosim"]["wall_s"] > 0
    assert r["ratio_libcosim_cosim_all_fmu"] == pytest.approx(
        r["libcosim_us_per_step"] / (r["cosim_all_fmu"]["wall_s"] / 20 * 1e6))
    assert "ratio libcosim / co-sim(all FMUs)" in p.stdout


@pytest.mark.fmu
@pytest.mark.skipif(not (SCENARIO_DIR / "liver-scan.yaml").is_file(), reason="liver-scan not present")
def test_bench_memory_with_every_component_as_its_fmu(tmp_path):
    js = tmp_path / "m.json"
    p = _cosim("bench", "liver-scan", "--memory", "--fmu", "--stop-time", "0.2", "--record-every", "10",
               "--json", str(js))
    assert p.returncode == 0, p.stderr
    assert "every component as its FMU" in p.stdout and "non-recorder RSS growth" in p.stdout
    r = json.loads(js.read_text())
    assert r["sources"] == {"plant": "fmu", "controller": "fmu"} and r["steps"] == 200
    p = _cosim("bench", TWO_MASS, "--memory", "--fmu", "--stop-time", "0.2")
    assert p.returncode == 2 and "--fmu" in p.stderr and TWO_MASS in p.stderr


def test_bench_prints_each_goal_beside_its_ratio():
    """The main job's lines: floor ratio (goal 1.8), realtime factor (goal 25), master vs hand loop
    (goal 1.25), libcosim on the same FMUs against the main job (goal 4, or the note why it is not
    measured); a miss reads MISS."""
    from benchmarks.cli import _print_bench

    run = {"wall_s": 0.1, "steps": 2000, "sim_s": 2.0, "sources": {"plant": "fmu", "controller": "fmu"},
           "component_steps": {"plant": 2000, "controller": 2000}}
    r = {"step_size_s": 1e-3, "cosim": dict(run, sources={"plant": "block", "controller": "block"}),
         "master": "gauss-seidel", "repeat": 1, "scenario": "liver-scan", "plant": "plant",
         "components": ["plant", "controller"], "cosim_us_per_step": 50.0, "cosim_all_fmu": run,
         "direct": {"wall_s": 0.09, "steps": 2000}, "direct_us_per_step": 45.0,
         "ratio_cosim_direct": 0.1 / 0.09, "alone:plant": {"wall_s": 0.08, "steps": 2000,
                                                           "solvesteps_wall_s": 0.05},
         "alone:controller": {"wall_s": 0.01, "steps": 2000}, "plant_alone_us_per_step": 40.0,
         "solvesteps_wall_s": 0.05,
         "solvesteps_us_per_step": 25.0, "component_us_per_own_step": {"controller": 5.0},
         "ratio_cosim_plant_alone": 1.25, "ratio_cosim_solvesteps": 2.0,
         "ratio_cosim_all_fmu_solvesteps": 2.0, "realtime_factor": 20.0,
         "realtime_factor_all_fmu": 20.0, "master_overhead_us_per_step": 1.0,
         "master_overhead_us_per_component_step": 0.5,
         "libcosim_note": "libcosimpy not installed (pip install '.[test]')"}
    lines = []
    _print_bench(r, lines.append)
    out = "\n".join(lines)
    assert "host:" not in out                       # not measured, not printed
    assert "ratio co-sim(all FMUs) / Exudyn step   2.000   goal <= 1.8   MISS" in out
    assert "realtime factor (all FMUs)         20.00   goal >= 25    MISS  (the main job)" in out
    assert "ratio co-sim / hand-written loop   1.111   goal <= 1.25  OK" in out
    assert "ratio libcosim / co-sim(all FMUs) n/a (libcosimpy not installed" in out
    r["realtime_factor_all_fmu"] = 25.0
    r.update(ratio_libcosim_cosim_all_fmu=4.2, libcosim_us_per_step=210.0)
    lines.clear()
    _print_bench(r, lines.append)
    out = "\n".join(lines)
    assert "realtime factor (all FMUs)         25.00   goal >= 25    OK  (the main job)" in out
    assert ("ratio libcosim / co-sim(all FMUs)   4.200   goal >= 4    OK  (libcosim 210.0 us/step on the "
            "same FMUs") in out
    r["ratio_libcosim_cosim_all_fmu"] = 3.5
    lines.clear()
    _print_bench(r, lines.append)
    assert "ratio libcosim / co-sim(all FMUs)   3.500   goal >= 4    MISS" in "\n".join(lines)


def _breakdown(solve, outside):
    """A breakdown result with SolveSteps ``solve`` us and the rest ``outside`` us, spread evenly."""
    from benchmarks.breakdown import COMPILED_SHARES, SHARES

    us = {k: (solve if k == "exudyn_solve" else outside / (len(SHARES) - 1)) for k in SHARES}
    compiled = sum(us[k] for k in COMPILED_SHARES)
    return {"steps": 10, "wall_s": (solve + outside) * 1e-5, "timers_us_per_step": 0.5, "us_per_step": us,
            "ratio_outside_solve": outside / solve, "compiled_us_per_step": compiled,
            "realtime_factor_ceiling": 1e-3 / (compiled * 1e-6)}


def test_bench_prints_the_breakdown_beside_its_goal():
    """Every share in us/step and against SolveSteps, the outside ratio against its goal 1.0 (OK at
    1.0, MISS above), the realtime factor the compiled shares alone allow against the main job's
    goal (OK and MISS), and the compiled reference or the note that it is skipped."""
    from benchmarks.cli import _print_breakdown

    lines = []
    r = {"breakdown": _breakdown(20.0, 20.0), "breakdown_variant": "every component as its FMU", "repeat": 1,
         "cosim": {"wall_s": 0.4, "steps": 10000},
         "compiled_reference": {"skipped": "pinocchio not installed (pip install '.[benchmark]')"}}
    _print_breakdown(r, lines.append)
    out = "\n".join(lines)
    assert "ratio outside SolveSteps / SolveSteps: 1.00   goal <= 1  OK" in out
    assert "  Exudyn SolveSteps" in out and "20.0 us/step    1.00 x SolveSteps" in out
    assert re.search(r"master and FMI .*\s2\.9 us/step\s+0\.14 x SolveSteps", out)
    # Exudyn's 20 and the four other compiled shares of 20/7 each: 31.4 us, a ceiling of 31.8
    assert ("what no Python removes (Exudyn's calls and the compiled laws): 31.4 us/step; realtime "
            "factor at most 31.8 with nothing else per step  goal >= 25  OK") in out
    assert "compiled-dynamics reference: skipped (pinocchio not installed" in out
    lines.clear()
    r["breakdown"] = _breakdown(20.0, 56.0)
    r["compiled_reference"] = {"version": "4.1.0", "us_per_call": 4.0, "gravity_max_abs_diff_Nm": 1e-15}
    _print_breakdown(r, lines.append)
    out = "\n".join(lines)
    assert "ratio outside SolveSteps / SolveSteps: 2.80   goal <= 1  MISS" in out
    assert "52.0 us/step; realtime factor at most 19.2 with nothing else per step  goal >= 25  MISS" in out
    assert "the main job's step 10.0 x that, Exudyn's SolveSteps 5.0 x" in out


@pytest.mark.fmu
@pytest.mark.skipif(not (SCENARIO_DIR / "liver-scan.yaml").is_file(), reason="liver-scan not present")
def test_breakdown_of_the_main_job_adds_up():
    """The instrumented run of the main job: one SolveSteps and one plant and controller step per
    communication step, no restart (the explicit integrator); the shares add up to the run's wall
    time less the timers."""
    from benchmarks.breakdown import COMPILED_SHARES, SHARES, time_breakdown
    from benchmarks.variants import use_overrides

    sc0 = load_variant("liver-scan", None, 0.03, None)
    r = time_breakdown(load_variant("liver-scan", None, 0.03, None, use_overrides(sc0, "fmu", "fmu")), 1)
    n = r["calls_per_step"]
    assert r["steps"] == 30 and n["solve"] == n["plant"] == n["controller"] == 1.0
    # the plant's step kernel (the robot rates in it) and its torque law, every step: after the
    # first, from the plant's C step, which times them itself
    assert n.get("restart", 0) == 0 and n["api"] >= 2.0
    assert n["kernels"] + n["native_kernels"] == pytest.approx(2.0)
    from cosim.fmi.runtime import plant_step_module

    assert n["native_kernels"] == pytest.approx(2.0 * 29 / 30 if plant_step_module() else 0.0)
    # the inner sample's call every step, from the controller's C step, which times it itself; the
    # planner's every tenth, from the block's Python planner sample, which the C step calls
    from cosim.fmi.runtime import controller_step_module

    c_inner = 1.0 if controller_step_module() else 0.0
    assert n["native_controller_kernels"] == pytest.approx(c_inner)
    assert n["controller_kernels"] + n["native_controller_kernels"] == pytest.approx(1.1)
    us = r["us_per_step"]
    assert set(us) == set(SHARES) and us["exudyn_solve"] > 0 and us["plant_kernels"] > 0
    assert us["restart"] == 0.0 and us["controller_kernels"] > 0 and us["controller"] > 0
    # what no Python removes, and the realtime factor it alone allows at the 1 ms step
    assert r["compiled_us_per_step"] == pytest.approx(sum(us[k] for k in COMPILED_SHARES))
    assert r["realtime_factor_ceiling"] == pytest.approx(1e-3 / (r["compiled_us_per_step"] * 1e-6))
    assert sum(us.values()) + r["timers_us_per_step"] == pytest.approx(r["wall_s"] / r["steps"] * 1e6)
    assert r["ratio_outside_solve"] == pytest.approx((sum(us.values()) - us["exudyn_solve"]) / us["exudyn_solve"])


def test_compiled_reference_is_the_same_panda_or_a_note():
    """pinocchio's model of the Panda holds it against gravity with the project's torques; without
    pinocchio the reference is a note, not an error."""
    import builtins

    from benchmarks.breakdown import compiled_reference

    pytest.importorskip("pinocchio")
    r = compiled_reference(200)
    assert r["nq"] == 7 and r["us_per_call"] > 0 and r["gravity_max_abs_diff_Nm"] < 1e-9
    real = builtins.__import__

    def no_pinocchio(name, *a, **k):
        if name == "pinocchio":
            raise ImportError(name)
        return real(name, *a, **k)

    builtins.__import__ = no_pinocchio
    try:
        assert "pinocchio not installed" in compiled_reference(10)["skipped"]
    finally:
        builtins.__import__ = real


@pytest.mark.fmu
@pytest.mark.skipif(not (SCENARIO_DIR / "liver-scan.yaml").is_file(), reason="liver-scan not present")
def test_profile_of_the_main_job_sees_the_python_inside_the_fmus():
    """--profile --fmu: every component as its FMU, and the profile reaches the blocks' code
    behind the master's C loop and the FMUs' C calls (the plant's outputs from its step kernel,
    the controller's planner sample, which its C step calls)."""
    r = profile_cosim("liver-scan", stop_time=0.02, top=400, use="fmu")
    where = [row["where"] for row in r["top"]]
    assert r["steps"] == 20 and r["failed"] is None
    assert any("cosim_fmi2_call.run_rows" in w for w in where)    # the master's loop in C
    assert any(w.startswith("plant/block.py") and w.endswith("(step)") for w in where)   # the step kernel's caller
    assert any(w.startswith("controller/block.py") and w.endswith("(_planner_sample)") for w in where)
    blocks = profile_cosim("liver-scan", stop_time=0.02, top=400)
    where = [row["where"] for row in blocks["top"]]
    assert any("cosim_fmi2_call.run_rows" in w for w in where)          # in-process: the C loop too
    assert any(w.startswith("plant/block.py") and w.endswith("(step)") for w in where)   # calling the blocks
    assert not any("fixed_step.py" in w and "_gauss_seidel_bound" in w for w in where)   # not the Python loop

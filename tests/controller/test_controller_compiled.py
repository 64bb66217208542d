"""The compiled controller path (one flat CasADi Function per sample, C build or in-memory) gives the
NumPy path's outputs on recorded liver-scan inputs (free space -> first contact), within 1e-9."""
import shutil

import numpy as np
import pytest

import casadi as ca

from cosim import codegen as backend
from benchmarks.controller import replay_block


def _close(a, b, rtol=1e-9):
    return np.max(np.abs(a - b) / np.maximum(1.0, np.abs(a)), initial=0.0) <= rtol


@pytest.fixture(scope="module")
def numpy_run():
    return replay_block(False)[1]


def test_recording_reaches_contact(numpy_run):
    from controller.block import ControllerBlock
    i = [k for k, v in enumerate(v for v in ControllerBlock().variables if v.causality == "output")
         if v.name == "force.contact"][0]
    assert numpy_run[-1, i] == 1.0 and numpy_run[0, i] == 0.0


def test_c_build_matches_numpy(numpy_run, tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_CASADI_CACHE", str(tmp_path))
    backend._FAST_CACHE.clear()                       # force a fresh build into tmp_path
    b, out, _ = replay_block(True)
    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler")
    assert b._inner_compiled.fast.backend == "c" and b._planner_compiled is not None
    assert any(p.name.startswith("cosim_inner_") for p in tmp_path.iterdir())
    assert _close(numpy_run, out)
    backend._FAST_CACHE.clear()


def test_in_memory_function_matches_numpy(numpy_run, monkeypatch):
    monkeypatch.setenv("COSIM_CASADI_CC", "0")        # no compiler: in-memory casadi.Function
    b, out, _ = replay_block(True)
    assert b._inner_compiled.fast.backend == "vm" and b._planner_compiled is None
    assert _close(numpy_run, out)


def test_missing_compiler_falls_back(monkeypatch, tmp_path):
    monkeypatch.setenv("COSIM_CASADI_CACHE", str(tmp_path))
    monkeypatch.setenv("COSIM_CASADI_CC", str(tmp_path / "no-such-cc"))
    x = ca.SX.sym("x", 2)
    ff = backend.FastFunction(ca.Function("fb", [x], [ca.vertcat(x[0] * x[1], ca.sin(x[0]))]))
    assert ff.backend == "vm"
    ff.x[:] = [0.5, 3.0]
    assert np.allclose(ff(), [1.5, np.sin(0.5)])


def test_c_build_is_cached(monkeypatch, tmp_path):
    monkeypatch.setenv("COSIM_CASADI_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 2)
    f = ca.Function("fc", [x], [ca.vertcat(x[0] * x[1], ca.sin(x[0]))])
    ff = backend.FastFunction(f)
    if ff.backend != "c":
        pytest.skip("no C compiler")
    so = [p for p in tmp_path.iterdir() if p.suffix == ".so"]
    assert len(so) == 1
    m = so[0].stat().st_mtime_ns
    ff2 = backend.FastFunction(f)
    assert ff2.backend == "c" and so[0].stat().st_mtime_ns == m
    ff2.x[:] = [0.5, 3.0]
    assert ff2().tolist() == [1.5, float(np.sin(0.5))]


def test_compiled_state_snapshot_restores_exactly():
    # actuator limits off: the recording is open loop, its torques clip, and the anti-windup would
    # hold the weights this test watches change
    b, _, _ = replay_block(True, steps=300, params={"limits.torque_scale": 0.0, "limits.rate_scale": 0.0})
    rec = np.load("tests/data/liver_scan_controller_inputs.npz")["inputs"]
    vin = b.vrs("sensor.force[*]", "probe.position[*]", "probe.velocity[*]", "robot.q[*]", "robot.qd[*]")
    s = b.get_state()
    W = s[2]["W_G"].copy()
    outs = []
    for _ in range(2):
        b.set_state(s)
        for r in rec[300:360]:
            b.set_real(vin, r[1:])
            b.do_step(float(r[0]), 1e-3)
        outs.append(list(b.values))
    assert outs[0] == outs[1]
    assert np.array_equal(s[2]["W_G"], W)
    assert not np.array_equal(b.get_internal_state()["W_G"], W)


def test_disk_index_skips_the_symbolic_build(numpy_run, tmp_path, monkeypatch):
    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler")
    import controller.compiled
    monkeypatch.setenv("COSIM_CASADI_CACHE", str(tmp_path))
    backend._FAST_CACHE.clear()
    replay_block(True, steps=5)                       # builds, compiles, writes the index
    assert list((tmp_path / "index").glob("*.json"))
    backend._FAST_CACHE.clear()                       # a "new process"

    def no_build(*a, **k):
        raise AssertionError("symbolic build not expected")
    monkeypatch.setattr(controller.compiled, "flat_function", no_build)
    b, out, _ = replay_block(True)
    assert b._inner_compiled.fast.backend == "c" and b._planner_compiled is not None
    assert _close(numpy_run, out)
    backend._FAST_CACHE.clear()


def test_key_distinguishes_parameters_beyond_print_precision(tmp_path, monkeypatch):
    from controller.block import ControllerBlock
    monkeypatch.setenv("COSIM_CASADI_CACHE", str(tmp_path))
    libs = []
    for g in (0.05, 0.05 + 1e-12):
        b = ControllerBlock(**{"controller.mode": "torque", "blf.gamma": [g, 0.05, 0.05]})
        b.setup_experiment(0.0); b.enter_initialization_mode(); b.exit_initialization_mode()
        fast = b._inner_compiled.fast
        libs.append((fast.library, fast.function if fast.library is None else None))
    if libs[0][0] is not None:
        assert libs[0][0] != libs[1][0]
    backend._FAST_CACHE.clear()

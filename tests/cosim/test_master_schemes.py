"""Master on in-process mock blocks: step-order traces, convergence, energy residual, adaptivity, rollback."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.master import Master
from cosim.runs import run_scenario
from demoblocks import two_mass_exact
from cosim.scenario.schema import load_scenario
from cosim.system import build_system

# -- helpers ----------------------------------------------------------------------------------


def global_error(res, **params):
    """Max abs error of x1 and x2 over the communication points against the exact solution."""
    d = res.data()
    ex = two_mass_exact(d["time"], **params)
    return max(np.abs(d["mass1.x"] - ex[:, 0]).max(), np.abs(d["spring.x"] - ex[:, 2]).max())


FAST = {"components.mass1.parameters.substeps": 4, "components.spring.parameters.substeps": 4}


def run(H, scheme="gauss-seidel", ext="constant", stop=2.0, **extra):
    ov = dict(FAST, **{"experiment.extrapolation": ext, "experiment.stop_time": stop}, **extra)
    return run_scenario(TWO_MASS, ov, None, step_size=H, master=scheme)


# -- step-order traces -------------------------------------------------------------------------

def _pair(tmp_path, scheme, multiples=(1, 1), order=None):
    text = f"""
system:
  components:
    a: {{block: "benchmarks.trivial:Integrator", step_multiple: {multiples[0]}}}
    b: {{block: "benchmarks.trivial:Integrator", step_multiple: {multiples[1]}}}
  connections:
    - {{from: a.y, to: b.u}}
    - {{from: b.y, to: a.u}}
{"  order: " + str(order) if order else ""}
experiment: {{stop_time: 0.4, step_size: 0.1, master: {scheme}}}
"""
    p = tmp_path / "pair.yaml"
    p.write_text(text)
    sc = load_scenario(p)
    trace = []
    m = Master.from_scenario(sc, build_system(sc), trace=trace)
    m.run()
    return [(e, c, round(t, 9), round(h, 9)) for e, c, t, h in trace]


def test_jacobi_sets_all_inputs_then_steps_all(tmp_path):
    tr = _pair(tmp_path, "jacobi")
    assert tr[:4] == [("set", "a", 0.0, 0.1), ("set", "b", 0.0, 0.1),
                      ("step", "a", 0.0, 0.1), ("step", "b", 0.0, 0.1)]
    assert len(tr) == 16 and tr[-1] == ("step", "b", 0.3, 0.1)


def test_gauss_seidel_interleaves_in_order(tmp_path):
    tr = _pair(tmp_path, "gauss-seidel", order=["b", "a"])
    assert tr[:4] == [("set", "b", 0.0, 0.1), ("step", "b", 0.0, 0.1),
                      ("set", "a", 0.0, 0.1), ("step", "a", 0.0, 0.1)]


def test_multirate_slow_component_steps_every_m_base_steps(tmp_path):
    tr = _pair(tmp_path, "gauss-seidel", multiples=(2, 1))
    steps = [(c, t, h) for e, c, t, h in tr if e == "step"]
    assert steps == [("a", 0.0, 0.2), ("b", 0.0, 0.1), ("b", 0.1, 0.1),
                     ("a", 0.2, 0.2), ("b", 0.2, 0.1), ("b", 0.3, 0.1)]


def test_gauss_seidel_passes_new_outputs_jacobi_delays(tmp_path):
    # a: x' = 1 (u held at b.y=0 with k=0 -> stays), use values: after one step GS b sees a's new y
    for scheme, expect in (("jacobi", 0.0), ("gauss-seidel", 0.1)):
        p = tmp_path / f"{scheme}.yaml"
        p.write_text(f"""
system:
  components:
    a: {{block: "benchmarks.trivial:Integrator", parameters: {{x0: 0.0, k: 0.0}}}}
    src: {{block: "benchmarks.trivial:Integrator", parameters: {{x0: 1.0}}}}
    b: {{block: "benchmarks.trivial:Integrator"}}
  connections:
    - {{from: src.y, to: a.u}}
    - {{from: a.y, to: b.u}}
experiment: {{stop_time: 0.1, step_size: 0.1, master: {scheme}}}
""")
        sc = load_scenario(p)
        res = Master.from_scenario(sc, build_system(sc)).run()
        # b integrates a.y over the first step: a.y(0)=0 (Jacobi) or a.y(0.1)=0.1 (GS, a first)
        assert res.data()["b.y"][-1] == pytest.approx(0.1 * expect)


# -- convergence -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def errors():
    Hs = (0.02, 0.01, 0.005)
    return Hs, {(s, e): [global_error(run(H, s, e)) for H in Hs]
                for s in ("jacobi", "gauss-seidel") for e in ("constant", "linear")}


def _orders(errs):
    return [np.log2(a / b) for a, b in zip(errs, errs[1:])]


def test_first_order_with_constant_extrapolation(errors):
    _, e = errors
    for scheme in ("jacobi", "gauss-seidel"):
        for p in _orders(e[(scheme, "constant")]):
            assert 0.9 < p < 1.25, (scheme, e[(scheme, "constant")])


def test_linear_extrapolation_makes_both_schemes_second_order(errors):
    _, e = errors
    for scheme in ("jacobi", "gauss-seidel"):
        for p in _orders(e[(scheme, "linear")]):
            assert 1.8 < p < 2.2, (scheme, e[(scheme, "linear")])


def test_gauss_seidel_beats_jacobi(errors):
    _, e = errors
    for ext in ("constant", "linear"):
        for gs, ja in zip(e[("gauss-seidel", ext)], e[("jacobi", ext)]):
            assert gs < 0.5 * ja, ext


def test_energy_residual_at_the_bond_shrinks_with_H():
    res = [run(H).energy_residual_J["coupling"] for H in (0.02, 0.01, 0.005)]
    assert res[0] > res[1] > res[2] > 0
    assert all(0.8 < np.log2(a / b) < 1.3 for a, b in zip(res, res[1:]))


# -- adaptive ------------------------------------------------------------------------------------

def test_adaptive_meets_error_with_fewer_steps_than_fixed():
    # strongly damped: the coupling error matters early, large steps suffice later
    damp = {"components.mass1.parameters.c": 2.0, "components.spring.parameters.c": 2.0}
    params = dict(c1=2.0, c2=2.0)
    target = 7e-4
    H, fixed = 0.008, None
    while True:  # the largest fixed step (halving) that meets the target
        r = run(H, stop=6.0, **damp)
        if global_error(r, **params) <= target:
            fixed = r
            break
        H /= 2
    ada = run(0.0005, stop=6.0, **damp, **{"experiment.adaptive.enabled": True,
                                           "experiment.adaptive.tolerance": 1e-2,
                                           "experiment.adaptive.h_max": 0.1})
    assert ada.status == "ok" and ada.rejected_steps > 0
    assert global_error(ada, **params) <= target
    assert ada.steps < fixed.steps
    assert sum(ada.component_steps.values()) < sum(fixed.component_steps.values())


def test_adaptive_energy_tolerance_rejects_and_shrinks_steps():
    base = {"experiment.adaptive.enabled": True, "experiment.adaptive.tolerance": 1.0,
            "experiment.adaptive.h_max": 0.05}
    loose = run(0.0005, stop=1.0, **base)
    tight = run(0.0005, stop=1.0, **base, **{"experiment.adaptive.energy_tolerance": 1e-6})
    assert tight.steps > loose.steps
    assert tight.energy_residual_J["coupling"] < loose.energy_residual_J["coupling"]


# -- rollback ------------------------------------------------------------------------------------

def test_rollback_restores_bitwise_in_process():
    sc = load_scenario(TWO_MASS, dict(FAST, **{"experiment.stop_time": 1.0}))
    m = Master.from_scenario(sc, build_system(sc))
    m.initialize()
    m.advance(100)
    s = m.save_state()
    m.advance(50)
    y1 = list(m.y)
    m.restore_state(s)
    assert m.steps == 100
    m.advance(50)
    assert m.y == y1   # bitwise


# -- multi-rate demo and the counted time grid ---------------------------------------------------

def test_multirate_controller_holds_its_output_over_ten_plant_steps():
    res = run_scenario(MULTIRATE, {"experiment.stop_time": 0.1})
    assert res.component_steps == {"controller": 10, "plant": 100}
    F = res.data()["controller.F"]
    for j in range(10):   # rows 1+10j .. 10+10j: one controller sample each
        block = F[1 + 10 * j: 11 + 10 * j]
        assert np.all(block == block[0])
    assert len(set(F[1:].tolist())) == 10


from hypothesis import given, settings, strategies as st  # noqa: E402
from tests.support import MULTIRATE, TWO_MASS


@settings(max_examples=25, deadline=None)
@given(t0=st.floats(-10, 10), h=st.floats(1e-4, 0.3), n=st.integers(1, 40))
def test_time_grid_is_counted_not_summed(tmp_path_factory, t0, h, n):
    p = tmp_path_factory.mktemp("grid") / "g.yaml"
    p.write_text(f"""
system:
  components:
    a: {{block: "benchmarks.trivial:Integrator"}}
experiment: {{start_time: {t0!r}, stop_time: {t0 + n * h!r}, step_size: {h!r}}}
""")
    sc = load_scenario(p)
    if not sc.experiment.stop_time > sc.experiment.start_time:
        return
    res = Master.from_scenario(sc, build_system(sc)).run()
    t = res.data()["time"]
    k = np.arange(len(t))
    assert np.array_equal(t, t0 + k * h)
    assert t[-1] >= sc.experiment.stop_time - 1e-9 * h


def test_plain_exchange_matches_the_method_exchange_bit_for_bit():
    """The fixed-step loop's bound Gauss-Seidel exchange (constant extrapolation, no trace, no
    watchdog) gives the table and step counts of the exchange through the master's primitives."""
    sc = load_scenario(TWO_MASS, dict(FAST, **{"experiment.stop_time": 0.3}))
    out = []
    for plain in (True, False):
        m = Master.from_scenario(sc, build_system(sc))
        if not plain:
            m.read = m.read     # an instance attribute: the loop keeps the master's primitives
        assert m.algorithm.plain(m) is plain
        res = m.run()
        assert res.status == "ok"
        out.append((res.recorder.array(), res.component_steps))
    assert out[0][1] == out[1][1]
    assert out[0][0].tobytes() == out[1][0].tobytes()

"""libcosim and fmpy's SSP simulator run the exported case-2 archive (the paper's vector-port
system) with the numbers of `cosim run case2 --master jacobi --use fmu`.

libcosim's fixed-step algorithm initialises every FMU, reads and propagates outputs in
Initialization Mode (each FMU computes them from the inputs set so far), then steps all FMUs on
the outputs of the previous communication point: cosim's Jacobi scheme with its initialisation in
``init_order``, which the archive's start values reproduce (docs/design.md, SSP exchange).
fmpy's simulator steps the same way once :func:`cosim.interop.fmpy_ssp.simulate_ssp` gives it
the archive's parameter values, String ones included, and the start values of the connectors.
"""
import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.cli import main

pytestmark = pytest.mark.fmu
STEPS = 600          # 0.6 s at h = 1 ms


@pytest.fixture(scope="module")
def case2(fmu_dir, tmp_path_factory):
    from cosim.cli.build import build_all

    fmus = dict(zip(("PlantProbe", "Controller"), build_all(["PlantProbe", "Controller"], fmu_dir)))
    d = tmp_path_factory.mktemp("case2-libcosim")
    sets = ["--set", f"components.plant.fmu={fmus['PlantProbe']}",
            "--set", f"components.controller.fmu={fmus['Controller']}"]
    assert main(["export", "case2", "--ssp", str(d / "case2.ssp"), *sets]) == 0
    runs = {}
    for scheme in ("jacobi", "gauss-seidel"):
        out = d / scheme
        assert main(["run", "case2", "--use", "fmu", *sets, "--master", scheme, "--stop-time",
                     str(STEPS * 1e-3), "-q", "--no-criteria", "--out", str(out)]) == 0
        runs[scheme] = pq.read_table(out / "results.parquet").to_pydict()
    return d / "case2.ssp", runs


@pytest.fixture(scope="module")
def libcosim_run(case2):
    return _libcosim(case2[0], STEPS)


def _libcosim(ssp, steps):
    cosim_exec = pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = cosim_exec.CosimExecution.from_ssp_file(str(ssp), step_size=int(1e6))   # ns
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    cols = {}
    for inst in ("plant", "controller"):
        i = ex.slave_index_from_instance_name(inst)
        for v in ex.slave_variables(i):
            if v.type == 0 and v.causality == 2:      # Real outputs
                cols[f"{inst}.{v.name.decode()}"] = (i, v.reference)
    got = {n: [] for n in cols}
    for _ in range(steps):
        assert ex.step()
        for n, (i, r) in cols.items():
            got[n].append(obs.last_real_values(i, [r])[0])
    return {n: np.asarray(x) for n, x in got.items()}


def test_libcosim_agrees_with_cosims_jacobi_run_on_case2(case2, libcosim_run):
    got, ref = libcosim_run, case2[1]["jacobi"]
    common = [n for n in got if n in ref]
    assert len(common) >= 60 and "plant.probe.position[1]" in common and "plant.sensor.force[1]" in common
    # libcosim's row k is the state after its k-th step: cosim's row k (row 0 is t0).
    # libcosim counts time in integer nanoseconds and hands doStep t and h converted from them
    # (h = 0.0009999999999999992 s at t = 8 ms), cosim t_k = t0 + k h: the round-off differences
    # stay near 1e-13 over the run; 1e-10 (0.1 nm, 0.1 nN, ...) is far below any physical effect
    # and far below the Gauss-Seidel difference checked next.
    for n in common:
        np.testing.assert_allclose(got[n], np.asarray(ref[n][1:STEPS + 1]), rtol=0, atol=1e-10, err_msg=n)
    x = got["plant.probe.position[1]"]
    assert abs(x[299] - 0.45) > 0.1              # the probe has moved round the object
    assert np.max(np.abs(got["plant.sensor.force[1]"])) > 1.0   # in contact


def test_the_comparison_fails_against_the_gauss_seidel_run(case2, libcosim_run):
    # case2's own scheme (Gauss-Seidel: the plant steps on the commands of the same step) is not
    # libcosim's: the same comparison fails by far more than its tolerance
    gs = case2[1]["gauss-seidel"]
    x = libcosim_run["plant.probe.position[1]"]
    assert np.max(np.abs(x - np.asarray(gs["plant.probe.position[1]"][1:STEPS + 1]))) > 1e-5


def test_fmpys_own_simulator_cannot_set_case2s_string_parameters(case2):
    from fmpy.ssp.simulation import simulate_ssp

    from cosim.interop.fmpy_ssp import parameter_set

    ps = parameter_set(case2[0])
    by_name = {p.name: p for p in ps.parameters}
    assert by_name["plant.tissue.environment"].value == "irregular"
    assert by_name["controller.force.schedule_from_contact"].value == 0.0   # SSV "false"
    with pytest.raises(Exception, match="Unsupported type: String"):
        simulate_ssp(str(case2[0]), stop_time=0.002, step_size=0.001, parameter_set=ps)


def test_fmpys_simulator_agrees_with_cosims_jacobi_run_on_case2(case2):
    import fmpy.ssp.simulation as sim

    from cosim.interop.fmpy_ssp import simulate_ssp

    own = sim.set_value, sim.instantiate_fmu
    r = simulate_ssp(case2[0], stop_time=STEPS * 1e-3, step_size=1e-3)
    assert (sim.set_value, sim.instantiate_fmu) == own          # fmpy's module as it was
    ref = case2[1]["jacobi"]
    common = [n for n in r.dtype.names if n in ref and n != "time"]
    assert len(r) >= STEPS and len(common) >= 60
    # fmpy's row k holds the values after the step from t_k: cosim's row k + 1. fmpy adds the step
    # to its time each step (t_k off from k h in the last bits): round-off near 1e-13, as libcosim's
    for n in common:
        np.testing.assert_allclose(r[n][:STEPS], np.asarray(ref[n][1:STEPS + 1]), rtol=0, atol=1e-10, err_msg=n)
    gs = case2[1]["gauss-seidel"]
    x = r["plant.probe.position[1]"][:STEPS]
    assert np.max(np.abs(x - np.asarray(gs["plant.probe.position[1]"][1:STEPS + 1]))) > 1e-5
    assert np.max(np.abs(r["plant.sensor.force[1]"])) > 1.0

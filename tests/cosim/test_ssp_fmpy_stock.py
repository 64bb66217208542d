"""fmpy's own SSP simulator (``fmpy.ssp.simulation.simulate_ssp``, no wrapper, no parameter set)
runs both exported Panda-free and Panda scenarios to their end with the contact force of
``cosim run`` (docs/design.md, SSP exchange): the archive's FMUs carry the scenario's values as
their start values, keep them over the first step when fmpy sets every input to 0, and a second
archive loads in the same process after fmpy has deleted the first one's folder."""
from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.cli import main

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.fmu
#: N: fmpy against `cosim run` (Gauss-Seidel) after the start-up
TOLERANCE_N = 0.05
START_UP_S = 0.5
#: liver-scan's reading unquantised: fmpy's own loop is Jacobi (each FMU steps on the others'
#: outputs of the step before; cosim runs liver-scan Gauss-Seidel), so the two part by up to
#: 0.02 N once the arm moves at the tare's end, and a quantised reading turns that into whole
#: 1/16 N steps of its closed loop
UNQUANTISED = {"liver-scan": ("--set", "components.plant.parameters.sensor.force_resolution=0",
                              "--set", "components.plant.parameters.sensor.torque_resolution=0")}


@pytest.fixture(scope="module")
def archives(fmu_dir, tmp_path_factory):
    from cosim.cli.build import build_all

    fmus = dict(zip(("PlantProbe", "PlantPanda", "Controller"),
                    build_all(["PlantProbe", "PlantPanda", "Controller"], fmu_dir)))
    d = tmp_path_factory.mktemp("stock-fmpy")
    out = {}
    for name, plant, stop in (("case2", "PlantProbe", 6.0), ("liver-scan", "PlantPanda", 13.0)):
        sets = ["--set", f"components.plant.fmu={fmus[plant]}",
                "--set", f"components.controller.fmu={fmus['Controller']}", *UNQUANTISED.get(name, ())]
        ssp = d / f"{name}.ssp"
        assert main(["export", name, "--ssp", str(ssp), *sets]) == 0
        run = d / f"{name}-run"
        assert main(["run", name, "--use", "fmu", *sets, "--stop-time", str(stop), "-q", "--no-criteria",
                     "--no-prediction", "--out", str(run)]) == 0
        out[name] = (ssp, pq.read_table(run / "results.parquet").to_pydict(), stop)
    return out


def _stock(ssp: Path, stop: float, *more: Path) -> list[dict]:
    """fmpy's simulate_ssp in a fresh process (nothing of cosim imported), on ``ssp`` then on
    each of ``more``; the contact force and time of each."""
    code = ("import json, sys\n"
            "from fmpy.ssp.simulation import simulate_ssp\n"
            "out = []\n"
            "for p, stop in json.loads(sys.argv[1]):\n"
            "    r = simulate_ssp(p, stop_time=stop, step_size=1e-3)\n"
            "    out.append({'time': r['time'].tolist(), 'force': r['plant.contact.force_normal'].tolist()})\n"
            "print(json.dumps(out))\n")
    todo = [(str(ssp), stop)] + [(str(m), 0.05) for m in more]
    p = subprocess.run([sys.executable, "-c", code, json.dumps(todo)], capture_output=True, text=True,
                       timeout=600, cwd="/")
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", ["case2", "liver-scan"])
def test_fmpy_runs_the_archive_to_its_end_with_cosims_force(archives, name):
    ssp, ref, stop = archives[name]
    got = _stock(ssp, stop)[0]
    t_end = ref["time"][-1]
    # row k of fmpy holds the values after the step from t_k
    t = np.asarray(got["time"]) + 1e-3
    assert t[-1] == pytest.approx(t_end, abs=2e-3)
    f_ref = np.interp(t, ref["time"], ref["plant.contact.force_normal"])
    after = t >= START_UP_S
    diff = np.abs(np.asarray(got["force"]) - f_ref)[after]
    print(f"{name}: {len(t)} steps in fmpy, |F_fmpy - F_cosim| <= {diff.max():.4g} N after {START_UP_S} s")
    assert diff.max() <= TOLERANCE_N
    assert max(ref["plant.contact.force_normal"]) > 4.0           # it pressed, as cosim run does


def test_a_second_archive_loads_in_the_same_process(archives):
    """case2's plant then the Panda's: the second imports plant modules the first never did,
    from its own folder, the first one's deleted by fmpy."""
    (case2, _, _), (liver, _, _) = archives["case2"], archives["liver-scan"]
    runs = _stock(case2, 0.05, liver, case2)
    assert [len(r["time"]) for r in runs] == [50, 50, 50]


def test_archived_fmus_carry_the_scenarios_values(archives):
    ssp, _, _ = archives["case2"]
    with zipfile.ZipFile(ssp) as z:
        plant = [n for n in z.namelist() if n.endswith(".fmu") and "Plant" in n][0]
        import io

        with zipfile.ZipFile(io.BytesIO(z.read(plant))) as f:
            values = json.loads(f.read("resources/start_values.json"))
            md = f.read("modelDescription.xml").decode()
    assert values["tissue.environment"] == "irregular"                  # a String, set by the FMU itself
    assert 'name="tissue.environment"' in md and 'start="irregular"' in md
    assert any(k.startswith("probe.position_cmd") for k in values)        # an input's start value


def test_inputs_set_by_the_importer_stand(archives, tmp_path):
    """Only an importer's all-zero first inputs are replaced by the archive's start values:
    inputs it sets to anything else are its own."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    ssp, _, _ = archives["case2"]
    with zipfile.ZipFile(ssp) as z:
        member = [n for n in z.namelist() if n.endswith(".fmu") and "Plant" in n][0]
        (tmp_path / "p.fmu").write_bytes(z.read(member))
    md = read_model_description(str(tmp_path / "p.fmu"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inputs = [v.name for v in md.modelVariables if v.causality == "input" and v.type == "Real"]

    def position_after_a_step(value):
        d = extract(str(tmp_path / "p.fmu"))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="plant")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        start = fmu.getReal([vr[n] for n in inputs])
        fmu.setReal([vr[n] for n in inputs], [value(n, s) for n, s in zip(inputs, start)])
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
        pos = fmu.getReal([vr[f"probe.position[{i}]"] for i in (1, 2, 3)])
        fmu.terminate()
        fmu.freeInstance()
        return np.asarray(pos), np.asarray(start)

    zeros, start = position_after_a_step(lambda n, s: 0.0)
    same, _ = position_after_a_step(lambda n, s: s)
    assert np.allclose(zeros, same)                     # all zeros: the start values kept
    moved, _ = position_after_a_step(lambda n, s: s + 0.01 if n.startswith("probe.position_cmd") else s)
    assert not np.allclose(moved, same)                 # the importer's own inputs stand


def test_the_bindings_in_the_types_fmpy_sets(archives):
    """Passed to fmpy's own simulator, the archive's bindings without their Strings set the
    same scenario as the FMUs' start values do (with the Strings, fmpy's set_value fails)."""
    from cosim.interop.fmpy_ssp import parameter_set

    ssp, _, _ = archives["case2"]
    ps = parameter_set(ssp, strings=False)
    assert ps.parameters and {p.type for p in ps.parameters} <= {"Real", "Integer", "Boolean"}
    code = ("import sys, pickle\n"
            "from fmpy.ssp.simulation import simulate_ssp\n"
            "from cosim.interop.fmpy_ssp import parameter_set\n"
            "a = simulate_ssp(sys.argv[1], stop_time=0.3, step_size=1e-3)\n"
            "b = simulate_ssp(sys.argv[1], stop_time=0.3, step_size=1e-3, "
            "parameter_set=parameter_set(sys.argv[1], strings=False))\n"
            "print(abs(a['plant.contact.force_normal'] - b['plant.contact.force_normal']).max())\n")
    p = subprocess.run([sys.executable, "-c", code, str(ssp)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    assert float(p.stdout.strip().splitlines()[-1]) == 0.0

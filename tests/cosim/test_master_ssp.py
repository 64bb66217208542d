"""SSP .ssd export/import of a scenario's system round-trips."""
import yaml

from cosim.runs import run_scenario
from cosim.scenario.schema import load_scenario
from cosim.interop.ssp_export import export_ssd
from cosim.scenario.ssd import import_ssd
from tests.support import MULTIRATE


def test_ssd_round_trip_runs_identically(tmp_path):
    sc = load_scenario(MULTIRATE, {"experiment.stop_time": 0.05})
    ssd = export_ssd(sc, tmp_path / "demo.ssd")
    try:  # valid against the SSP 1.0 schema shipped with fmpy (needs lxml)
        from lxml import etree
        from fmpy.ssp.ssd import validate_tree
    except ImportError:
        pass
    else:
        validate_tree(etree.parse(str(ssd)).getroot(), "SystemStructureDescription.xsd")
    data = import_ssd(ssd)
    assert data["experiment"]["start_time"] == 0.0 and data["experiment"]["stop_time"] == 0.05
    assert data["experiment"]["step_size"] == sc.experiment.step_size   # cosim's annotation
    p = tmp_path / "from-ssd.yaml"
    p.write_text(yaml.safe_dump(data))
    back = load_scenario(p)
    assert back.system == sc.system
    a, b = run_scenario(sc.path, {"experiment.stop_time": 0.05}), run_scenario(p)
    assert (a.data()["plant.x"] == b.data()["plant.x"]).all()

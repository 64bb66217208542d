import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# child processes the tests start (the cosim CLI, sweep runs, FMU builds) import the test blocks
# (tests.support.blocks) and the demo blocks (examples/demoblocks.py) as this process does
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(ROOT), str(ROOT / "examples")]
    + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """A per-session folder for FMUs built by tests (never the user's fmus/)."""
    return tmp_path_factory.mktemp("fmus")

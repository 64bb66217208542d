import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# child processes the tests start (cosim CLI, sweep workers) find tests/support and examples/ too
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(ROOT / "tests"), str(ROOT / "examples")]
    + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """A per-session folder for FMUs built by tests (never the user's fmus/)."""
    return tmp_path_factory.mktemp("fmus")

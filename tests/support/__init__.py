"""Test scaffolding: test blocks, synthetic run folders, the browser check, stability helpers."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
#: the example scenarios of the master (demo blocks in examples/demoblocks.py)
TWO_MASS = str(EXAMPLES / "two-mass.yaml")
MULTIRATE = str(EXAMPLES / "multirate-demo.yaml")

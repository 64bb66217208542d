"""Test scaffolding: test blocks, synthetic run folders, the browser check, stability helpers."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
#: the example scenarios of the master (demo blocks in examples/demoblocks.py)
TWO_MASS = str(EXAMPLES / "two-mass.yaml")
MULTIRATE = str(EXAMPLES / "multirate-demo.yaml")

#: a scenario whose block raises at t = 0.05 s (a failed run with results up to then)
FAILING_AT_50MS = """
system:
  components:
    src: {block: "benchmarks.trivial:Integrator", parameters: {x0: 1.0}}
    f: {block: "tests.support.blocks:Failing", parameters: {fail_at: 0.05}}
  connections:
    - {from: src.y, to: f.u}
experiment: {stop_time: 0.1, step_size: 0.01}
"""

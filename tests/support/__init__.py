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


def first_stderr_line(proc, timeout: float = 120.0) -> str:
    """The first line ``proc`` (a Popen with ``stderr=PIPE, text=True``) writes to stderr, or
    AssertionError after ``timeout`` s with the child killed (a child that never starts stepping
    fails its test instead of blocking it)."""
    import threading

    line: list[str] = []
    reader = threading.Thread(target=lambda: line.append(proc.stderr.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    if reader.is_alive():
        proc.kill()
        proc.wait()
        raise AssertionError(f"no line on stderr within {timeout} s: {proc.args}")
    return line[0]

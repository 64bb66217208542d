"""Run a scenario through the ``cosim`` command (a subprocess) and read back what it wrote."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from tests.support import ROOT


def run_cli(scenario: str, out: Path, stop: float | None = None, *sets: str,
            criteria: bool = True) -> tuple[dict, dict[str, np.ndarray]]:
    """``cosim run scenario --out out [--stop-time stop] [--set s ...]``, which must exit 0;
    returns ``(metrics.json, {column: array})``. ``criteria=False`` passes ``--no-criteria``."""
    args = [sys.executable, "-m", "cosim.cli", "run", scenario, "-q", "--out", str(out)]
    if stop is not None:
        args += ["--stop-time", str(stop)]
    if not criteria:
        args.append("--no-criteria")
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"{scenario} {sets}: exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    metrics = json.loads((Path(out) / "metrics.json").read_text())
    tab = pq.read_table(Path(out) / "results.parquet")
    return metrics, {n: tab.column(n).to_numpy(zero_copy_only=False) for n in tab.column_names}

"""SHA-256 of ``results.parquet``'s data columns for short runs of the named scenarios and the
examples, with in-process blocks and with every component as its FMU (acceptance criteria off: a short run
of a named scenario fails them, and its digest is what matters here).

A change that must leave behaviour unchanged prints the same lines before and after::

    .venv/bin/cosim build && .venv/bin/python scripts/result_hashes.py
"""
from __future__ import annotations

import hashlib
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
COSIM = str(Path(sys.executable).with_name("cosim"))
#: (scenario, stop time in s, component sources)
RUNS = [("case1", 2.0, ("block", "fmu")), ("case2", 3.0, ("block", "fmu")),
        ("liver-scan", 1.5, ("block", "fmu")),
        (str(ROOT / "examples" / "two-mass.yaml"), 2.0, ("block",)),
        (str(ROOT / "examples" / "multirate-demo.yaml"), 2.0, ("block",))]


def data_hash(results: Path) -> tuple[int, int, str]:
    """(rows, columns, SHA-256 of every column's name and float64 bytes, in file order)."""
    t = pq.read_table(results)
    h = hashlib.sha256()
    for name in t.column_names:
        h.update(name.encode())
        h.update(np.ascontiguousarray(t.column(name).to_numpy()).tobytes())
    return t.num_rows, t.num_columns, h.hexdigest()


def main() -> int:
    bad = 0
    with tempfile.TemporaryDirectory(prefix="cosim_hashes_") as tmp:
        for scenario, stop, uses in RUNS:
            label = Path(scenario).stem
            for use in uses:
                out = Path(tmp) / f"{label}-{use}"
                r = subprocess.run([COSIM, "run", scenario, "--stop-time", str(stop), "--use", use,
                                    "--no-criteria", "--out", str(out), "-q"], capture_output=True, text=True)
                if r.returncode != 0:
                    bad += 1
                    print(f"{label:16s} {use:6s} exit {r.returncode}: {r.stderr.strip()[-200:]}")
                    continue
                rows, cols, digest = data_hash(out / "results.parquet")
                print(f"{label:16s} {use:6s} {rows:6d} rows {cols:3d} cols {digest}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

"""Execute a notebook's code cells in order in one namespace, as a kernel would (no Jupyter needed)."""
from __future__ import annotations

import ast
import json
from pathlib import Path
from typing import Any


def run_notebook(path: Path | str) -> list[Any]:
    """The value of each code cell's last expression (None where it ends in a statement)."""
    nb = json.loads(Path(path).read_text())
    ns: dict[str, Any] = {"__name__": "__main__"}
    values = []
    for i, cell in enumerate(c for c in nb["cells"] if c["cell_type"] == "code"):
        tree = ast.parse("".join(cell["source"]), filename=f"{path}[{i}]")
        last = tree.body.pop() if tree.body and isinstance(tree.body[-1], ast.Expr) else None
        exec(compile(tree, f"{path}[{i}]", "exec"), ns)
        values.append(eval(compile(ast.Expression(last.value), f"{path}[{i}]", "eval"), ns)
                      if last is not None else None)
    return values

"""The dependency rule of docs/architecture.md, checked on the source's import graph."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: package -> the project packages it may import (besides itself)
ALLOWED = {
    "cosim": set(),
    "robots": {"cosim"},
    "plant": {"cosim", "robots"},
    "controller": {"cosim", "robots"},
    "analysis": {"cosim", "robots", "plant", "controller"},
    "benchmarks": {"cosim", "robots", "plant", "controller"},
}
PROJECT = set(ALLOWED) | {"demoblocks", "tests", "examples"}


def imports_of(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports (absolute imports, at any depth)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def violations(root: Path = ROOT) -> list[str]:
    out = []
    for pkg, allowed in ALLOWED.items():
        for path in sorted((root / pkg).rglob("*.py")):
            bad = (imports_of(path) & PROJECT) - allowed - {pkg}
            out += [f"{path.relative_to(root)} imports {b}" for b in sorted(bad)]
    return out


def test_every_package_imports_only_the_layers_below_it():
    assert violations() == []


@pytest.mark.parametrize("pkg, target", [("cosim", "plant"), ("cosim", "controller"), ("cosim", "analysis"),
                                         ("plant", "controller"), ("controller", "plant"),
                                         ("robots", "plant"), ("plant", "benchmarks")])
def test_a_forbidden_import_is_found(tmp_path, pkg, target):
    """The check fails on a tree where one lower layer imports a higher one (or a sibling)."""
    for p in ALLOWED:
        (tmp_path / p).mkdir()
        (tmp_path / p / "__init__.py").write_text("")
    (tmp_path / pkg / "leak.py").write_text(f"def f():\n    from {target}.x import y\n    return y\n")
    assert violations(tmp_path) == [f"{pkg}/leak.py imports {target}"]

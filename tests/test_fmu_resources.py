"""An FMU carries the project packages its blocks run, and of ``cosim`` only the modules in
``cosim.fmi.metadata.COSIM_RESOURCES``: every ``cosim`` module that plant, controller or robots
import, directly or through those modules, must be among them. An import guarded by ``except
ImportError`` (a native piece the FMU's copy does without) is not needed."""
from __future__ import annotations

import ast
from pathlib import Path

from cosim.fmi.metadata import COSIM_RESOURCES

ROOT = Path(__file__).resolve().parents[1]
FMU_PACKAGES = ("plant", "controller", "robots")


def _guarded(tree: ast.AST) -> set[int]:
    """ids of the import nodes inside a ``try`` that catches ImportError."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(
                isinstance(h.type, ast.Name) and h.type.id in ("ImportError", "ModuleNotFoundError")
                for h in node.handlers):
            for stmt in node.body:
                out.update(id(n) for n in ast.walk(stmt) if isinstance(n, (ast.Import, ast.ImportFrom)))
    return out


def cosim_imports(path: Path) -> set[str]:
    """The ``cosim`` modules (dotted) that ``path`` imports unguarded, at any depth."""
    tree = ast.parse(path.read_text(), filename=str(path))
    skip = _guarded(tree)
    names: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names if a.name.split(".")[0] == "cosim")
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] == "cosim":
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def _file(root: Path, dotted: str) -> Path | None:
    rel = Path(*dotted.split("."))
    for p in (root / rel.with_suffix(".py"), root / rel / "__init__.py"):
        if p.is_file():
            return p
    return None


def missing_resources(root: Path = ROOT, resources=COSIM_RESOURCES) -> list[str]:
    """The ``cosim`` files the FMU packages reach that the FMU's resources leave out."""
    todo = [p for pkg in FMU_PACKAGES for p in sorted((root / pkg).rglob("*.py"))]
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        for name in cosim_imports(path):
            f = _file(root, name)
            if f is not None and f not in seen:
                seen.add(f)
                todo.append(f)
    have = {root / "cosim" / r for r in resources}
    return sorted(str(f.relative_to(root)) for f in seen - have)


def test_the_fmu_resources_hold_every_cosim_module_the_blocks_import():
    assert missing_resources() == []


def test_a_module_left_out_of_the_resources_is_found(tmp_path):
    """A controller that imports a results helper, and the helper's own import, are found; a
    guarded import is not."""
    for rel, text in {"cosim/__init__.py": "", "cosim/block.py": "",
                      "cosim/results/__init__.py": "",
                      "cosim/results/columns.py": "from cosim.results import units\n",
                      "cosim/results/units.py": "",
                      "cosim/native.py": "",
                      "controller/__init__.py": "",
                      "controller/law.py": ("from cosim.block import Block\n"
                                            "from cosim.results.columns import PHASES\n"
                                            "try:\n    import cosim.native\nexcept ImportError:\n"
                                            "    pass\n"),
                      "plant/__init__.py": "", "robots/__init__.py": ""}.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    assert missing_resources(tmp_path, ("__init__.py", "block.py")) == [
        "cosim/results/__init__.py", "cosim/results/columns.py", "cosim/results/units.py"]

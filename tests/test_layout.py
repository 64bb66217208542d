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


# -- import circles ---------------------------------------------------------------------------
def module_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """``module -> the project modules it imports``, at any depth (inside functions and
    ``TYPE_CHECKING`` blocks too). ``from pkg import name`` is an arrow to ``pkg.name`` when that is
    a module, else to ``pkg`` (its ``__init__``)."""
    mods: dict[str, Path] = {}
    for pkg in ALLOWED:
        for path in (root / pkg).rglob("*.py"):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            mods[".".join(parts)] = path

    def owner(name: str | None) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for mod, path in mods.items():
        out: set[str] = set()
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                out.update(filter(None, (owner(a.name) for a in node.names)))
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                for a in node.names:
                    target = f"{base}.{a.name}" if base else a.name
                    out.add(target if target in mods else owner(base))
        out.discard(mod)
        out.discard(None)
        graph[mod] = out
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    import sys
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(graph) + 100))
    try:
        for v in sorted(graph):
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(limit)
    return found


def folder_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Circles at every folder level: within each package, its modules and its sub-packages (each
    drawn as one node holding everything below it) must import one another one way only."""
    found = []
    packages = {m.rpartition(".")[0] for m in graph} | set(graph)
    for pkg in sorted(p for p in packages if p):
        def child(m: str) -> str | None:
            if m == pkg or not m.startswith(pkg + "."):
                return None
            return pkg + "." + m[len(pkg) + 1:].split(".")[0]
        level: dict[str, set[str]] = {}
        for a, targets in graph.items():
            ca = child(a)
            if ca is None:
                continue
            level.setdefault(ca, set()).update(cb for b in targets
                                               if (cb := child(b)) is not None and cb != ca)
        found += [[f"{pkg}: {' <-> '.join(c)}"] for c in circles(level)]
    return found


def test_no_import_circle_at_any_level():
    graph = module_graph()
    assert circles(graph) == []
    assert folder_circles(graph) == []


def test_a_circle_is_found(tmp_path):
    """A circle through a function-level import, and one between two sub-packages of a package,
    are both reported."""
    for p in ALLOWED:
        (tmp_path / p).mkdir()
        (tmp_path / p / "__init__.py").write_text("")
    (tmp_path / "cosim" / "a.py").write_text("from cosim import b\n")
    (tmp_path / "cosim" / "b.py").write_text("def f():\n    from cosim.a import x\n")
    for sub in ("p", "q"):
        (tmp_path / "plant" / sub).mkdir()
        (tmp_path / "plant" / sub / "__init__.py").write_text("")
    (tmp_path / "plant" / "p" / "one.py").write_text("from plant.q.two import y\n")
    (tmp_path / "plant" / "q" / "two.py").write_text("import plant.p.three\n")
    (tmp_path / "plant" / "p" / "three.py").write_text("")
    graph = module_graph(tmp_path)
    assert circles(graph) == [["cosim.a", "cosim.b"]]
    assert folder_circles(graph) == [["cosim: cosim.a <-> cosim.b"], ["plant: plant.p <-> plant.q"]]


#: the framework's own layers, bottom up (docs/architecture.md): a part of ``cosim`` imports only
#: parts of the layers below its own
COSIM_LAYERS = (
    {"errors", "paths", "ops", "block", "phases", "prediction", "atomic", "process"},
    {"typed", "compile_cache"},
    {"fmi"},
    {"codegen", "components"},
    {"system"},
    {"results"},
    {"master", "report"},
    {"scenario"},
    {"interop", "runs"},
    {"sweeps"},
    {"certification"},
    {"api", "docgen"},
    {"cli"},
    {"__main__", ""},
)


def cosim_layer_violations(graph: dict[str, set[str]]) -> list[str]:
    layer = {part: i for i, parts in enumerate(COSIM_LAYERS) for part in parts}

    def part(mod: str) -> str | None:
        p = mod.split(".")
        return None if p[0] != "cosim" else (p[1] if len(p) > 1 else "")

    out = []
    for a, targets in sorted(graph.items()):
        pa = part(a)
        if pa is None:
            continue
        for b in sorted(targets):
            pb = part(b)
            if pb is None or pb == pa:
                continue
            if pa not in layer or pb not in layer:
                out.append(f"{a} -> {b}: {pa if pa not in layer else pb!r} is in no layer")
            elif layer[pb] >= layer[pa]:
                out.append(f"{a} -> {b}")
    return out


def test_the_framework_imports_only_its_lower_layers():
    assert cosim_layer_violations(module_graph()) == []


def test_an_import_up_the_framework_layers_is_found():
    graph = {"cosim.results.metrics.force": {"cosim.master.core"}, "cosim.master.core": {"cosim.results"},
             "cosim.newpart": {"cosim.errors"}}
    assert cosim_layer_violations(graph) == ["cosim.newpart -> cosim.errors: 'newpart' is in no layer",
                                             "cosim.results.metrics.force -> cosim.master.core"]


def scheme_literals(root: Path = ROOT) -> list[str]:
    """Places in the product that spell a coupling scheme's name as a string instead of taking it
    from :mod:`cosim.master.schemes` (docstrings and help texts aside)."""
    from cosim.master.schemes import SCHEMES

    out = []
    for pkg in ALLOWED:
        for path in sorted((root / pkg).rglob("*.py")):
            if path.relative_to(root).as_posix() == "cosim/master/schemes.py":
                continue
            tree = ast.parse(path.read_text())
            docs = {id(n.body[0].value) for n in ast.walk(tree)
                    if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
                    and n.body and isinstance(n.body[0], ast.Expr)
                    and isinstance(n.body[0].value, ast.Constant)}
            helps = {id(kw.value) for n in ast.walk(tree) if isinstance(n, ast.Call)
                     for kw in n.keywords if kw.arg == "help"}
            for node in ast.walk(tree):
                if (isinstance(node, ast.Constant) and node.value in SCHEMES
                        and id(node) not in docs | helps):
                    out.append(f"{path.relative_to(root)}:{node.lineno}: {node.value!r}")
    return out


def test_the_scheme_names_are_spelled_once():
    assert scheme_literals() == []

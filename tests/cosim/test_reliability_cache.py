"""The compiled-code cache: an entry is loaded only if its bytes are the ones recorded when it was
built and it lies in the cache; a truncated, garbage or patched library, or an index pointing
elsewhere, is rebuilt (and the fast path kept), never loaded; the subprocess never dies by signal."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from cosim import compile_cache

pytestmark = pytest.mark.skipif(not (shutil.which("cc") or shutil.which("gcc")), reason="no C compiler")

SCRIPT = textwrap.dedent("""
    import sys
    import casadi as ca, numpy as np
    from cosim import codegen
    x = ca.SX.sym("x", 2)
    ff = codegen.fast_function(("reliability-cache", 1),
                               lambda: ca.Function("relcache", [x], [ca.vertcat(x[0] * x[1], ca.sin(x[0]))]))
    ff.x[:] = [0.5, 3.0]
    y = ff()
    print(ff.backend, ff.library, float(y[0]), float(y[1]))
""")


def run(cache):
    env = dict(os.environ, COSIM_CASADI_CACHE=str(cache))
    p = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env,
                       timeout=120)
    assert p.returncode == 0, (p.returncode, p.stderr[-1500:])     # no SIGTRAP / SIGBUS / SIGSEGV
    backend, lib, y0, y1 = p.stdout.split()
    assert float(y0) == 1.5 and float(y1) == pytest.approx(np.sin(0.5), abs=0)
    return backend, Path(lib)


def corruptions(lib: Path, tmp: Path):
    data = lib.read_bytes()
    mid = len(data) // 2
    return {
        "truncated": lambda: lib.write_bytes(data[: len(data) // 3]),
        "garbage": lambda: lib.write_bytes(os.urandom(len(data))),
        "patched code bytes": lambda: lib.write_bytes(data[:mid] + b"\xcc" * 64 + data[mid + 64:]),
        "record removed": lambda: (lib.with_name(lib.name + ".sha256")).unlink(),
        "empty": lambda: lib.write_bytes(b""),
    }


def test_corrupt_entries_are_rebuilt_not_loaded(tmp_path):
    cache = tmp_path / "cache"
    backend, lib = run(cache)
    assert backend == "c" and lib.is_file() and cache in lib.parents
    good = lib.read_bytes()
    for what, spoil in corruptions(lib, tmp_path).items():
        spoil()
        b2, lib2 = run(cache)
        assert b2 == "c" and lib2 == lib, what                  # the fast path, rebuilt
        assert lib.read_bytes() == good, what
        assert compile_cache.verify_cached(lib), what


def test_index_pointing_outside_the_cache_is_ignored(tmp_path):
    cache = tmp_path / "cache"
    _, lib = run(cache)
    outside = tmp_path / "elsewhere.so"
    shutil.copy(lib, outside)
    shutil.copy(lib.with_name(lib.name + ".sha256"), tmp_path / "elsewhere.so.sha256")
    for idx in (cache / "index").glob("*.json"):
        e = json.loads(idx.read_text())
        e["library"] = str(outside)
        idx.write_text(json.dumps(e))
    _, lib2 = run(cache)
    assert lib2 == lib and cache in lib2.parents


def test_verify_cached_says_no_to_a_changed_file(tmp_path):
    x = ca.SX.sym("x", 1)
    cg = ca.CodeGenerator("f.c", {"with_header": False})
    cg.add(ca.Function("vf", [x], [2 * x]))
    src = Path(cg.generate(str(tmp_path) + os.sep))
    lib = compile_cache.compile_cached(src, tmp_path / "c", "vf", cc=compile_cache.find_compiler(),
                                 flags=["-O1", "-fPIC", "-shared"])
    assert compile_cache.verify_cached(lib) and compile_cache.verify_cached(lib, tmp_path / "c")
    assert not compile_cache.verify_cached(lib, tmp_path / "other")
    lib.write_bytes(lib.read_bytes() + b"\0")
    assert not compile_cache.verify_cached(lib)


def test_the_sources_digest_names_exudyn_by_the_version_the_metadata_gives():
    """The compiled laws' on-disk index is keyed by the library versions: Exudyn's is read from its
    module where it is imported and from the installed metadata where it is not, and both give the
    same string, so a process finds the laws another process compiled either way."""
    from importlib.metadata import version

    from cosim import codegen

    pytest.importorskip("exudyn")
    codegen._exudyn_version.cache_clear()
    try:
        assert codegen._exudyn_version() == version("exudyn")
        exu = sys.modules.pop("exudyn")
        try:
            codegen._exudyn_version.cache_clear()
            assert codegen._exudyn_version() == version("exudyn")   # from the metadata
        finally:
            sys.modules["exudyn"] = exu
    finally:
        codegen._exudyn_version.cache_clear()

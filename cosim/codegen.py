"""CasADi code generation and the compiled-code cache.

A law written on :mod:`cosim.ops` becomes a ``casadi.Function`` (:func:`casadi_function`,
:func:`flat_function`), whose generated C is compiled once and evaluated on NumPy buffers
(:class:`FastFunction`, :func:`fast_function`). :func:`compile_cached` compiles any one C file into
a shared library, cached by a hash of source, compiler and flags, in :func:`cache_dir` (also the
home of the FMI runtime's compiled pieces, :mod:`cosim.fmi.runtime`). Each library's SHA-256 is
recorded beside it when built and checked before it is loaded (:func:`verify_cached`); an entry
that does not match is rebuilt.
"""
from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

from cosim.results.atomic import atomic_path, write_atomic

__all__ = ["CompileError", "find_compiler", "compile_cached", "verify_cached", "cache_dir", "casadi_function",
           "flat_function", "FastFunction", "fast_function"]

_CA_TYPES = (ca.SX, ca.MX, ca.DM)


class CompileError(Exception):
    """The C file could not be compiled (the message says why, in one line)."""


def find_compiler(choice: str = "") -> str | None:
    """``choice`` (a command or path) if it exists, else ``cc`` or ``gcc`` on PATH, else None."""
    cc = choice or shutil.which("cc") or shutil.which("gcc")
    return cc if cc and shutil.which(cc) else None


def compile_cached(src: Path, out_dir: Path, stem: str, *, cc: str, flags: Sequence[str],
                   suffix: str = ".so", key_extra: str = "") -> Path:
    """``out_dir/<stem>_<key><suffix>``, compiled from ``src`` unless already there.

    Concurrent builders race harmlessly (each writes its own temporary file, then renames).
    Raises :class:`CompileError`.
    """
    src = Path(src)
    key = hashlib.sha1(src.read_bytes() + " ".join([cc, *flags, key_extra]).encode()).hexdigest()[:16]
    out = Path(out_dir) / f"{stem}_{key}{suffix}"
    if out.is_file() and verify_cached(out):
        return out
    # missing, or not the bytes that were built (truncated, patched, no record): built again and
    # renamed over the old file, so a process that already loaded or is loading it keeps a whole one
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out) as tmp:
            r = subprocess.run([cc, *flags, str(src), "-o", str(tmp), "-lm"], capture_output=True,
                               text=True, timeout=300)
            if r.returncode != 0:
                raise CompileError(f"{cc} failed on {src.name}: "
                                   f"{(r.stderr.strip().splitlines() or ['?'])[-1]}")
            write_atomic(_digest_path(out), _sha256(tmp) + "\n")
    except (OSError, subprocess.SubprocessError) as exc:
        raise CompileError(f"cannot build {src.name} in {out.parent}: {exc}") from None
    return out


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _digest_path(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def verify_cached(lib: Path | str, root: Path | str | None = None) -> bool:
    """True if ``lib`` is a cache entry as built: its SHA-256 equals the one recorded beside it
    (``<lib>.sha256``, written when it was compiled) and, with ``root``, it lies inside ``root``.
    Checked before every load, so a truncated, garbage or patched library is rebuilt, never loaded."""
    lib = Path(lib)
    try:
        if root is not None and Path(root).resolve() not in lib.resolve().parents:
            return False
        want = _digest_path(lib).read_text().strip()
        return lib.is_file() and want == _sha256(lib)
    except (OSError, ValueError):
        return False


def casadi_function(name: str, law: Callable, shapes: Sequence[tuple[int, int] | None],
                    *static: Any, **kw: Any) -> ca.Function:
    """Compile ``law`` into a ``casadi.Function`` with SX inputs of the given shapes.

    ``shapes[i] = (n, m)`` makes argument i symbolic; ``None`` takes the next value from ``static``
    (a numeric constant baked into the function). Outputs: a single value or each element of a
    returned tuple.
    """
    syms, args, it = [], [], iter(static)
    for i, s in enumerate(shapes):
        if s is None:
            args.append(next(it))
        else:
            x = ca.SX.sym(f"x{i}", *s)
            syms.append(x)
            args.append(x)
    out = law(*args, **kw)
    outs = list(out) if isinstance(out, tuple) else [out]
    outs = [o if isinstance(o, _CA_TYPES) else ca.DM(np.asarray(o, dtype=float)) for o in outs]
    return ca.Function(name, syms, outs)


# -- fast evaluation of one compiled law (flat numeric input/output) ------------------------------
def flat_function(name: str, law: Callable, in_shapes: Sequence[tuple[int, int]],
                  n_static_out: int | None = None) -> ca.Function:
    """``law`` (backend generic, taking matrices of ``in_shapes``) as a ``casadi.Function`` with ONE
    flat input ``x`` and ONE flat output ``y``.

    Matrices are packed in NumPy (row-major, C) order on both sides, so a NumPy caller fills ``x``
    with ``A.ravel()`` and reads ``y[a:b].reshape(n, m)`` (views, no transposes). The law's outputs
    (a value or a tuple) are concatenated in order. The law itself is the one the NumPy path runs.
    """
    n = sum(r * c for r, c in in_shapes)
    x = ca.SX.sym("x", n)
    args, o = [], 0
    for r, c in in_shapes:
        blk = x[o:o + r * c]
        args.append(blk if c == 1 else ca.reshape(blk, c, r).T)   # row-major block -> (r, c)
        o += r * c
    out = law(*args)
    outs = list(out) if isinstance(out, tuple) else [out]
    flat = []
    for v in outs:
        v = v if isinstance(v, _CA_TYPES) else ca.DM(np.asarray(v, dtype=float))
        v = ca.SX(v)
        flat.append(ca.vec(v.T) if v.shape[1] > 1 else v)          # row-major
    return ca.Function(name, [x], [ca.vertcat(*flat)], {"cse": True})


def cache_dir(kind: str) -> Path:
    """The compiled-code cache folder for ``kind`` (``casadi``, ``fmu-runtime``):
    ``$XDG_CACHE_HOME/cosim-tissue/<kind>`` (default ``~/.cache``); ``COSIM_CASADI_CACHE``
    overrides the folder of the generated CasADi code."""
    if kind == "casadi" and os.environ.get("COSIM_CASADI_CACHE"):
        return Path(os.environ["COSIM_CASADI_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cosim-tissue" / kind


_CFLAGS = ["-O2", "-fPIC", "-shared", "-fno-fast-math", "-ffp-contract=off"]


def _build_shared(f: ca.Function) -> str | None:
    """Generate C for ``f``, compile it (once, cached by a hash of the source) and return the
    shared library path, or None if no C compiler is available / the build fails.

    ``COSIM_CASADI_CC=0`` disables compiling (in-memory Function); ``COSIM_CASADI_CC=<cc>`` picks
    the compiler (default ``cc``/``gcc``). ``COSIM_CASADI_CACHE`` sets the cache directory.
    """
    import tempfile


    cc = os.environ.get("COSIM_CASADI_CC", "")
    if cc == "0":
        return None
    cc = find_compiler(cc)
    if cc is None:
        return None
    try:
        with tempfile.TemporaryDirectory() as tmp:
            cg = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False, "casadi_real": "double",
                                                    "casadi_int": "long long int"})
            cg.add(f)
            src_path = cg.generate(tmp + os.sep)
            return str(compile_cached(Path(src_path), cache_dir("casadi"), f.name(), cc=cc,
                                      flags=_CFLAGS, key_extra=ca.__version__))
    except (CompileError, RuntimeError):
        return None


class FastFunction:
    """Evaluate a one-input/one-output flat ``casadi.Function`` on NumPy buffers.

    ``ff.x`` (input) and ``ff.y`` (output) are preallocated float64 arrays; ``ff()`` evaluates
    ``y = f(x)`` in place. Backends: ``"c"`` - C code generated by CasADi, compiled at first use into
    a cache directory and called through ctypes (a few microseconds); ``"vm"`` - the in-memory
    ``casadi.Function`` (fallback when no C compiler is available, or ``compile_c=False``).
    """

    def __init__(self, f: ca.Function | None, compile_c: bool = True, library: str | None = None, *,
                 build: Callable[[], ca.Function] | None = None, name: str | None = None,
                 sizes: tuple[int, int] | None = None):
        # f None: a library known from the on-disk index (name, sizes given); ``build`` makes the
        # Function only if the library cannot be used (then the in-memory Function is evaluated)
        self._f, self._build = f, build
        self.name = f.name() if f is not None else name
        n_in, n_out = (f.nnz_in(0), f.nnz_out(0)) if f is not None else sizes
        self.x = np.zeros(n_in)
        self.y = np.zeros(n_out)
        self.backend = "vm"
        self.library = None
        so = (library or (_build_shared(self.function) if f is not None or build else None)) if compile_c else None
        if so is not None:
            try:
                self._bind(so, self.name)
                self.backend = "c"
                self.library = so
            except (OSError, AttributeError):
                pass
        if self.backend == "vm":
            self._call = self._call_vm

    @property
    def function(self) -> ca.Function:
        if self._f is None:
            self._f = self._build()
        return self._f

    def _bind(self, so: str, name: str) -> None:
        import ctypes as C

        lib = C.CDLL(so)
        fn = getattr(lib, name)
        work = getattr(lib, f"{name}_work")
        ll = C.c_longlong
        sz = [ll(0) for _ in range(4)]
        if work(*[C.byref(s) for s in sz]) != 0:
            raise OSError("work query failed")
        sz_arg, sz_res, sz_iw, sz_w = (max(int(s.value), 1) for s in sz)
        for what, buf in (("in", self.x), ("out", self.y)):     # a dense column of the buffer's size
            spf = getattr(lib, f"{name}_sparsity_{what}")
            spf.restype = C.POINTER(ll)
            spf.argtypes = [ll]
            sp = spf(0)
            if (sp[0], sp[1]) != (buf.size, 1):
                raise OSError(f"{so}: {what}put sparsity {sp[0]}x{sp[1]}, expected {buf.size}x1")
        dp = C.POINTER(C.c_double)
        self._arg = (dp * sz_arg)()
        self._res = (dp * sz_res)()
        self._arg[0] = self.x.ctypes.data_as(dp)
        self._res[0] = self.y.ctypes.data_as(dp)
        self._iw = (ll * sz_iw)()
        self._w = (C.c_double * sz_w)()
        fn.restype = C.c_int
        fn.argtypes = [C.c_void_p, C.c_void_p, C.c_void_p, C.c_void_p, C.c_int]
        self._lib, self._fn = lib, fn
        a, r, iw, w = (C.addressof(self._arg), C.addressof(self._res), C.addressof(self._iw),
                       C.addressof(self._w))
        self._call = lambda: fn(a, r, iw, w, 0)
        native = _law_call_module()
        if native is not None:   # the same law and buffers, called from C instead of ctypes
            # the bound calls hold self, the buffers' owner: a kept ``fill_call`` keeps them alive
            law = C.cast(fn, C.c_void_p).value
            self._call = functools.partial(native.call, self, law, a, r, iw, w)
            buffers = (self, law, a, r, iw, w, self.x.ctypes.data, self.x.size, self.y.ctypes.data,
                       self.y.size)
            self.fill_call = functools.partial(native.fill_call, *buffers)
            self._native_carry = functools.partial(native.fill_call_carry, *buffers)
            self._native_into = (functools.partial(native.fill_call_into, *buffers)
                                 if hasattr(native, "fill_call_into") else None)

    def fill_call(self, lo: int, hi: int, *inputs) -> list:
        """Write ``inputs`` (floats, float64 arrays or sequences of floats) one after another into
        ``x`` from its start, evaluate, and return ``y[lo:hi]`` as a list (one C call with the
        native law caller; the rest of ``x`` keeps its values)."""
        k = 0
        x = self.x
        for v in inputs:
            if isinstance(v, (int, float)):
                x[k] = v
                k += 1
            else:
                n = len(v)
                x[k:k + n] = v
                k += n
        return self().tolist()[lo:hi]

    def carrying(self, carry) -> Callable:
        """A ``fill_call`` that after each evaluation copies ``y[a:b]`` to ``x[c:c + b - a]`` for
        every ``(a, b, c)`` of ``carry``: the law's state its next evaluation starts from."""
        carry = tuple((int(a), int(b), int(c)) for a, b, c in carry)
        native = getattr(self, "_native_carry", None)
        if native is not None:
            return functools.partial(native, carry)

        def fill_call(lo, hi, *inputs):
            out = self.fill_call(lo, hi, *inputs)
            for a, b, c in carry:
                self.x[c:c + b - a] = self.y[a:b]
            return out

        return fill_call

    def into(self, carry, runs) -> Callable:
        """``call(target, lo, hi, *inputs)``: the :meth:`carrying` call that also writes
        ``y[a:b]`` into the list ``target`` at ``d`` for every ``(d, a, b)`` of ``runs`` (a law's
        outputs straight into a block's values) and returns ``y[lo:hi]``."""
        carry = tuple((int(a), int(b), int(c)) for a, b, c in carry)
        runs = tuple((int(d), int(a), int(b)) for d, a, b in runs)
        native = getattr(self, "_native_into", None)
        if native is not None:
            return functools.partial(native, carry, runs)
        carrying = self.carrying(carry)

        def call(target, lo, hi, *inputs):
            out = carrying(lo, hi, *inputs)
            y = self.y
            for d, a, b in runs:
                target[d:d + b - a] = y[a:b].tolist()
            return out

        return call

    def _call_vm(self):
        self.y[:] = self.function(self.x).full().ravel()
        return 0

    def __call__(self) -> np.ndarray:
        if self._call():
            raise RuntimeError(f"{self.name}: evaluation failed")
        return self.y


def _law_call_module():
    try:
        from cosim.fmi.runtime import law_call_module
    except ImportError:      # an FMU's own copy of the package, without the native pieces
        return None
    return law_call_module()


_FAST_CACHE: dict = {}


@functools.lru_cache(maxsize=None)
def sources_digest(sources: Sequence[str | Path]) -> str:
    """Digest of what a compiled law depends on besides its key: the ``*.py`` files of the given
    folders (or the given files) and the casadi/numpy/exudyn versions, once per process (the
    process runs the code it imported, whatever the files say later)."""
    return _sources_digest(tuple(str(s) for s in sources))


@functools.lru_cache(maxsize=64)
def _sources_digest(sources: tuple[str, ...]) -> str:
    h = hashlib.sha1()
    for src in sources:
        src = Path(src)
        for f in sorted(src.glob("*.py")) if src.is_dir() else [src]:
            h.update(f.name.encode() + f.read_bytes())
    try:
        from importlib.metadata import version
        exu_v = version("exudyn")
    except Exception:   # noqa: BLE001
        exu_v = "?"
    h.update(f"{ca.__version__} {np.__version__} {exu_v} {_CFLAGS}".encode())
    return h.hexdigest()


def _index_path(key: Any, sources: tuple[str, ...]) -> str:
    k = hashlib.sha1((repr(key) + sources_digest(sources)).encode()).hexdigest()[:24]
    return os.path.join(cache_dir("casadi"), "index", k + ".json")


def fast_function(key: Any, build: Callable[[], ca.Function], compile_c: bool = True,
                  persist: bool = True, sources: Sequence[str | Path] = ()) -> FastFunction:
    """A :class:`FastFunction` with its own buffers; the ``casadi.Function`` (``build()``) and the
    compiled library are cached per process under ``key`` (blocks with equal parameters share them).

    ``persist``: also keep an on-disk index ``key -> library`` (key hashed with the ``sources``
    the law is written in and the library versions, :func:`sources_digest`), so a new process
    with the same parameters loads the library without building the symbolic law. Use
    ``persist=False`` when the law depends on code outside ``sources`` (plug-in fields).
    """
    import json

    sources = tuple(str(s) for s in sources)

    hit = _FAST_CACHE.get((key, compile_c))
    if hit is not None:
        f, lib, name, sizes = hit
        return FastFunction(f, compile_c and lib is not None, lib, build=build, name=name, sizes=sizes)
    if compile_c and persist and os.environ.get("COSIM_CASADI_CC", "") != "0":
        idx = _index_path(key, sources)
        try:
            with open(idx) as fh:
                e = json.load(fh)
            # the index names a library of this cache, with the bytes recorded when it was built
            if isinstance(e["library"], str) and verify_cached(e["library"], cache_dir("casadi")):
                ff = FastFunction(None, True, e["library"], build=build, name=e["name"],
                                  sizes=(int(e["n_in"]), int(e["n_out"])))
                if ff.backend == "c":
                    _FAST_CACHE[(key, compile_c)] = (None, ff.library, ff.name, (ff.x.size, ff.y.size))
                    return ff
        except (OSError, ValueError, KeyError, TypeError):
            pass
    f = build()
    ff = FastFunction(f, compile_c)
    _FAST_CACHE[(key, compile_c)] = (f, ff.library, ff.name, (ff.x.size, ff.y.size))
    if ff.library is not None and persist:
        try:
            idx = _index_path(key, sources)
            os.makedirs(os.path.dirname(idx), exist_ok=True)
            write_atomic(idx, json.dumps(dict(library=ff.library, name=ff.name, n_in=ff.x.size,
                                              n_out=ff.y.size)))
        except OSError:
            pass
    return ff

"""Backend-generic math: one law, evaluated on NumPy floats/arrays or on CasADi symbols.

Every control law in :mod:`controller` is written once against the small namespace returned by
:func:`ops`. On NumPy inputs vectors are 1-D arrays of shape ``(n,)`` and matrices ``(n, m)``; on
CasADi inputs (``SX``/``MX``/``DM``) vectors are columns ``(n, 1)``. Elementwise ``+ - * /`` and
indexing ``x[i]`` behave the same on both, so a law only needs the functions below for products,
nonlinearities and guards. The CasADi stability analysis linearises exactly the code that runs.

Guards use ``if_else``/``fmax``/``fmin``; both branches of a CasADi ``if_else`` are evaluated, so
every branch is written to be finite everywhere (denominators floored with ``fmax``).
"""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

__all__ = ["ops", "is_symbolic", "NP", "CA", "casadi_function", "to_numpy", "flat_function",
           "FastFunction", "fast_function"]

_CA_TYPES = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*xs: Any) -> bool:
    """True if any argument (or element of a list/tuple argument) is a CasADi type."""
    for x in xs:
        if isinstance(x, _CA_TYPES):
            return True
        if isinstance(x, (list, tuple)) and any(isinstance(e, _CA_TYPES) for e in x):
            return True
    return False


def _np_if_else(c, a, b):
    r = np.where(c, a, b)
    return r[()] if r.ndim == 0 else r


def _np_vec(x):
    return np.asarray(x, dtype=float).reshape(-1)


def _np_mat(x):
    return np.atleast_2d(np.asarray(x, dtype=float))


NP = SimpleNamespace(
    name="numpy",
    vec=_np_vec, mat=_np_mat,
    sqrt=np.sqrt, sin=np.sin, cos=np.cos, tan=np.tan, tanh=np.tanh, exp=np.exp,
    fabs=np.abs, sign=np.sign, fmax=np.maximum, fmin=np.minimum, if_else=_np_if_else,
    dot=lambda a, b: float(np.dot(a, b)),
    outer=np.outer,
    mv=lambda A, x: A @ x, mm=lambda A, B: A @ B, T=lambda A: A.T,
    eye=lambda n: np.eye(n), zeros=lambda n: np.zeros(n), zeros2=lambda n, m: np.zeros((n, m)),
    diag=lambda v: np.diag(_np_vec(v)),
    vertcat=lambda *xs: np.array([float(x) if np.ndim(x) == 0 else x for x in xs], dtype=float).reshape(-1),
    matrix=lambda rows: np.array(rows, dtype=float),
    hcat=lambda cols: np.column_stack(cols), vcat_rows=lambda rows: np.vstack(rows),
    sumsqr=lambda A: float(np.sum(np.asarray(A) ** 2)),
    solve=np.linalg.solve,
    sum=lambda x: float(np.sum(x)),
)


def _ca_vec(x):
    if isinstance(x, _CA_TYPES):
        return x if x.shape[1] == 1 else ca.reshape(x, x.numel(), 1)
    if isinstance(x, (list, tuple)) and any(isinstance(e, _CA_TYPES) for e in x):
        return ca.vertcat(*x)
    return ca.DM(np.asarray(x, dtype=float).reshape(-1, 1))


def _ca_mat(x):
    if isinstance(x, _CA_TYPES):
        return x
    return ca.DM(np.atleast_2d(np.asarray(x, dtype=float)))


def _ca_matrix(rows):
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


CA = SimpleNamespace(
    name="casadi",
    vec=_ca_vec, mat=_ca_mat,
    sqrt=ca.sqrt, sin=ca.sin, cos=ca.cos, tan=ca.tan, tanh=ca.tanh, exp=ca.exp,
    fabs=ca.fabs, sign=ca.sign, fmax=ca.fmax, fmin=ca.fmin, if_else=ca.if_else,
    dot=ca.dot,
    outer=lambda a, b: ca.mtimes(a, b.T),
    mv=ca.mtimes, mm=ca.mtimes, T=lambda A: A.T,
    eye=lambda n: ca.DM.eye(n), zeros=lambda n: ca.DM.zeros(n, 1), zeros2=lambda n, m: ca.DM.zeros(n, m),
    diag=lambda v: ca.diag(_ca_vec(v)),
    vertcat=lambda *xs: ca.vertcat(*xs),
    matrix=_ca_matrix,
    hcat=lambda cols: ca.horzcat(*cols), vcat_rows=lambda rows: ca.vertcat(*rows),
    sumsqr=ca.sumsqr,
    solve=ca.solve,
    sum=ca.sum1,
)


def ops(*xs: Any) -> SimpleNamespace:
    """The namespace for the given arguments: :data:`CA` if any is a CasADi type, else :data:`NP`."""
    return CA if is_symbolic(*xs) else NP


def to_numpy(x: Any) -> np.ndarray:
    """A CasADi DM (or anything array-like) as a NumPy array; column vectors become 1-D."""
    a = np.array(ca.DM(x)) if isinstance(x, _CA_TYPES) else np.asarray(x, dtype=float)
    if a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    return a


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


def _cache_dir() -> str:
    import os
    d = os.environ.get("COSIM_CASADI_CACHE")
    if not d:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        d = os.path.join(base, "cosim-tissue", "casadi")
    return d


_CFLAGS = ["-O2", "-fPIC", "-shared", "-fno-fast-math", "-ffp-contract=off"]


def _build_shared(f: ca.Function) -> str | None:
    """Generate C for ``f``, compile it (once, cached by a hash of the source) and return the
    shared library path, or None if no C compiler is available / the build fails.

    ``COSIM_CASADI_CC=0`` disables compiling (in-memory Function); ``COSIM_CASADI_CC=<cc>`` picks
    the compiler (default ``cc``/``gcc``). ``COSIM_CASADI_CACHE`` sets the cache directory.
    """
    import os
    import tempfile
    from pathlib import Path

    from cosim.ccache import CompileError, compile_cached, find_compiler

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
            return str(compile_cached(Path(src_path), Path(_cache_dir()), f.name(), cc=cc,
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

    def _call_vm(self):
        self.y[:] = self.function(self.x).full().ravel()
        return 0

    def __call__(self) -> np.ndarray:
        if self._call():
            raise RuntimeError(f"{self.name}: evaluation failed")
        return self.y


_FAST_CACHE: dict = {}


def _sources_digest() -> str:
    """Digest of everything a compiled law depends on besides its key: the controller package's
    sources and the casadi/numpy/exudyn versions (cached per process)."""
    global _SOURCES_DIGEST
    if _SOURCES_DIGEST is None:
        import hashlib
        from pathlib import Path

        h = hashlib.sha1()
        for p in sorted(Path(__file__).resolve().parent.glob("*.py")):
            h.update(p.name.encode() + p.read_bytes())
        try:
            from importlib.metadata import version
            exu_v = version("exudyn")
        except Exception:   # noqa: BLE001
            exu_v = "?"
        h.update(f"{ca.__version__} {np.__version__} {exu_v} {_CFLAGS}".encode())
        _SOURCES_DIGEST = h.hexdigest()
    return _SOURCES_DIGEST


_SOURCES_DIGEST: str | None = None


def _index_path(key: Any) -> str:
    import hashlib
    import os

    k = hashlib.sha1((repr(key) + _sources_digest()).encode()).hexdigest()[:24]
    return os.path.join(_cache_dir(), "index", k + ".json")


def fast_function(key: Any, build: Callable[[], ca.Function], compile_c: bool = True,
                  persist: bool = True) -> FastFunction:
    """A :class:`FastFunction` with its own buffers; the ``casadi.Function`` (``build()``) and the
    compiled library are cached per process under ``key`` (blocks with equal parameters share them).

    ``persist``: also keep an on-disk index ``key -> library`` (key hashed with the controller
    sources and the library versions, :func:`_sources_digest`), so a new process with the same
    parameters loads the library without building the symbolic law (~0.25 s). Use
    ``persist=False`` when the law depends on code outside the controller package (plug-in fields).
    """
    import json
    import os

    hit = _FAST_CACHE.get((key, compile_c))
    if hit is not None:
        f, lib, name, sizes = hit
        return FastFunction(f, compile_c and lib is not None, lib, build=build, name=name, sizes=sizes)
    if compile_c and persist and os.environ.get("COSIM_CASADI_CC", "") != "0":
        idx = _index_path(key)
        try:
            with open(idx) as fh:
                e = json.load(fh)
            if os.path.exists(e["library"]):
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
            idx = _index_path(key)
            os.makedirs(os.path.dirname(idx), exist_ok=True)
            tmp = f"{idx}.{os.getpid()}.tmp"
            with open(tmp, "w") as fh:
                json.dump(dict(library=ff.library, name=ff.name, n_in=ff.x.size, n_out=ff.y.size), fh)
            os.replace(tmp, idx)
        except OSError:
            pass
    return ff

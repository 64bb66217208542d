"""Compiled FMI 2.0 pieces (``cosim/fmi/native/``), built once with the system C compiler and cached.

* :func:`runtime_library`: the linux64 binary of the project's Python FMUs (``fmi2_pyslave.c``).
  It drives the same pythonfmu shell class as pythonfmu's binary, with bound methods cached per
  instance and Real values read / written straight in the block's value list, where pythonfmu's
  binary looks each method up by name, builds every value reference and calls Python to fetch the
  log queue after each call (``python -m benchmarks.plant`` measures both). What it and the
  shell (:mod:`cosim.fmi.export`) rely on in pythonfmu is stated in ``cosim/fmi/README.md``;
  :func:`check_pythonfmu` warns at build time when another pythonfmu version is installed.
* :func:`call_module`: ``cosim_fmi2_call`` (``fmi2_call.c``), the master's per-step fmi2SetReal /
  fmi2DoStep / fmi2GetReal from C instead of ctypes, for any FMU.
* :func:`law_call_module`: ``cosim_law_call`` (``law_call.c``), a compiled law's input filled and
  the law evaluated in one call instead of NumPy slices and ctypes (:mod:`cosim.codegen`).
* :func:`plant_step_module`: ``cosim_plant_step`` (``plant_step.c``), the Panda plant's per-step
  path in one call (:mod:`plant.native_step`).
* :func:`controller_step_module`: ``cosim_controller_step`` (``controller_step.c``), the
  controller's step in one call (:mod:`controller.native_step`).

The compiled pieces are built against this interpreter's headers and the FMI 2.0 headers in
``native/third_party``: at install as extensions (``setup.py``, kept beside this module with a
stamp of what they were built from), else on first use into the cache (keyed by a hash of
source, headers, flags and interpreter). Without a C compiler or
``Python.h`` they are None and the callers keep pythonfmu's binary and ctypes.
``COSIM_FMU_RUNTIME=pythonfmu`` forces every fallback.
"""
from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys
import sysconfig
from pathlib import Path
from typing import Sequence

NATIVE = Path(__file__).resolve().parent / "native"
_CFLAGS = ["-O2", "-fPIC", "-shared", "-Wall"]
#: why the last build returned None (for ``cosim build``'s message)
last_reason: str | None = None
_module = None


#: the FMI 2.0 headers both sources compile against (the standard's, as fmpy ships them)
FMI2_INCLUDE = NATIVE / "third_party"   # the FMI 2.0 headers, as the standard publishes them
#: pythonfmu versions whose internals fmi2_pyslave.c and export.py rely on were checked (README.md)
PYTHONFMU_CHECKED = ("0.7.0",)


def pythonfmu_mismatch() -> str | None:
    """A warning text if the installed pythonfmu is not a version the contract in
    ``cosim/fmi/README.md`` was checked against, else None."""
    import pythonfmu

    v = getattr(pythonfmu, "__version__", "unknown")
    if v in PYTHONFMU_CHECKED:
        return None
    return (f"pythonfmu {v} is installed; the project's FMU shell and native runtime rely on "
            f"pythonfmu internals checked against {', '.join(PYTHONFMU_CHECKED)} only "
            f"(cosim/fmi/README.md lists them): check them, then add the version to "
            f"cosim.fmi.runtime.PYTHONFMU_CHECKED")


def check_pythonfmu() -> None:
    """Warn (:class:`RuntimeWarning`) if :func:`pythonfmu_mismatch` finds one."""
    msg = pythonfmu_mismatch()
    if msg is not None:
        import warnings

        warnings.warn(msg, RuntimeWarning, stacklevel=2)


def _headers_digest() -> str:
    # the headers are part of what is compiled, so a change to them is a new cache entry
    import hashlib

    h = hashlib.sha1()
    for f in sorted(FMI2_INCLUDE.glob("*.h")) + sorted(NATIVE.glob("*.h")):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def source_digest(source: str) -> str:
    """What a compiled piece is built from: its C source, the FMI headers and the interpreter."""
    import hashlib

    return hashlib.sha1((NATIVE / source).read_bytes() + _headers_digest().encode()
                        + sys.version.encode()).hexdigest()


def prebuilt(source: str, stem: str) -> Path | None:
    """The piece that the install built (``setup.py``) beside this module, if it is built from
    the sources as they are now; None when it is missing or stale (then it is compiled on first
    use into the cache)."""
    so = Path(__file__).resolve().parent / f"{stem}{sysconfig.get_config_var('EXT_SUFFIX') or '.so'}"
    stamp = so.with_name(so.name + ".sha1")
    try:
        return so if stamp.read_text().strip() == source_digest(source) else None
    except OSError:
        return None


def libpython_flags() -> list[str]:
    """Linker flags that make the runtime load this interpreter's shared libpython itself, so a
    host that is not Python (a C or C++ FMI importer ``dlopen``-ing the binary with ``RTLD_NOW``)
    resolves the Python C API; [] when the interpreter has no shared library (a static build
    provides the API only inside its own process). In a Python host of a shared build the library
    is the one the process already has (same soname), so there is still one interpreter."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return []
    libdir = sysconfig.get_config_var("LIBDIR")
    ldlib = sysconfig.get_config_var("LDLIBRARY") or ""
    if not libdir or not ldlib.startswith("lib") or ".so" not in ldlib or not (Path(libdir) / ldlib).exists():
        return []
    name = ldlib[3:ldlib.index(".so")]
    # --no-as-needed: the library is named before the source, where --as-needed would drop it
    soname = sysconfig.get_config_var("INSTSONAME") or ldlib
    return ["-Wl,--no-as-needed", f"-L{libdir}", f"-l{name}", f"-Wl,-rpath,{libdir}", "-ldl",
            f'-DCOSIM_LIBPYTHON="{soname}"']


def _compile(source: str, stem: str, suffix: str = ".so", link: Sequence[str] = ()) -> Path | None:
    global last_reason
    # imported here: every command imports this module for exit_process, and codegen loads CasADi
    from cosim.compile_cache import CompileError, cache_dir, compile_cached, find_compiler

    last_reason = None
    if os.environ.get("COSIM_FMU_RUNTIME", "") == "pythonfmu":
        last_reason = "COSIM_FMU_RUNTIME=pythonfmu"
        return None
    if not sys.platform.startswith("linux"):
        last_reason = f"no native build for platform {sys.platform!r}"
        return None
    built = prebuilt(source, stem)
    if built is not None:
        return built
    cc = find_compiler()
    inc = Path(sysconfig.get_paths()["include"])
    if cc is None:
        last_reason = "no C compiler (cc / gcc) on PATH"
        return None
    if not (inc / "Python.h").is_file():
        last_reason = f"no Python.h in {inc}"
        return None
    try:
        return compile_cached(NATIVE / source, cache_dir("fmu-runtime"), stem, cc=cc, suffix=suffix,
                              flags=[*_CFLAGS, f"-I{inc}", f"-I{FMI2_INCLUDE}", *link],
                              key_extra=f"{sys.version} {_headers_digest()}")
    except CompileError as exc:
        last_reason = str(exc)
        return None


def runtime_library() -> Path | None:
    """The compiled FMU runtime (``.so``), or None: pythonfmu's binary is used instead."""
    return _compile("fmi2_pyslave.c", "fmi2_pyslave", link=libpython_flags())


def call_module():
    """The ``cosim_fmi2_call`` extension module, or None: ctypes is used instead (cached)."""
    global _module
    if _module is None:
        _module = _load_extension("fmi2_call.c", "cosim_fmi2_call")
    return _module


#: stem -> the extension module loaded, or False where it cannot be built
_extensions: dict[str, object] = {}


def _extension(source: str, stem: str):
    """The extension module ``stem`` compiled from ``source``, or None (cached either way)."""
    mod = _extensions.get(stem)
    if mod is None:
        mod = _extensions[stem] = _load_extension(source, stem) or False
    return mod or None


def law_call_module():
    """The ``cosim_law_call`` extension module (``law_call.c``: a compiled law evaluated without
    ctypes), or None: :class:`cosim.codegen.FastFunction` then calls through ctypes (cached)."""
    return _extension("law_call.c", "cosim_law_call")


def plant_step_module():
    """The ``cosim_plant_step`` extension module (``plant_step.c``: the Panda plant's per-step path
    in one call, :mod:`plant.native_step`), or None: the plant steps in Python (cached)."""
    return _extension("plant_step.c", "cosim_plant_step")


def controller_step_module():
    """The ``cosim_controller_step`` extension module (``controller_step.c``: the controller's
    step in one call, :mod:`controller.native_step`), or None: the controller steps in Python
    (cached)."""
    return _extension("controller_step.c", "cosim_controller_step")


def _load_extension(source: str, stem: str):
    so = _compile(source, stem, sysconfig.get_config_var("EXT_SUFFIX") or ".so")
    if so is None:
        return None
    loader = importlib.machinery.ExtensionFileLoader(stem, str(so))
    spec = importlib.util.spec_from_file_location(stem, str(so), loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod

"""Checks of an extracted FMU before its shared library is loaded.

Loading the library runs its code (constructors included), so what is loaded must be the FMU's
own, whole binary:

* ``modelIdentifier`` is a C identifier (FMI 2.0 requires it), so ``binaries/<platform>/<id>.so``
  cannot name a file outside the FMU (``../../x``);
* that file exists, is a regular file inside the extraction folder (no symlink out of it) and is
  a complete ELF shared object: every program segment and the section table lie within the file
  (a truncated library is mapped past its end and the process dies with SIGBUS on first use);
* a Python FMU (``resources/slavemodule.txt``: pythonfmu's and the own runtime's format) names a
  module ``resources/<name>.py`` that exists.

A failed check is :class:`~cosim.errors.InputError` (exit 2) naming the FMU and what is wrong.
The FMU's code itself is trusted once it passes (see SECURITY.md).
"""
from __future__ import annotations

import re
import struct
import sys
from pathlib import Path

from cosim.errors import InputError

__all__ = ["check_extracted", "check_elf"]

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_MODULE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*\Z")


def _platform() -> tuple[str, str]:
    if sys.platform.startswith("linux"):
        return "linux64", ".so"
    if sys.platform == "darwin":
        return "darwin64", ".dylib"
    return "win64", ".dll"


def check_elf(path: Path, label: str) -> None:
    """``path`` is a complete 64-bit little-endian ELF file (header, program and section tables,
    every segment's bytes present)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{label}: cannot read {path.name} ({exc.strerror or exc})") from None
    size = len(data)
    if size < 64 or data[:4] != b"\x7fELF":
        raise InputError(f"{label}: {path.name} is not an ELF shared library ({size} bytes)")
    if data[4] != 2 or data[5] != 1:
        raise InputError(f"{label}: {path.name} is not a 64-bit little-endian ELF library")
    (e_type, _, _, _, e_phoff, e_shoff, _, _, e_phentsize, e_phnum, e_shentsize,
     e_shnum, _) = struct.unpack_from("<HHIQQQIHHHHHH", data, 16)
    if e_type != 3:   # ET_DYN
        raise InputError(f"{label}: {path.name} is not a shared library (ELF type {e_type})")
    if e_phentsize < 56 or e_phoff + e_phnum * e_phentsize > size or \
            (e_shnum and e_shoff + e_shnum * e_shentsize > size):
        raise InputError(f"{label}: {path.name} is truncated ({size} bytes; its tables lie beyond)")
    for i in range(e_phnum):
        p_type, _, p_offset, _, _, p_filesz = struct.unpack_from("<IIQQQQ", data, e_phoff + i * e_phentsize)
        if p_type == 1 and p_offset + p_filesz > size:    # PT_LOAD
            raise InputError(f"{label}: {path.name} is truncated ({size} bytes; segment {i} ends "
                             f"at {p_offset + p_filesz})")


def check_extracted(unzip_dir: str | Path, md, label: str) -> None:
    """Check an extracted FMU (see the module docstring); ``md`` is its model description."""
    root = Path(unzip_dir).resolve()
    ident = md.coSimulation.modelIdentifier if md.coSimulation is not None else None
    if not isinstance(ident, str) or not _IDENT.match(ident):
        raise InputError(f"{label}: modelIdentifier {ident!r} is not a C identifier")
    plat, ext = _platform()
    lib = root / "binaries" / plat / f"{ident}{ext}"
    if not lib.is_file():
        raise InputError(f"{label}: no binary binaries/{plat}/{ident}{ext} for this platform")
    real = lib.resolve()
    if root not in real.parents:
        raise InputError(f"{label}: binaries/{plat}/{ident}{ext} points outside the FMU")
    if ext == ".so":
        check_elf(real, label)
    slave = root / "resources" / "slavemodule.txt"
    if slave.exists():
        try:
            name = slave.read_text(encoding="utf-8").strip()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{label}: resources/slavemodule.txt unreadable ({exc})") from None
        if not _MODULE.match(name):
            raise InputError(f"{label}: resources/slavemodule.txt names {name[:80]!r}, not a module")
        mod = root / "resources" / f"{name.replace('.', '/')}.py"
        if not mod.is_file() or root not in mod.resolve().parents:
            raise InputError(f"{label}: resources/slavemodule.txt names {name!r}, but "
                             f"resources/{name.replace('.', '/')}.py is not in the FMU")

"""Compile one C file into a shared library once: cached by a hash of source, compiler and flags.

Used for the controller's and the plant's generated CasADi code (``controller.backend``) and for
the FMI runtime and the master's FMI calls (:mod:`cosim.fmu_runtime`).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from pathlib import Path
from typing import Sequence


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
    if out.is_file():
        return out
    tmp = out.with_name(f".{out.name}.{os.getpid()}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        r = subprocess.run([cc, *flags, str(src), "-o", str(tmp), "-lm"], capture_output=True,
                           text=True, timeout=300)
        if r.returncode != 0:
            tmp.unlink(missing_ok=True)
            raise CompileError(f"{cc} failed on {src.name}: "
                               f"{(r.stderr.strip().splitlines() or ['?'])[-1]}")
        os.replace(tmp, out)
    except (OSError, subprocess.SubprocessError) as exc:
        raise CompileError(f"cannot build {src.name} in {out.parent}: {exc}") from None
    return out

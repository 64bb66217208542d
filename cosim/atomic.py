"""Atomic file writes: write a temporary file beside the target, then rename it over the target.

A reader never sees a half-written file under the final name (``os.replace`` is atomic within a
file system, so the temporary file lives in the target's folder). The temporary name is unique
per writer (process id plus a random suffix, created exclusively), so concurrent writers of one
path (sweep workers, parallel builds) never write into each other's file: the last rename wins
and every version that lands is complete. A failed write removes its temporary file.
"""
from __future__ import annotations

import json
import os
import secrets
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

__all__ = ["atomic_path", "write_atomic", "write_json_atomic", "temp_name"]


def temp_name(path: Path) -> Path:
    """A fresh temporary name beside ``path``: ``.<name>.<pid>.<random>.part`` (hidden, so globs
    for the final suffix do not pick it up; ``.part``, so debris is recognisable)."""
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(6)}.part")


@contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yield a new, empty temporary file beside ``path`` for the caller to write (by name); on
    normal exit rename it to ``path``, on an exception remove it and re-raise.

    The folder of ``path`` must exist.
    """
    path = Path(path)
    while True:
        tmp = temp_name(path)
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            break
        except FileExistsError:   # another writer drew the same suffix: draw again
            continue
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise


def write_atomic(path: Path | str, data: bytes | str, encoding: str | None = None) -> Path:
    """Write ``data`` to ``path`` atomically; ``str`` is encoded as :meth:`Path.write_text` does
    (``encoding`` None: the locale's). Returns ``path`` as a :class:`Path`."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding=encoding)
    return path


def write_json_atomic(path: Path | str, obj: Any) -> Path:
    """``obj`` as indented JSON (NumPy scalars and arrays, paths as plain values), atomically."""
    path = Path(path)
    return write_atomic(path, json.dumps(obj, indent=2, sort_keys=False, default=_jsonable) + "\n")


def _jsonable(x):
    import numpy as np

    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")

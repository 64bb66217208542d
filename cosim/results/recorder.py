"""Columnar results table: preallocated chunks in memory, written as Parquet atomically.

Columns: ``time`` (s) then ``<component>.<variable>``; each field's metadata holds ``unit`` and
``description``. The file is written to a temporary file beside it and renamed when complete
(:mod:`cosim.atomic`), so a reader never sees a half-written table; a failed run still writes the rows recorded so far.
"""
from __future__ import annotations

import functools
import json
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from cosim.atomic import atomic_path, write_atomic

__all__ = ["Column", "Recorder"]


def _call_module():
    try:
        from cosim.fmi.runtime import call_module
    except ImportError:      # an FMU's own copy of the package, without the native pieces
        return None
    return call_module()


@dataclass(frozen=True)
class Column:
    name: str
    unit: str = ""
    description: str = ""
    type: str = "Real"      # Real | Integer | Boolean


class Recorder:
    """Rows of ``time`` + values; :meth:`append` copies into a preallocated float64 chunk."""

    def __init__(self, columns: Sequence[Column], chunk_rows: int = 4096):
        self.columns = list(columns)
        self.ncols = len(self.columns) + 1
        self.chunk_rows = int(chunk_rows)
        self._chunks: list[np.ndarray] = []
        # a row is packed straight into the chunk's bytes: struct.pack_into is cheaper per row than
        # NumPy's conversion of a Python sequence
        self._row = struct.Struct(f"={self.ncols}d")
        self._new_chunk()
        self.rows = 0

    def _new_chunk(self) -> None:
        self._buf = np.empty((self.chunk_rows, self.ncols))
        self._mem = memoryview(self._buf).cast("B")
        self._i = 0
        native = _call_module()
        # a row of a list or tuple copied in C (native), else packed with struct
        self._put = (None if native is None else functools.partial(
            native.put_row, self._buf, self._buf.ctypes.data, self.chunk_rows, self.ncols))

    def append(self, t: float, values: Sequence[float]) -> None:
        i = self._i
        if self._put is not None and values.__class__ in (list, tuple):
            self._put(i, t, values)
        else:
            self._row.pack_into(self._mem, i * self._row.size, t, *values)
        i += 1
        if i == self.chunk_rows:
            self._chunks.append(self._buf)
            self._new_chunk()
        else:
            self._i = i
        self.rows += 1

    def native_chunk(self) -> tuple[np.ndarray, int]:
        """``(chunk, row)``: the chunk a native writer fills from row ``row`` on; it then reports
        the rows it wrote with :meth:`native_rows`."""
        return self._buf, self._i

    def native_rows(self, count: int) -> None:
        """``count`` rows written into the chunk by a native writer (at most up to its end)."""
        self._i += count
        self.rows += count
        if self._i == self.chunk_rows:
            self._chunks.append(self._buf)
            self._new_chunk()

    def array(self) -> np.ndarray:
        """All rows so far, shape (rows, 1 + columns)."""
        parts = self._chunks + [self._buf[: self._i]]
        return np.concatenate(parts, axis=0) if parts else np.empty((0, self.ncols))

    def data(self) -> dict[str, np.ndarray]:
        a = self.array()
        out = {"time": a[:, 0].copy()}
        for j, c in enumerate(self.columns):
            col = a[:, j + 1]
            out[c.name] = (col.astype(np.int64) if c.type == "Integer"
                           else col.astype(bool) if c.type == "Boolean" else col.copy())
        return out

    def table(self):
        import pyarrow as pa

        d = self.data()
        fields = [pa.field("time", pa.float64(), metadata={"unit": "s", "description": "simulation time"})]
        arrays = [pa.array(d["time"])]
        for c in self.columns:
            arr = pa.array(d[c.name])
            fields.append(pa.field(c.name, arr.type, metadata={"unit": c.unit, "description": c.description}))
            arrays.append(arr)
        return pa.Table.from_arrays(arrays, schema=pa.schema(fields))

    def write_parquet(self, path: Path, metadata: dict[str, Any] | None = None) -> Path:
        import pyarrow.parquet as pq

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        table = self.table()
        if metadata:
            table = table.replace_schema_metadata({k: json.dumps(v) for k, v in metadata.items()})
        with atomic_path(path) as part:
            # plain encoding: sampled signals seldom repeat, so dictionary pages cost time and size
            pq.write_table(table, part, use_dictionary=False)
        return path


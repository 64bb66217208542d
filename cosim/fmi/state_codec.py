"""Serialised FMU state (``fmi2SerializeFMUstate``): data only, with a version header.

A saved state may come from anywhere (a file next to a scenario, another user), so reading it must
not run code: no pickle. The bytes are ``cosim-fmu-state <version>\\n`` and then JSON of a tagged
tree that holds exactly what block states are made of:

===================  ==============================================================
``None``, ``bool``,  as JSON (floats keep every bit: ``repr`` round-trips; NaN and
``int``, ``float``,  infinities as JSON's ``NaN``/``Infinity``)
``str``
``list``             ``{"l": [...]}``
``tuple``            ``{"t": [...]}``
``dict``             ``{"d": [[key, value], ...]}`` (keys encoded the same way)
``bytes``            ``{"b": base64}``
numpy array          ``{"a": [dtype, shape, base64 of the C-order bytes]}`` (numeric dtypes)
numpy scalar         ``{"s": [dtype, base64]}``
===================  ==============================================================

Anything else is refused when saving (TypeError), and anything not of this form when loading
(ValueError: wrong header or version, unknown tag, non-numeric dtype, size mismatch, nesting
deeper than :data:`MAX_DEPTH`).
"""
from __future__ import annotations

import base64
import json
from typing import Any

import numpy as np

__all__ = ["MAGIC", "VERSION", "encode_state", "decode_state"]

MAGIC = b"cosim-fmu-state"
VERSION = 1
MAX_DEPTH = 64
_KINDS = "biufc"     # bool, signed, unsigned, float, complex: no object or string dtypes


def _enc(x: Any, depth: int) -> Any:
    if depth > MAX_DEPTH:
        raise TypeError(f"FMU state nested deeper than {MAX_DEPTH}")
    if x is None or isinstance(x, (bool, int, float, str)) and not isinstance(x, np.generic):
        return x
    if isinstance(x, np.ndarray):
        if x.dtype.kind not in _KINDS:
            raise TypeError(f"FMU state: array of dtype {x.dtype} is not data")
        a = np.ascontiguousarray(x)
        return {"a": [a.dtype.str, list(a.shape), base64.b64encode(a.tobytes()).decode()]}
    if isinstance(x, np.generic):
        if x.dtype.kind not in _KINDS:
            raise TypeError(f"FMU state: scalar of dtype {x.dtype} is not data")
        return {"s": [x.dtype.str, base64.b64encode(x.tobytes()).decode()]}
    if isinstance(x, list):
        return {"l": [_enc(v, depth + 1) for v in x]}
    if isinstance(x, tuple):
        return {"t": [_enc(v, depth + 1) for v in x]}
    if isinstance(x, dict):
        return {"d": [[_enc(k, depth + 1), _enc(v, depth + 1)] for k, v in x.items()]}
    if isinstance(x, (bytes, bytearray)):
        return {"b": base64.b64encode(bytes(x)).decode()}
    raise TypeError(f"FMU state: {type(x).__name__} is not data (allowed: numbers, strings, "
                    f"lists, tuples, dicts, bytes, numeric numpy arrays)")


def encode_state(state: Any) -> bytes:
    """The bytes of ``state`` (see the module docstring); TypeError for what is not data."""
    body = json.dumps(_enc(state, 0), separators=(",", ":"))
    return MAGIC + b" " + str(VERSION).encode() + b"\n" + body.encode()


def _dtype(s: Any) -> np.dtype:
    if not isinstance(s, str) or len(s) > 8:
        raise ValueError("FMU state: bad dtype")
    dt = np.dtype(s)
    if dt.kind not in _KINDS:
        raise ValueError(f"FMU state: dtype {s!r} is not numeric")
    return dt


def _b64(s: Any) -> bytes:
    if not isinstance(s, str):
        raise ValueError("FMU state: bad base64 field")
    return base64.b64decode(s, validate=True)


def _dec(x: Any, depth: int) -> Any:
    if depth > MAX_DEPTH:
        raise ValueError(f"FMU state nested deeper than {MAX_DEPTH}")
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    if not isinstance(x, dict) or len(x) != 1:
        raise ValueError("FMU state: not a tagged value")
    (tag, v), = x.items()
    if tag in ("l", "t") and isinstance(v, list):
        items = [_dec(e, depth + 1) for e in v]
        return items if tag == "l" else tuple(items)
    if tag == "d" and isinstance(v, list):
        out = {}
        for pair in v:
            if not (isinstance(pair, list) and len(pair) == 2):
                raise ValueError("FMU state: bad mapping entry")
            k = _dec(pair[0], depth + 1)
            if isinstance(k, (list, dict)):
                raise ValueError("FMU state: unhashable mapping key")
            out[k] = _dec(pair[1], depth + 1)
        return out
    if tag == "b":
        return _b64(v)
    if tag == "a" and isinstance(v, list) and len(v) == 3:
        dt, shape, raw = _dtype(v[0]), v[1], _b64(v[2])
        if not (isinstance(shape, list) and all(isinstance(n, int) and n >= 0 for n in shape)):
            raise ValueError("FMU state: bad array shape")
        if int(np.prod(shape, dtype=np.int64)) * dt.itemsize != len(raw):
            raise ValueError("FMU state: array size does not match its shape")
        return np.frombuffer(raw, dtype=dt).reshape(shape).copy()
    if tag == "s" and isinstance(v, list) and len(v) == 2:
        dt, raw = _dtype(v[0]), _b64(v[1])
        if len(raw) != dt.itemsize:
            raise ValueError("FMU state: scalar size does not match its dtype")
        return np.frombuffer(raw, dtype=dt)[0]
    raise ValueError(f"FMU state: unknown tag {tag!r}")


def decode_state(data: bytes) -> Any:
    """The state in ``data``; ValueError for anything that is not an :func:`encode_state` result of
    this version (nothing in it is executed)."""
    data = bytes(data)
    head, sep, body = data.partition(b"\n")
    if not sep or not head.startswith(MAGIC + b" "):
        raise ValueError("not a cosim FMU state (header missing)")
    try:
        version = int(head[len(MAGIC) + 1:])
    except ValueError:
        raise ValueError("not a cosim FMU state (bad version)") from None
    if version != VERSION:
        raise ValueError(f"cosim FMU state version {version}; this runtime reads version {VERSION}")
    try:
        tree = json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ValueError(f"cosim FMU state: body is not JSON ({type(exc).__name__})") from None
    return _dec(tree, 0)

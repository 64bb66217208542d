"""Unit strings -> FMI 2.0 ``BaseUnit`` exponents (kg, m, s, A, K, mol, cd, rad) and factor.

Accepted syntax (the one blocks use, close to Modelica's): factors joined by ``.`` or a space,
one ``/`` (the rest of the string, optionally in parentheses, is the denominator), an integer
exponent written after the symbol (``m2``, ``s-1``) or with ``^`` (``m^2``); ``1`` is
dimensionless. :func:`base_unit` returns None for a string it cannot express with integer
exponents (``N/m^n``, ``N/s0.5``): such a unit has no FMI unit definition, and the model
description states it in the variable's description instead.
"""
from __future__ import annotations

import re

__all__ = ["BASE", "base_unit"]

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_SYMBOLS: dict[str, tuple[float, dict[str, int]]] = {
    "kg": (1.0, {"kg": 1}), "g": (1e-3, {"kg": 1}), "m": (1.0, {"m": 1}), "mm": (1e-3, {"m": 1}),
    "s": (1.0, {"s": 1}), "ms": (1e-3, {"s": 1}), "A": (1.0, {"A": 1}), "K": (1.0, {"K": 1}),
    "mol": (1.0, {"mol": 1}), "cd": (1.0, {"cd": 1}), "rad": (1.0, {"rad": 1}),
    "deg": (3.141592653589793 / 180.0, {"rad": 1}),
    "N": (1.0, {"kg": 1, "m": 1, "s": -2}), "J": (1.0, {"kg": 1, "m": 2, "s": -2}),
    "W": (1.0, {"kg": 1, "m": 2, "s": -3}), "Pa": (1.0, {"kg": 1, "m": -1, "s": -2}),
    "Hz": (1.0, {"s": -1}), "V": (1.0, {"kg": 1, "m": 2, "s": -3, "A": -1}),
}
_FACTOR = re.compile(r"^([A-Za-z]+)(?:\^?([+-]?\d+))?$")


def _product(text: str, sign: int, acc: dict[str, int], scale: list[float]) -> bool:
    for tok in re.split(r"[.\s]+", text.strip()):
        if tok in ("", "1"):
            continue
        m = _FACTOR.match(tok)
        if not m or m.group(1) not in _SYMBOLS:
            return False
        f, dims = _SYMBOLS[m.group(1)]
        e = sign * int(m.group(2) or 1)
        scale[0] *= f ** e
        for k, v in dims.items():
            acc[k] = acc.get(k, 0) + v * e
    return True


def base_unit(unit: str) -> tuple[float, dict[str, int]] | None:
    """``(factor, {base: exponent})`` of ``unit`` (zero exponents dropped), or None."""
    num, slash, den = unit.partition("/")
    if "/" in den:
        return None
    den = den.strip()
    if den.startswith("(") and den.endswith(")"):
        den = den[1:-1]
    acc: dict[str, int] = {}
    scale = [1.0]
    if not _product(num, 1, acc, scale) or (slash and not _product(den, -1, acc, scale)):
        return None
    return scale[0], {k: acc[k] for k in BASE if acc.get(k)}

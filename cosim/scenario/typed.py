"""Strict typed loading of plain data (YAML mappings) into dataclasses.

``load_typed(cls, data, file=...)`` builds ``cls`` from a mapping: every key must be a field,
every value must match the field's annotation, required fields (no default) must be present.
A violation raises :class:`~cosim.errors.InputError` naming the file and the dotted key, e.g.
``scenarios/x.yaml: experiment.step_size: expected a number, got 'fast'``.

Supported annotations: ``float`` (ints accepted), ``int``, ``bool``, ``str``, ``Any``,
``X | None``, ``list[X]``, ``tuple[X, ...]``, ``dict[str, X]``, ``Literal[...]`` and nested dataclasses.
"""
from __future__ import annotations

import dataclasses
import sys
import types
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

from cosim.errors import InputError

__all__ = ["load_typed", "to_plain", "load_yaml"]

_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    h = _HINTS.get(cls)
    if h is None:
        h = get_type_hints(cls, vars(sys.modules[cls.__module__]))
        _HINTS[cls] = h
    return h


def _fail(file: str, key: str, msg: str) -> InputError:
    where = f"{file}: " if file else ""
    return InputError(f"{where}{key or '<top>'}: {msg}")


def _tname(tp: Any) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "a boolean"
    if tp is str:
        return "a string"
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    return str(tp).replace("typing.", "")


def load_typed(tp: Any, data: Any, file: str = "", key: str = "") -> Any:
    """Convert ``data`` to type ``tp``, strictly. See the module docstring."""
    origin = get_origin(tp)
    if tp is Any:
        return data
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if data is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return load_typed(a, data, file, key)
            except InputError as exc:
                errors.append(exc)
        if len(errors) == 1:
            raise errors[0]
        raise _fail(file, key, f"expected one of {', '.join(_tname(a) for a in args)}, got {data!r}")
    if origin is Literal:
        choices = get_args(tp)
        if data not in choices:
            raise _fail(file, key, f"expected one of {', '.join(map(repr, choices))}, got {data!r}")
        return data
    if dataclasses.is_dataclass(tp):
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise _fail(file, key, f"expected a mapping, got {data!r}")
        hints = _hints(tp)
        fields = {f.name: f for f in dataclasses.fields(tp) if f.init}
        aliases = getattr(tp, "_aliases", {})  # yaml key -> field name (e.g. 'from' -> 'src')
        kw = {}
        for k, v in data.items():
            name = aliases.get(k, k)
            sub = f"{key}.{k}" if key else str(k)
            if name not in fields or name in aliases.values() and k not in aliases:
                known = [next((a for a, n in aliases.items() if n == f), f) for f in fields]
                raise _fail(file, sub, f"unknown key; known keys: {', '.join(known)}")
            kw[name] = load_typed(hints[name], v, file, sub)
        for name, f in fields.items():
            if name not in kw and f.default is dataclasses.MISSING and \
                    f.default_factory is dataclasses.MISSING:  # type: ignore[misc]
                yaml_name = next((a for a, n in aliases.items() if n == name), name)
                raise _fail(file, f"{key}.{yaml_name}" if key else yaml_name, "missing required key")
        obj = tp(**kw)
        check = getattr(obj, "validate", None)
        if check is not None:
            check(file, key)
        return obj
    if origin in (list, tuple):
        if not isinstance(data, (list, tuple)):
            raise _fail(file, key, f"expected a list, got {data!r}")
        args = get_args(tp)
        item = args[0] if args else Any
        out = [load_typed(item, v, file, f"{key}[{i}]") for i, v in enumerate(data)]
        return out if origin is list else tuple(out)
    if origin is dict:
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise _fail(file, key, f"expected a mapping, got {data!r}")
        kt, vt = get_args(tp) or (str, Any)
        return {str(k): load_typed(vt, v, file, f"{key}.{k}" if key else str(k))
                for k, v in data.items()}
    if tp is bool:
        if not isinstance(data, bool):
            raise _fail(file, key, f"expected a boolean, got {data!r}")
        return data
    if tp is int:
        if isinstance(data, bool) or not isinstance(data, int):
            raise _fail(file, key, f"expected an integer, got {data!r}")
        return data
    if tp is float:
        if isinstance(data, bool) or not isinstance(data, (int, float)):
            raise _fail(file, key, f"expected a number, got {data!r}")
        return float(data)
    if tp is str:
        if not isinstance(data, str):
            raise _fail(file, key, f"expected a string, got {data!r}")
        return data
    raise _fail(file, key, f"unsupported annotation {tp!r}")


def to_plain(obj: Any) -> Any:
    """Dataclasses -> plain dicts/lists (YAML keys, aliases restored, None kept)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        inv = {n: a for a, n in getattr(type(obj), "_aliases", {}).items()}
        return {inv.get(f.name, f.name): to_plain(getattr(obj, f.name))
                for f in dataclasses.fields(obj) if f.init}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    return obj


def yaml_loader():
    """A SafeLoader that also reads ``1e-3`` / ``5E+2`` as floats (YAML 1.2; PyYAML's 1.1 wants a dot)."""
    import re

    import yaml

    class Loader(yaml.SafeLoader):
        pass

    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$""", re.X),
        list("-+0123456789."))
    return Loader


def load_yaml(text: str) -> Any:
    import yaml

    return yaml.load(text, Loader=yaml_loader())

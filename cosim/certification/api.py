"""The certification as a Python object (``cosim.certify(...)``, :mod:`cosim.api`)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["Certification", "load_certification"]


class Certification:
    """A certification's answer: ``samples`` is a pandas DataFrame (one row per sample: its
    parameters and seeds, ``status``, ``met``, the run ``margin``, ``worst_criterion``, one
    ``margin:<metric>`` column per criterion, its ``run`` folder); every field of
    ``certify.json`` is an attribute (``lower_bound``, ``fraction_met``, ``worst``, ``criteria``,
    ``sensitivity``, ``falsification``, ...) and ``fields`` holds them all."""

    def __init__(self, fields: dict[str, Any], samples, folder: Path | None):
        self.fields, self.samples, self.folder = dict(fields), samples, folder

    def __getattr__(self, name: str):
        if name.startswith("_") or name not in self.__dict__.get("fields", {}):
            raise AttributeError(name)
        return self.fields[name]

    def __repr__(self) -> str:
        f = self.fields
        return (f"<Certification {f['scenario']}: met in {f['met']} of {f['samples']} samples, "
                f"at least {100 * f['lower_bound']:.1f} % at {100 * f['confidence']:g} % "
                f"confidence; worst margin {f['margin_min']:+.3g}>" if f.get("margin_min") is not None
                else f"<Certification {f['scenario']}: {f['samples']} samples>")


def load_certification(folder: Path | str) -> Certification:
    """The certification in ``folder`` (``certify.json`` and ``samples/``)."""
    import json

    from cosim.certification.results import read_samples
    from cosim.errors import InputError

    folder = Path(folder)
    try:
        fields = json.loads((folder / "certify.json").read_text())
        index = json.loads((folder / "samples" / "sweep.json").read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{folder}: no readable certification ({exc})") from None
    runs = [{"id": r["id"], "set": r["set"], "values": _values(r["set"])} for r in index["runs"]]
    return Certification(fields, read_samples(folder / "samples", runs, index["params"]), folder)


def _values(st: dict[str, str]) -> dict[str, Any]:
    from cosim.scenario.overrides import parse_scalar

    return {k: parse_scalar(v) for k, v in st.items()}

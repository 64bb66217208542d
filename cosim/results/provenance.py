"""``provenance.json`` of a run: what produced it (for the master to call; the report only reads it).

Keys: ``created_utc``, ``command`` (list of str or null), ``python``, ``platform``, ``git_commit``,
``git_dirty`` (bool or null), ``packages`` (name -> version or null), ``fmus`` (component ->
``{"path", "guid", "model_name", "fmi_version", "generation_tool", "sha256"}``), ``parameters``
(a scenario parameter's dotted key -> ``{"value", "unit", "source"}``: where a component's number
comes from, :mod:`cosim.runs.parameters`).
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
import platform
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any, Mapping, Sequence
from xml.etree import ElementTree

from cosim.atomic import write_atomic

PACKAGES = ("numpy", "scipy", "fmpy", "exudyn", "casadi", "pythonfmu", "control", "pyarrow",
            "plotly", "jinja2", "pyyaml", "typer", "dask")
REPO = Path(__file__).resolve().parents[2]


def package_versions(names: Sequence[str] = PACKAGES) -> dict[str, str | None]:
    from importlib import metadata
    out: dict[str, str | None] = {}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = None
    return out


def git_state(repo: Path = REPO) -> tuple[str | None, bool | None]:
    """``(commit, dirty)`` of the repository, ``(None, None)`` without git."""
    try:
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip() or None
        if commit is None:
            return None, None
        st = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                            capture_output=True, text=True, timeout=20)
        return commit, bool(st.stdout.strip()) if st.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None, None


#: the process's package versions and git state once :func:`pin_process_state` has run
_PINNED: dict[str, Any] = {}


def pin_process_state() -> None:
    """Record this process's package versions and git state once, for every later :func:`collect`:
    a long-lived sweep worker (:mod:`cosim.sweeps.pool`) runs the code it imported when it started, so
    that is the state its runs came from, and each run is spared a git call and the metadata scan."""
    _PINNED["packages"] = package_versions()
    _PINNED["git"] = git_state()


def fmu_info(path: Path | str) -> dict[str, Any]:
    """GUID, model name, FMI version and generation tool from an FMU's modelDescription.xml, plus
    the file's SHA-256. Unreadable fields are null."""
    path = Path(path)
    info: dict[str, Any] = {"path": str(path), "guid": None, "model_name": None, "fmi_version": None,
                            "generation_tool": None, "sha256": None}
    try:
        info["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
        with zipfile.ZipFile(path) as z:
            root = ElementTree.fromstring(z.read("modelDescription.xml"))
        info.update(guid=root.get("guid"), model_name=root.get("modelName"),
                    fmi_version=root.get("fmiVersion"), generation_tool=root.get("generationTool"))
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError):
        pass
    return info


def collect(fmus: Mapping[str, Path | str] | None = None, command: Sequence[str] | None = None,
            parameters: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The provenance record (see module docstring)."""
    commit, dirty = _PINNED["git"] if "git" in _PINNED else git_state()
    return {
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "command": list(command) if command is not None else None,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "git_commit": commit,
        "git_dirty": dirty,
        "packages": dict(_PINNED["packages"]) if "packages" in _PINNED else package_versions(),
        "fmus": {name: fmu_info(p) for name, p in (fmus or {}).items()},
        "parameters": dict(parameters or {}),
    }


def write_provenance(run_dir: Path | str, fmus: Mapping[str, Path | str] | None = None,
                     command: Sequence[str] | None = None,
                     parameters: Mapping[str, Any] | None = None) -> Path:
    """Write ``run_dir/provenance.json`` atomically; return its path."""
    out = Path(run_dir) / "provenance.json"
    return write_atomic(out, json.dumps(collect(fmus, command, parameters), indent=2) + "\n")

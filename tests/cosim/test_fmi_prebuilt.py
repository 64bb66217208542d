"""The FMI runtime's C pieces: built at install (setup.py) and used only while they match the sources."""
from __future__ import annotations

from pathlib import Path

import pytest

from cosim.fmi import runtime

pytestmark = pytest.mark.fmu


def test_the_install_built_pieces_are_used_when_their_stamp_matches():
    for source, stem in (("fmi2_pyslave.c", "fmi2_pyslave"), ("fmi2_call.c", "cosim_fmi2_call"),
                         ("law_call.c", "cosim_law_call")):
        so = runtime.prebuilt(source, stem)
        if so is None:
            pytest.skip("the install did not build the extensions (no compiler at install time)")
        assert so.parent == Path(runtime.__file__).resolve().parent and so.is_file()
        assert runtime._compile(source, stem) == so


def test_a_stale_piece_is_not_used_and_the_cache_build_takes_over(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(runtime, "source_digest", lambda source: "0" * 40)   # sources changed
    assert runtime.prebuilt("fmi2_pyslave.c", "fmi2_pyslave") is None
    so = runtime._compile("fmi2_pyslave.c", "fmi2_pyslave")
    if so is None:
        pytest.skip(f"no C compiler: {runtime.last_reason}")
    assert tmp_path in so.parents and so.name.startswith("fmi2_pyslave_")

"""cosim.atomic: unique temporary names beside the target, rename on success, no debris."""
from __future__ import annotations

import os
import threading

import pytest

from cosim.atomic import atomic_path, temp_name, write_atomic


def test_write_atomic_writes_text_and_bytes(tmp_path):
    p = tmp_path / "a.json"
    assert write_atomic(p, "x\n") == p
    assert p.read_text() == "x\n"
    write_atomic(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    assert sorted(os.listdir(tmp_path)) == ["a.json"]


def test_temporary_name_is_beside_the_target_and_names_the_process(tmp_path):
    p = tmp_path / "results.parquet"
    t = temp_name(p)
    assert t.parent == tmp_path
    assert t.name.startswith(f".results.parquet.{os.getpid()}.") and t.name.endswith(".part")
    assert len({temp_name(p) for _ in range(100)}) == 100


def test_two_concurrent_writers_of_one_path_never_share_a_temporary_file(tmp_path):
    p = tmp_path / "shared.txt"
    inside = threading.Barrier(2)
    seen: dict[str, str] = {}

    def writer(tag):
        with atomic_path(p) as tmp:
            seen[tag] = str(tmp)
            tmp.write_text(tag * 1000)
            inside.wait(timeout=10)      # both temporary files exist at once
            assert tmp.read_text() == tag * 1000   # nobody else wrote into mine

    threads = [threading.Thread(target=writer, args=(tag,)) for tag in "ab"]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(seen) == 2 and seen["a"] != seen["b"]
    assert p.read_text() in ("a" * 1000, "b" * 1000)     # one complete version landed
    assert sorted(os.listdir(tmp_path)) == ["shared.txt"]


def test_a_failed_write_leaves_no_temporary_file_and_keeps_the_old_content(tmp_path):
    p = tmp_path / "stats.json"
    p.write_text("old")
    with pytest.raises(RuntimeError, match="disk full"):
        with atomic_path(p) as tmp:
            tmp.write_text("half")
            raise RuntimeError("disk full")
    assert p.read_text() == "old"
    assert sorted(os.listdir(tmp_path)) == ["stats.json"]


def test_a_failed_encoding_leaves_no_temporary_file(tmp_path):
    p = tmp_path / "report.html"
    with pytest.raises(UnicodeEncodeError):
        write_atomic(p, "\udcff", encoding="utf-8")
    assert os.listdir(tmp_path) == []


def test_a_writer_that_removes_its_file_still_fails_cleanly(tmp_path):
    p = tmp_path / "x.fmu"
    with pytest.raises(FileNotFoundError):
        with atomic_path(p) as tmp:
            tmp.unlink()                 # os.replace then has nothing to rename
    assert os.listdir(tmp_path) == []

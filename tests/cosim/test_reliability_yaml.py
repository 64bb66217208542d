"""Hostile YAML (alias bombs, deep nesting, binary garbage, duplicate keys, huge files) is bad
input: exit 2 with one line naming the file, promptly, for ``cosim run`` and for ``cosim report``
on a shared run folder; ordinary anchors, merges and overrides still load."""
from __future__ import annotations

import collections
import os
import signal
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.cli import main
from cosim.typed import YAML_MAX_BYTES, load_yaml
from tests.support import TWO_MASS

N = int(os.environ.get("FUZZ_EXAMPLES", "100"))
COUNTS: collections.Counter = collections.Counter()


def bomb(levels=9):
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, levels):
        prev, cur = chr(ord("a") + i - 1), chr(ord("a") + i)
        lines.append(f"{cur}: &{cur} [" + ",".join([f"*{prev}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def valid_text():
    return Path(TWO_MASS).read_text()


HOSTILE = {
    "alias bomb in notes": valid_text() + "notes:\n" + "".join("  " + ln + "\n" for ln in bomb().splitlines()),
    "alias bomb at top": bomb(),
    "deep nesting (list)": "[" * 20000 + "]" * 20000,
    "deep nesting (map)": "".join("  " * i + f"k{i}:\n" for i in range(2000)) + "  " * 2000 + "v: 1\n",
    "duplicate key": valid_text() + "name: again\nname: twice\n",
    "duplicate nested key": valid_text().replace("experiment:\n", "experiment:\n  stop_time: 1\n  stop_time: 2\n", 1),
}


class Alarm:
    """Fail instead of hang: SIGALRM after ``s`` seconds."""
    def __init__(self, s=20):
        self.s = s

    def __enter__(self):
        def boom(*a):
            raise AssertionError("hung")
        self.old = signal.signal(signal.SIGALRM, boom)
        signal.alarm(self.s)

    def __exit__(self, *a):
        signal.alarm(0)
        signal.signal(signal.SIGALRM, self.old)


def expect_bad_input(capsys, argv, file):
    with Alarm():
        rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, (rc, err)
    assert err.startswith(f"error: {file}") and err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("what", list(HOSTILE))
def test_hostile_yaml_is_bad_input(tmp_path, capsys, what):
    p = tmp_path / "s.yaml"
    p.write_text(HOSTILE[what])
    err = expect_bad_input(capsys, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], p)
    assert not (tmp_path / "o" / "metrics.json").exists()
    COUNTS["hostile"] += 1
    if "duplicate" in what:
        assert "duplicate key" in err


def test_binary_and_oversized_files_are_bad_input(tmp_path, capsys):
    p = tmp_path / "s.yaml"
    p.write_bytes(bytes(range(256)) * 4)
    assert "not UTF-8" in expect_bad_input(capsys, ["run", str(p), "-q"], p)
    p.write_bytes(b"\x00\x01name: x\n")
    assert "not valid YAML" in expect_bad_input(capsys, ["run", str(p), "-q"], p)
    p.write_bytes(b"#" * (YAML_MAX_BYTES + 10))
    assert "larger than" in expect_bad_input(capsys, ["run", str(p), "-q"], p)


def test_crafted_resolved_yaml_in_a_run_folder_is_bad_input_for_report(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", TWO_MASS, "--out", str(out), "--stop-time", "0.01", "-q"]) == 0
    (out / "resolved.yaml").write_text(bomb())
    expect_bad_input(capsys, ["report", str(out)], out / "resolved.yaml")


def test_ordinary_anchors_merges_and_overrides_still_load():
    d = load_yaml("base: &b {m: 1.0, k: 2}\nx:\n  <<: *b\n  k: 3\ny: [*b, *b]\n")
    assert d == {"base": {"m": 1.0, "k": 2}, "x": {"m": 1.0, "k": 3}, "y": [{"m": 1.0, "k": 2}] * 2}
    assert load_yaml("[" * 60 + "]" * 60) is not None       # within the depth limit


@settings(max_examples=N, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(blob=st.binary(min_size=1, max_size=400), keep=st.integers(0, 2000))
def test_garbage_spliced_into_a_scenario_never_tracebacks(tmp_path_factory, capsys, blob, keep):
    """Random bytes spliced into a valid scenario: it runs (0), or is bad input (2); nothing else."""
    tmp = tmp_path_factory.mktemp("g")
    text = valid_text().encode()
    p = tmp / "s.yaml"
    p.write_bytes(text[:keep] + blob + text[keep:])
    with Alarm(60):
        rc = main(["run", str(p), "--out", str(tmp / "o"), "--stop-time", "0.005", "-q"])
    err = capsys.readouterr().err
    assert rc in (0, 2) and "Traceback" not in err, (rc, err)
    if rc == 2:
        assert err.count("\n") == 1
    COUNTS[f"garbage rc={rc}"] += 1


def test_zz_report_counts(capsys):
    with capsys.disabled():
        print(f"\nhostile YAML handled: {dict(COUNTS)}")


def test_a_file_read_again_is_parsed_from_its_current_bytes_into_a_new_copy(tmp_path):
    """The parse cache is keyed by the file's bytes: an edit is seen, and callers never share a
    document."""
    from cosim.typed import read_yaml_file

    p = tmp_path / "s.yaml"
    p.write_text("a: {b: 1}\n")
    first = read_yaml_file(p)
    first["a"]["b"] = 99
    assert read_yaml_file(p) == {"a": {"b": 1}}
    p.write_text("a: {b: 2}\n")
    assert read_yaml_file(p) == {"a": {"b": 2}}

"""Interrupts outside the stepping loop (set-up, writing) never exit 0, and the run folder is either
complete (metrics.json ok/failed, every file) or visibly incomplete (metrics.json running/failed)."""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import cosim.results.provenance as provenance
import cosim.system as system_mod
from cosim.cli import main
from tests.support import TWO_MASS

ROOT = Path(__file__).resolve().parents[2]
SHORT = ["--stop-time", "0.05", "-q"]


def metrics(out):
    return json.loads((out / "metrics.json").read_text())


def test_typer_interrupt_code_is_not_dropped(monkeypatch, capsys):
    """A KeyboardInterrupt Typer catches (its exit 130) is a failed command: exit 1."""
    import cosim.scenario.schema as schema

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(schema, "load_scenario", boom)
    assert main(["run", TWO_MASS, "--out", "/nonexistent-never-used", "-q"]) == 1
    assert "interrupted" in capsys.readouterr().err


def test_interrupt_while_the_commands_import_exits_1_without_traceback(monkeypatch, capsys):
    """Ctrl-C right after the command starts (its modules loading): exit 1, one line."""
    class Cut:
        def find_spec(self, name, path=None, target=None):
            if name == "cosim.cli.commands":
                raise KeyboardInterrupt
            return None

    monkeypatch.delitem(sys.modules, "cosim.cli.commands", raising=False)
    monkeypatch.setattr(sys, "meta_path", [Cut(), *sys.meta_path])
    assert main(["list"]) == 1
    assert capsys.readouterr().err == "interrupted\n"


def test_interrupt_while_building_leaves_previous_run_and_exits_1(tmp_path, monkeypatch):
    out = tmp_path / "out"
    assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == 0
    before = metrics(out)

    def boom(*a, **k):
        raise KeyboardInterrupt("interrupted (SIGTERM)")

    monkeypatch.setattr(system_mod, "build_system", boom)
    assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == 1
    assert metrics(out) == before and (out / "results.parquet").is_file()   # untouched, complete


def test_interrupt_after_the_folder_is_complete_ends_by_the_signal(tmp_path, monkeypatch, capsys):
    """An interrupt while the summary prints leaves the complete ok folder standing and reports the
    signal (-N), not a failed run (1): exit 1 always comes with a folder that says failed."""
    import cosim.cli.conventions as conventions

    def boom(*a, **k):
        raise KeyboardInterrupt("interrupted (SIGINT)")

    monkeypatch.setattr(conventions, "run_summary", boom)
    out = tmp_path / "out"
    assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == -signal.SIGINT
    assert f"after the run completed: {out} is complete" in capsys.readouterr().err
    assert metrics(out)["status"] == "ok" and (out / "report.html").is_file()


def test_a_signal_after_the_folder_is_complete_kills_the_process_by_it(tmp_path):
    """The console entry turns -N into death by signal N, as an interrupted program ends."""
    out = tmp_path / "out"
    code = ("import os, signal, sys\n"
            "import cosim.cli.conventions as c\n"
            "def late(*a, **k):\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "    return []\n"
            "c.run_summary = late\n"
            "from cosim.cli import entry\n"
            f"sys.argv = ['cosim', 'run', {TWO_MASS!r}, '--out', {str(out)!r}, '--stop-time', '0.05', '-q']\n"
            "entry()\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == -signal.SIGTERM, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr and "is complete" in p.stderr
    assert metrics(out)["status"] == "ok"


def test_an_interrupt_handled_inside_exec_still_exits_1(tmp_path):
    """CPython run with ``-m`` kills itself with SIGINT at exit once a KeyboardInterrupt has left
    an ``exec`` of source text, handled or not; an interrupt landing in such code while writing
    (a dataclass being built) is a failed run all the same: exit 1, not -2."""
    out = tmp_path / "out"
    (tmp_path / "cut_entry.py").write_text(
        "import sys\n"
        "import cosim.results.recorder as r\n"
        "def cut(*a, **k):\n"
        "    exec(\"raise KeyboardInterrupt('interrupted (SIGTERM)')\")\n"
        "r.Recorder.write_parquet = cut\n"
        "from cosim.cli import entry\n"
        f"sys.argv = ['cosim', 'run', {TWO_MASS!r}, '--out', {str(out)!r}, '--stop-time', '0.05', '-q']\n"
        "entry()\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ["PYTHONPATH"]])}
    p = subprocess.run([sys.executable, "-m", "cut_entry"], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 1, (p.returncode, p.stderr)
    assert "interrupted (SIGTERM) while writing results.parquet" in p.stderr
    assert metrics(out)["status"] == "failed"


def test_interrupt_while_writing_marks_the_run_failed(tmp_path, monkeypatch, capsys):
    def boom(*a, **k):
        raise KeyboardInterrupt("interrupted (SIGINT)")

    monkeypatch.setattr(provenance, "write_provenance", boom)
    out = tmp_path / "out"
    assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "interrupted (SIGINT) while writing" in err
    m = metrics(out)
    assert m["status"] == "failed" and "interrupted (SIGINT) while writing" in m["reason"]
    assert m["steps"] == 50                               # what was computed is kept
    assert (out / "results.parquet").is_file()
    assert not [p for p in os.listdir(out) if p.endswith(".part")]


def test_interrupt_while_writing_the_report_leaves_a_complete_run(tmp_path, monkeypatch, capsys):
    """The report is derived from files already written: an interrupt while it is written ends
    the command by the signal (not exit 1), and the folder says ok with every other file."""
    import cosim.report as report

    def boom(*a, **k):
        raise KeyboardInterrupt("interrupted (SIGINT)")

    monkeypatch.setattr(report, "write_report", boom)
    out = tmp_path / "out"
    assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == -signal.SIGINT
    err = capsys.readouterr().err
    assert "Traceback" not in err and f"{out} is complete" in err
    assert f"its report was not written (cosim report {out} writes it)" in err
    m = metrics(out)
    assert m["status"] == "ok" and m["steps"] == 50
    assert (out / "provenance.json").is_file() and not (out / "report.html").exists()
    assert not [p for p in os.listdir(out) if p.endswith(".part")]
    monkeypatch.undo()
    assert main(["report", str(out)]) == 0 and (out / "report.html").is_file()


def test_disk_full_while_writing_results_is_a_failed_run(tmp_path, monkeypatch, capsys):
    import errno

    import cosim.results.recorder as recorder

    def full(self, path, meta=None):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(recorder.Recorder, "write_parquet", full)
    out = tmp_path / "out"
    assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == 1
    assert "Traceback" not in capsys.readouterr().err
    m = metrics(out)
    assert m["status"] == "failed" and "No space left on device" in m["reason"]
    assert "results.parquet" in m["reason"] and m["steps"] == 50


def test_disk_full_while_writing_the_report_is_a_failed_run(tmp_path, monkeypatch):
    import errno

    import cosim.report.html as html

    def full(path, text):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(html, "_write", full)
    out = tmp_path / "out"
    assert main(["run", TWO_MASS, "--out", str(out), *SHORT]) == 1
    m = metrics(out)
    assert m["status"] == "failed" and "report.html" in m["reason"]
    assert (out / "results.parquet").is_file() and not (out / "report.html").exists()


def test_signals_at_random_moments_never_exit_0(tmp_path):
    """SIGINT/SIGTERM at random moments of set-up, stepping and writing of a short run: the exit is
    never 0 unless the run finished first, never a crash by signal other than the one sent, and
    metrics.json (if any) is ok only beside a complete folder."""
    rng = random.Random(17)
    outcomes = {}
    for i in range(6):
        sig = (signal.SIGINT, signal.SIGTERM)[i % 2]
        out = tmp_path / f"o{i}"
        p = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", TWO_MASS, "--stop-time", "0.5",
                              "--out", str(out), "-q"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
        time.sleep(rng.uniform(0.0, 3.0))
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
        assert "Traceback" not in err, err
        assert p.returncode in (0, 1, -sig), (p.returncode, err)
        if (out / "metrics.json").is_file():
            st = metrics(out)["status"]
            assert st in ("ok", "failed", "running")
            if st == "ok":      # finished before the signal (which may then land at shut-down)
                assert (out / "provenance.json").is_file()
                assert (out / "report.html").is_file() or "its report was not written" in err
            if p.returncode == 0:
                assert st == "ok"
            if p.returncode == 1:
                assert st == "failed"
        outcomes[p.returncode] = outcomes.get(p.returncode, 0) + 1
    assert sum(outcomes.values()) == 6


def test_disk_full_during_checkpoints_keeps_the_run_going(tmp_path, monkeypatch, capsys):
    import errno

    import cosim.results.recorder as recorder

    real = recorder.Recorder.write_parquet
    tried = []

    def full_for_partials(self, path, meta=None):
        if Path(path).name == "results.partial.parquet":
            tried.append(path)
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, path, meta)

    monkeypatch.setattr(recorder.Recorder, "write_parquet", full_for_partials)
    out = tmp_path / "out"
    assert main(["run", TWO_MASS, "--out", str(out), "--stop-time", "0.3", "-q",
                 "--set", "experiment.checkpoint_s=1e-9"]) == 0
    err = capsys.readouterr().err
    assert len(tried) > 1 and err.count("warning: checkpoint") == 1 and "Traceback" not in err
    m = metrics(out)
    assert m["status"] == "ok" and m["steps"] == 300 and (out / "results.parquet").is_file()


def test_a_signal_while_cosim_components_imports_is_the_interrupt(monkeypatch):
    """The handler imports nothing: a SIGTERM landing while ``cosim.components`` is still being
    imported (no FMUComponent yet, so no FMU can be running) raises the interrupt, not an
    ImportError from a half-initialised package."""
    import types

    import cosim.cli.run as cli_run

    old = cli_run.install_signal_handlers()
    try:
        half = types.ModuleType("cosim.components")       # as sys.modules holds it mid-import
        monkeypatch.setitem(sys.modules, "cosim.components", half)
        monkeypatch.setattr(cli_run, "_FMU_CODES", set())
        with pytest.raises(KeyboardInterrupt, match=r"interrupted \(SIGTERM\)"):
            cli_run._on_signal(signal.SIGTERM, sys._getframe())
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        cli_run._PENDING.clear()
        from cosim.master.interrupts import _INTERRUPTS
        _INTERRUPTS.clear()


def _frame_in(filename: str):
    ns: dict = {}
    exec(compile("import sys\nframe = sys._getframe()", filename, "exec"), ns)
    return ns["frame"]


@pytest.mark.parametrize("filename, raises", [("<frozen importlib._bootstrap>", False),
                                              ("/some/module.py", True)])
def test_a_signal_inside_importlibs_machinery_is_deferred_not_lost(filename, raises):
    """A signal landing in importlib's own code (a module lock's weakref callback, where an
    exception is printed as ignored and lost) is deferred to the next 2 ms check; elsewhere it
    raises at once."""
    import cosim.cli.run as run

    old = run.install_signal_handlers()
    try:
        if raises:
            with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
                run._on_signal(signal.SIGTERM, _frame_in(filename))
        else:
            run._on_signal(signal.SIGTERM, _frame_in(filename))      # deferred: no raise here
            assert run._PENDING == ["interrupted (SIGTERM)"]
            assert signal.getitimer(signal.ITIMER_REAL)[0] > 0.0     # the re-check is armed
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        run._PENDING.clear()
        run._RECEIVED.clear()
        run.restore_signal_handlers(old)

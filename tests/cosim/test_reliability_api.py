"""One error type at the API: every public function of ``cosim`` (and every method of ``Run``)
raises the documented InputError, naming the function and the argument, for an argument of the
wrong type or value; never a raw ValueError, TypeError or AttributeError."""
from __future__ import annotations

import inspect
from pathlib import Path

import pytest

import cosim
from cosim import api
from tests.support import TWO_MASS


class Wrong:
    """A value of a type no parameter of the API takes."""

    def __repr__(self):
        return "<Wrong>"


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    out = tmp_path_factory.mktemp("api") / "run"
    return cosim.run(TWO_MASS, stop_time=0.01, out=out)


def valid_arguments(fn_name: str, saved, tmp: Path) -> tuple[list, dict]:
    """Valid required arguments of each function (the wrong one is laid over them)."""
    return {"run": ([TWO_MASS], {"stop_time": 0.01}),
            "load_run": ([saved.folder], {}),
            "compare": ([[saved.folder, saved.folder]], {"out": tmp / "cmp.html"}),
            "scenarios": ([], {}),
            "sweep": ([TWO_MASS, ["components.mass1.parameters.k=5"]], {"stop_time": 0.01, "workers": 1}),
            "stability": (["case2"], {}),
            "certify": (["liver-scan", 2], {"stop_time": 0.01, "workers": 1}),
            "Run.report": ([saved, tmp / "r.html"], {}),
            "Run.save": ([saved, tmp / "saved"], {}),
            "Run.plot": ([saved, "mass1.x"], {})}[fn_name]


def public_functions():
    out = [(n, getattr(api, n)) for n in api.__all__ if inspect.isfunction(getattr(api, n))]
    out += [(f"Run.{n}", getattr(api.Run, n)) for n in ("report", "save", "plot")]
    return out


def parameters():
    """(function name, function, parameter) for every annotated parameter of the API, and the
    stability entry point's own."""
    cases = []
    for name, fn in public_functions():
        sig = inspect.signature(fn)
        for p in sig.parameters.values():
            if p.name == "self" or p.kind is inspect.Parameter.VAR_KEYWORD:
                continue
            cases.append((name, p.name))
    from importlib.metadata import entry_points

    study = {ep.name: ep for ep in entry_points(group="cosim.api")}["stability"].load()
    cases += [("stability", p) for p in inspect.signature(study).parameters if p != "scenario"]
    return cases


@pytest.mark.parametrize("fn_name,param", parameters(), ids=[f"{f}-{p}" for f, p in parameters()])
def test_a_wrong_type_for_any_argument_is_input_error_naming_it(tmp_path, saved, fn_name, param):
    fn = dict(public_functions())[fn_name]
    args, kwargs = valid_arguments(fn_name, saved, tmp_path)
    sig = inspect.signature(fn)
    names = [p for p in sig.parameters if p != "self"] if fn_name.startswith("Run.") else list(sig.parameters)
    p = sig.parameters.get(param)
    if p is not None and p.kind is inspect.Parameter.VAR_POSITIONAL:
        args = args[:1] + [Wrong()]
    elif p is not None and p.kind in (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD) \
            and names.index(param) < len(args) - (1 if fn_name.startswith("Run.") else 0):
        i = names.index(param) + (1 if fn_name.startswith("Run.") else 0)
        args = args[:i] + [Wrong()] + args[i + 1:]
    else:
        kwargs = {**kwargs, param: Wrong()}
    with pytest.raises(cosim.InputError) as exc:
        fn(*args, **kwargs)
    shown = fn_name.split(".")[-1]
    assert str(exc.value).startswith(f"{shown}: {param}: expected "), str(exc.value)
    assert "<Wrong>" in str(exc.value)


REPORTED = [  # the reproducers: (call, words)
    (lambda: cosim.run(TWO_MASS, set="a=1"), "run: set: expected a mapping"),
    (lambda: cosim.run(TWO_MASS, set=5), "run: set: expected"),
    (lambda: cosim.run(TWO_MASS, set={5: 1}), "run: set: expected a mapping with string keys"),
    (lambda: cosim.run(None), "run: scenario: expected a string or a path"),
    (lambda: cosim.run(5), "run: scenario: expected"),
    (lambda: cosim.run(TWO_MASS, out=5), "run: out: expected"),
    (lambda: cosim.load_run(None), "load_run: folder: expected"),
    (lambda: cosim.stability("case2", foo=1), "stability: got an unexpected keyword argument 'foo'"),
    (lambda: cosim.compare("dir", out="x.html"), "compare: runs: expected a list"),
    (lambda: cosim.compare([], out="x.html"), "compare: runs: at least one run is needed"),
    (lambda: cosim.run(TWO_MASS, use="gpu"), "use: expected fmu or block"),
    (lambda: cosim.run(TWO_MASS, stop_time=-1.0), "stop_time: must exceed start_time"),
    (lambda: cosim.run(TWO_MASS, master="jacobbi"), "jacobbi"),
    (lambda: cosim.run(TWO_MASS, criteria="no"), "run: criteria: expected True or False"),
    (lambda: cosim.load_run("/nonexistent/folder"), "run folder not found"),
    (lambda: cosim.sweep(TWO_MASS, "k=1"), "sweep: grid: expected"),
    (lambda: cosim.sweep(TWO_MASS, {"components.mass1.parameters.k": 5}), "sweep: grid: expected"),
    (lambda: cosim.sweep(TWO_MASS, ["components.mass1.parameters.k=5"], workers=0), "--workers: must be >= 1"),
    (lambda: cosim.sweep(TWO_MASS, [], workers=1), "--grid: at least one"),
]


@pytest.mark.parametrize("call,words", REPORTED, ids=[w[:40] for _, w in REPORTED])
def test_the_reported_calls_are_input_errors(call, words):
    with pytest.raises(cosim.InputError, match=None) as exc:
        call()
    assert words in str(exc.value), str(exc.value)
    assert "\n" not in str(exc.value)


def test_a_run_in_memory_saved_and_reported_through_checked_paths(tmp_path, saved):
    mem = cosim.run(TWO_MASS, stop_time=0.01)
    with pytest.raises(cosim.InputError, match="Run.report: this run has no folder"):
        mem.report()
    with pytest.raises(cosim.InputError, match=r"--out .*is a folder"):
        mem.report(tmp_path)
    with pytest.raises(cosim.InputError, match="Run.plot: unknown variable 'nope'"):
        saved.plot("nope")
    assert mem.save(tmp_path / "kept").is_dir()

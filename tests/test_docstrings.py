"""The public face: every name in ``antid.__all__`` is documented numpy-style (Parameters,
Returns, Examples) and its examples run (as python-control's docstring test checks)."""
from __future__ import annotations

import doctest
import inspect
import subprocess
import sys

import pytest

import antid


def _sections(doc: str) -> set[str]:
    lines = doc.splitlines()
    return {lines[i].strip() for i in range(len(lines) - 1)
            if lines[i + 1].strip() and set(lines[i + 1].strip()) == {"-"}
            and len(lines[i + 1].strip()) == len(lines[i].strip())}


def _takes_arguments(obj) -> bool:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return False
    return any(p.name not in ("self", "cls") for p in sig.parameters.values())


@pytest.mark.parametrize("name", antid.__all__)
def test_public_name_is_documented_numpy_style(name):
    obj = getattr(antid, name)
    doc = inspect.getdoc(obj) or ""
    assert doc, f"{name} has no docstring"
    sections = _sections(doc)
    assert "Examples" in sections, f"{name}: no Examples section"
    if _takes_arguments(obj) and not issubclass_safe(obj, BaseException):
        assert "Parameters" in sections or "Attributes" in sections, f"{name}: no Parameters section"
    if inspect.isfunction(obj):
        assert "Returns" in sections, f"{name}: no Returns section"


def issubclass_safe(obj, cls) -> bool:
    return inspect.isclass(obj) and issubclass(obj, cls)


@pytest.mark.parametrize("name", antid.__all__)
def test_public_examples_run(name):
    obj = getattr(antid, name)
    finder = doctest.DocTestFinder(recurse=False)
    tests = finder.find(obj, name, globs={})
    assert tests and any(t.examples for t in tests), f"{name}: no runnable example"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for t in tests:
        runner.run(t)
    assert runner.failures == 0, f"{name}: {runner.failures} example(s) failed (run pytest -rA for the output)"


def test_import_is_lazy_and_names_resolve():
    # ``import antid`` loads none of the heavy libraries; every public name then resolves
    code = ("import sys, antid; heavy = [m for m in ('control', 'matplotlib', 'scipy') if m in sys.modules]; "
            "print(heavy); [getattr(antid, n) for n in antid.__all__]; "
            "print(sorted(set(antid.__all__) - set(dir(antid))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[0] == "[]" and out[1] == "[]"
    with pytest.raises(AttributeError):
        antid.no_such_name  # noqa: B018

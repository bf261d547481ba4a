"""The docstrings tell the truth: every ``>>>`` example in gsdit runs and prints what it shows, and every
``from gsdit... import ...`` line written in a docstring imports."""

import ast
import doctest
import importlib
import pkgutil
import re

import pytest

import gsdit

MODULES = sorted(m.name for m in pkgutil.walk_packages(gsdit.__path__, "gsdit."))
_IMPORT_LINE = re.compile(r"^\s*(?:>>>\s*)?from (gsdit(?:\.\w+)*) import ([\w, ()]+)$", re.M)


def _docstrings(module):
    tree = ast.parse(importlib.util.find_spec(module).loader.get_source(module))
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node)
            if doc:
                yield doc


@pytest.mark.parametrize("module", MODULES)
def test_docstring_examples_run(module):
    mod = importlib.import_module(module)
    finder, runner = (
        doctest.DocTestFinder(exclude_empty=True),
        doctest.DocTestRunner(optionflags=doctest.ELLIPSIS),
    )
    for test in finder.find(mod, module):
        if test.examples:
            runner.run(test)
    assert runner.failures == 0, f"{runner.failures} docstring example(s) of {module} fail"


@pytest.mark.parametrize("module", MODULES)
def test_docstring_imports_resolve(module):
    for doc in _docstrings(module):
        for source, names in _IMPORT_LINE.findall(doc):
            target = importlib.import_module(source)
            for name in (n.strip(" ()") for n in names.split(",")):
                if name:
                    assert hasattr(target, name) or importlib.util.find_spec(f"{source}.{name}"), (
                        f"{module}: its docstring imports {name} from {source}, which has no such name"
                    )


def test_examples_exist():
    """The suite runs real examples (not an empty finder)."""
    count = 0
    for module in MODULES:
        for test in doctest.DocTestFinder().find(importlib.import_module(module), module):
            count += len(test.examples)
    assert count >= 5

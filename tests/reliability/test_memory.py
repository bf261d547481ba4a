"""Reliability of ``gsdit dit memory`` and its library functions (:mod:`gsdit.dit.memory_estimate`): bad
models, shapes and output files are refused in one line before any model is built or traced, and nothing is
written.

Category: ``memory``. Each docstring says whether the case failed before this suite ("defect before") or
was already answered well ("clean before").
"""

from __future__ import annotations

import pytest
from harness import assert_refused

from gsdit.errors import InputError


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--model", "7b"], "--model"),
        (["--model", "2b", "--model", "nope"], "--model"),
        (["--frames", "50"], "--frames"),
        (["--size", "30x30"], "--size"),
        (["--size", "big"], "--size"),
        (["--out", "memory.txt"], "--out"),
    ],
)
def test_memory_bad_options_refused_before_tracing(tmp_path, capsys, args, needle):
    """``gsdit dit memory`` checks its options before building or tracing any model (clean before: the
    command is new)."""
    args = [tmp_path / a if a.endswith(".txt") else a for a in args]
    assert_refused(["dit", "memory", *args], tmp_path, capsys, needle)


def test_memory_unknown_model_library():
    """``estimate`` / ``component_counts`` name the model they do not know (clean before: new API)."""
    from gsdit.dit.memory import component_counts
    from gsdit.dit.memory_estimate import estimate

    for fn in (component_counts, estimate):
        with pytest.raises(InputError, match="model must be one of 2b, 5b, 1.5-5b"):
            fn("7b")

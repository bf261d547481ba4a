"""Typer sub-apps mounted by :mod:`gsdit.cli`: ``gsdit eval …`` and ``gsdit synth …``."""

from gsdit.commands.eval_cmd import eval_app
from gsdit.commands.synth_cmd import synth_app

__all__ = ["eval_app", "synth_app"]

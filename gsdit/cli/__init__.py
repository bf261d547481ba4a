"""The ``gsdit`` command line (the roof: nothing else in gsdit imports it).

One thin typer file per command group; what the commands do lives in :mod:`gsdit.pipeline`.
"""

from gsdit.cli.app import app, main

__all__ = ["app", "main"]

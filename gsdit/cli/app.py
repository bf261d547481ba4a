"""The ``gsdit`` command line: one typer app over :mod:`gsdit.pipeline`.

Every command turns bad input into ``error: <one line>`` on stderr and exit code 2, and writes its
outputs atomically (nothing half-written is left behind). Ctrl-C exits with 130; SIGTERM and SIGHUP
remove the temporary entries being written and exit with 128 + the signal
(:func:`gsdit.utils.signals.exit_on_signal`).
"""

from __future__ import annotations

import logging
import sys

import typer
from rich.logging import RichHandler
from rich.markup import escape

from gsdit.cli.dit import dit_app
from gsdit.cli.eval import eval_app
from gsdit.cli.prepare import prepare_cmd
from gsdit.cli.render import demo_cmd, depth_cmd, generate_cmd, render_cmd
from gsdit.cli.synth import synth_app
from gsdit.cli.track import track_cmd
from gsdit.cli.train import train_app
from gsdit.cli.trajectory import trajectory_app
from gsdit.cli.view import view_cmd
from gsdit.errors import InputError
from gsdit.utils.progress import err_console
from gsdit.utils.signals import exit_on_signal

__all__ = ["app", "main"]

log = logging.getLogger("gsdit")

app = typer.Typer(
    name="gsdit",
    help="Re-shoot a monocular video with new cameras through pseudo 4D Gaussian fields (GS-DiT).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command("demo")(demo_cmd)
app.command("render")(render_cmd)
app.command("generate")(generate_cmd)
app.command("track")(track_cmd)
app.command("depth")(depth_cmd)
app.command("view")(view_cmd)
app.command("prepare")(prepare_cmd)
app.add_typer(trajectory_app, name="trajectory")
app.add_typer(train_app, name="train")
app.add_typer(dit_app, name="dit")
app.add_typer(eval_app, name="eval")
app.add_typer(synth_app, name="synth")


def _setup_logging(verbose: bool) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(message)s",
        handlers=[RichHandler(console=err_console, show_path=False, show_time=False)],
        force=True,
    )
    for noisy in ("numba", "matplotlib", "PIL", "urllib3", "httpx", "filelock"):
        logging.getLogger(noisy).setLevel(logging.WARNING)


@app.callback()
def _root(verbose: bool = typer.Option(False, "--verbose", "-v", help="Debug logging.")) -> None:
    _setup_logging(verbose)


def main(argv: list[str] | None = None) -> None:
    """Console entry point: runs the app, turning bad input into a one-line error and exit code 2."""
    try:
        with exit_on_signal():
            app(args=argv, prog_name="gsdit")
    except InputError as e:
        # The message is text, not markup: "[0 1]" or ":ten:" must print as written.
        err_console.print(
            f"[bold red]error:[/] {escape(str(e))}", highlight=False, soft_wrap=True, emoji=False
        )
        sys.exit(2)
    except KeyboardInterrupt:
        err_console.print("interrupted")
        sys.exit(130)

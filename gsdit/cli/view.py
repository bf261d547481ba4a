"""``gsdit view``: the 4D field in a browser, with keyframed camera design (:mod:`gsdit.view`)."""

from __future__ import annotations

import inspect
import time
from pathlib import Path

import typer

from gsdit.cli.options import grouped
from gsdit.pipeline.options import ClipOptions, DepthOptions, FieldOptions
from gsdit.utils.progress import console, err_console
from gsdit.view.ports import LOCAL_HOSTS, free_port
from gsdit.view.sources import load_view_source

__all__ = ["view_cmd"]

SOURCE_HELP = (
    "An output folder of `gsdit render`, a field.npz, or a clip (video, frame folder, RGB-D folder) "
    "with --depth."
)


@grouped
def view_cmd(
    clip: ClipOptions,
    depth: DepthOptions,
    field: FieldOptions,
    out: Path | None = typer.Option(
        None, "--out", "-o", help="Where the page saves paths and renders (default: the output folder)."
    ),
    port: int = typer.Option(8080, help="Port (taken: the next free one)."),
    host: str = typer.Option("127.0.0.1", help="Address to listen on; another than 127.0.0.1 exposes it."),
    prefetch: bool = typer.Option(
        True, "--prefetch/--no-prefetch", help="Pre-render the selected camera's frames while idle."
    ),
) -> None:
    """Show SOURCE's field and cameras in a browser; design a camera path, look through it, save, render."""
    chosen = free_port(host, port)  # before any work: a bad host or port fails at once
    if host not in LOCAL_HOSTS:
        err_console.print(
            f"warning: --host {host} lets every machine that reaches this one use the viewer (and write "
            "into its output folder)",
            highlight=False,
            markup=False,
        )
    source = load_view_source(clip, depth, field, out)
    from gsdit.view.app import ViewerApp  # viser: only for this command

    app = ViewerApp(source, host=host, port=chosen, prefetch=prefetch)
    if app.port != port and port != 0:
        console.print(f"port {port} is in use: serving on {app.port}", highlight=False)
    console.print(
        f"gsdit view: {app.url}  ({source.kind} {source.name}, {source.num_frames} frames, "
        f"{len(source.cameras)} cameras; writes into {source.out_dir}/; Ctrl-C to stop)",
        highlight=False,
        markup=False,
    )
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        console.print("gsdit view: stopped", highlight=False)
    finally:
        app.stop()


# The clip argument is SOURCE here (a clip, a field.npz or an output folder).
_sig = inspect.signature(view_cmd)
_params = [
    p.replace(default=typer.Argument(..., help=SOURCE_HELP, metavar="SOURCE")) if p.name == "video" else p
    for p in _sig.parameters.values()
]
view_cmd.__signature__ = _sig.replace(parameters=_params)

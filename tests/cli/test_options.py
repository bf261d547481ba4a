"""Option groups (dataclasses) expanded into typer options by gsdit.cli.options.grouped."""

from dataclasses import dataclass
from pathlib import Path

import typer
from typer.testing import CliRunner

from gsdit.cli.options import grouped
from gsdit.pipeline.options import ClipOptions, OutputOptions, opt


@dataclass(frozen=True)
class _Extra:
    level: int = opt(3, "How much.", "--level", "-l")
    name: str | None = opt(None, "A name.")


def _app(seen):
    app = typer.Typer()

    @app.command()
    @grouped
    def cmd(clip: ClipOptions, extra: _Extra, verbose: bool = typer.Option(False)) -> None:
        seen.update(clip=clip, extra=extra, verbose=verbose)

    @app.command()
    def other() -> None:  # a second command keeps typer from collapsing the app into one command
        pass

    return app


def test_groups_become_options_with_their_defaults_and_help():
    seen = {}
    res = CliRunner().invoke(_app(seen), ["cmd", "v.mp4", "-n", "5", "-l", "7", "--verbose"])
    assert res.exit_code == 0, res.output
    assert seen["clip"] == ClipOptions(video=Path("v.mp4"), frames=5)
    assert seen["extra"] == _Extra(level=7)
    assert seen["verbose"] is True
    help_text = CliRunner().invoke(_app({}), ["cmd", "--help"]).output
    assert "How much." in help_text and "Take every STRIDE-th frame." in help_text


def test_required_fields_stay_required():
    app = typer.Typer()

    @app.command()
    @grouped
    def cmd(out: OutputOptions) -> None:
        pass

    @app.command()
    def other() -> None:
        pass

    res = CliRunner().invoke(app, ["cmd", "--ply"])
    assert res.exit_code == 2 and "--out" in res.output

"""Typer commands whose options come from documented dataclasses (:mod:`gsdit.pipeline.options`).

A command declares a parameter annotated with an option-group dataclass; :func:`grouped` expands that
parameter into one CLI option per dataclass field (flag from the field name or ``metadata["flags"]``, help
from ``metadata["help"]``, default from the field) and hands the command a filled-in instance::

    @app.command()
    @grouped
    def render(clip: ClipOptions, depth: DepthOptions, verbose: bool = typer.Option(False)) -> None: ...

Field names must be unique across the groups of one command.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import typing

import typer

__all__ = ["grouped", "group_parameters"]


def _is_group(annotation) -> bool:
    return isinstance(annotation, type) and dataclasses.is_dataclass(annotation)


def group_parameters(cls: type) -> list[inspect.Parameter]:
    """The typer parameters of an option-group dataclass, one per field."""
    hints = typing.get_type_hints(cls)
    params = []
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = ...
        if meta.get("argument"):
            info = typer.Argument(
                default, help=meta.get("help"), metavar=f.name.upper(), show_default=default is not ...
            )
        else:
            info = typer.Option(default, *meta.get("flags", ()), help=meta.get("help"))
        params.append(
            inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=info, annotation=hints[f.name])
        )
    return params


def grouped(func):
    """Expand ``func``'s option-group parameters into CLI options (see the module docstring)."""
    hints = typing.get_type_hints(func)
    sig = inspect.signature(func)
    groups = {name: hints[name] for name in sig.parameters if _is_group(hints.get(name))}
    fields = {name: [f.name for f in dataclasses.fields(cls)] for name, cls in groups.items()}
    params: list[inspect.Parameter] = []
    for name, p in sig.parameters.items():
        if name in groups:
            params += group_parameters(groups[name])
        else:
            params.append(
                p.replace(kind=inspect.Parameter.KEYWORD_ONLY, annotation=hints.get(name, p.annotation))
            )
    names = [p.name for p in params]
    dupes = {n for n in names if names.count(n) > 1}
    assert not dupes, f"{func.__name__}: option names used twice: {sorted(dupes)}"

    @functools.wraps(func)
    def wrapper(**kwargs):
        for name, cls in groups.items():
            kwargs[name] = cls(**{f: kwargs.pop(f) for f in fields[name]})
        return func(**kwargs)

    wrapper.__signature__ = inspect.Signature(params)
    wrapper.__annotations__ = {p.name: p.annotation for p in params}
    del wrapper.__wrapped__  # typer must read the expanded signature, not func's
    return wrapper

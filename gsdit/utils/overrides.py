"""``--set FIELD=VALUE`` options of the training commands, parsed once for every entry point."""

from __future__ import annotations

import json
from typing import Any

from gsdit.errors import InputError

__all__ = ["parse_overrides"]


def parse_overrides(items: list[str], json_values: bool = False) -> dict[str, Any]:
    """``{FIELD: VALUE}`` of ``FIELD=VALUE`` strings (both stripped).

    ``json_values``: a value that is valid JSON (``12``, ``[128, 256]``, ``{"depth_init": "reference"}``) is
    decoded, any other stays a string; otherwise every value stays a string (the config parses it).
    """
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise InputError(f"--set expects FIELD=VALUE, got {item!r}")
        k, v = (x.strip() for x in item.split("=", 1))
        if not k:
            raise InputError(f"--set expects FIELD=VALUE with a field name, got {item!r}")
        if json_values:
            try:
                v = json.loads(v)
            except json.JSONDecodeError:
                pass
        out[k] = v
    return out

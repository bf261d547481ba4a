"""Sizes a user asks for: parsed once, and bounded (by the rasterizer's :data:`MAX_PIXELS`) so that a
typo cannot ask for hundreds of GiB."""

from __future__ import annotations

from gsdit.errors import InputError
from gsdit.io.preprocess import parse_size as _parse
from gsdit.render.constants import MAX_PIXELS  # the rasterizer's limit: 8192² ≈ 67 Mpx

__all__ = ["MAX_PIXELS", "MAX_FRAMES", "parse_size", "check_pixels", "check_frames"]

MAX_FRAMES = 100_000
"""Most frames a camera path or clip may have (an hour at 24 fps is 86,400)."""


def parse_size(text: str | None, flag: str = "--size") -> tuple[int, int] | None:
    """``'320x512'`` → ``(320, 512)`` as (height, width); None stays None. At most :data:`MAX_PIXELS`.

    >>> parse_size("320x512")
    (320, 512)
    >>> parse_size("100000x100000")
    Traceback (most recent call last):
    ...
    gsdit.errors.InputError: --size 100000x100000 is 10000 Mpx; at most 67 Mpx
    """
    if text is None:
        return None
    try:
        h, w = _parse(text)
    except InputError:
        raise InputError(f"{flag} must be HEIGHTxWIDTH such as 320x512, got {text!r}") from None
    return check_pixels(h, w, flag, text)


def check_pixels(h: int, w: int, flag: str = "--size", text: str | None = None) -> tuple[int, int]:
    """``(h, w)`` if the image has at most :data:`MAX_PIXELS` pixels."""
    if h * w > MAX_PIXELS:
        shown = text if text is not None else f"{h}x{w}"
        raise InputError(f"{flag} {shown} is {h * w / 1e6:.0f} Mpx; at most {MAX_PIXELS / 1e6:.0f} Mpx")
    return h, w


def check_frames(n: int | None, flag: str = "--frames") -> int | None:
    """A frame count in 1..:data:`MAX_FRAMES` (None stays None)."""
    if n is None:
        return None
    if not 1 <= int(n) <= MAX_FRAMES:
        raise InputError(f"{flag} must be between 1 and {MAX_FRAMES}, got {n}")
    return int(n)

"""A contact sheet: one row per video (the input, then every camera), columns at chosen frames."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from gsdit.io.atomic import atomic_path

__all__ = ["contact_sheet", "save_contact_sheet"]


def _to_uint8(img: np.ndarray) -> np.ndarray:
    if img.dtype == np.uint8:
        return img
    return (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)


def contact_sheet(
    rows: Sequence[tuple[str, np.ndarray]],  # (label, video [T, H, W, 3])
    frame_indices: Sequence[int] | None = None,  # default: first, middle, last
    thumb_width: int = 256,
    label_width: int = 190,
) -> np.ndarray:  # [H_sheet, W_sheet, 3] uint8
    """Tile the chosen frames of every video into one image, each row labelled with its name."""
    if not rows:
        raise ValueError("contact sheet needs at least one video")
    T = min(v.shape[0] for _, v in rows)
    idx = list(frame_indices) if frame_indices is not None else sorted({0, (T - 1) // 2, T - 1})
    h, w = rows[0][1].shape[1:3]
    th = max(1, round(h * thumb_width / w))
    pad, header = 4, 28
    font = ImageFont.load_default(size=16)
    sheet = Image.new(
        "RGB",
        (label_width + len(idx) * (thumb_width + pad) + pad, header + len(rows) * (th + pad) + pad),
        (24, 24, 24),
    )
    draw = ImageDraw.Draw(sheet)
    for c, t in enumerate(idx):
        draw.text(
            (label_width + c * (thumb_width + pad) + pad, 6), f"frame {t}", fill=(230, 230, 230), font=font
        )
    for r, (label, video) in enumerate(rows):
        y = header + r * (th + pad)
        draw.text((8, y + th // 2 - 9), label, fill=(230, 230, 230), font=font)
        for c, t in enumerate(idx):
            thumb = Image.fromarray(_to_uint8(video[min(t, video.shape[0] - 1)])).resize(
                (thumb_width, th), Image.BILINEAR
            )
            sheet.paste(thumb, (label_width + c * (thumb_width + pad) + pad, y))
    return np.asarray(sheet)


def save_contact_sheet(path: str | os.PathLike, rows, frame_indices=None, thumb_width: int = 256) -> None:
    """Write :func:`contact_sheet` as a PNG, atomically."""
    img = contact_sheet(rows, frame_indices, thumb_width)
    with atomic_path(path) as tmp:
        Image.fromarray(img).save(tmp, format="PNG")

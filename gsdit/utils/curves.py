"""Training curves: the loss CSV of a run drawn as a PNG (raw values thin, a running mean bold)."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gsdit.errors import InputError
from gsdit.io.atomic import save_figure

__all__ = ["plot_curves"]


def plot_curves(
    csv_path: str | Path,
    png_path: str | Path,
    series: Sequence[tuple[str, str, bool]],  # (CSV column, panel title, log scale)
    title: str,
    xlabel: str = "step",
) -> Path:
    """One panel per ``series`` column against the ``step`` column; the running mean spans ~5 % of the run."""
    from matplotlib.figure import Figure

    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise InputError(f"{csv_path}: no rows to plot")
    step = np.array([int(r["step"]) for r in rows])
    n = len(series)
    fig = Figure(figsize=(6, 3.5) if n == 1 else (4 * n, 3.4), dpi=120 if n == 1 else 110)
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, (key, label, log) in zip(axes, series, strict=True):
        y = np.array([float(r[key]) for r in rows])
        k = max(1, len(y) // 20)
        ax.plot(step, y, lw=0.6, alpha=0.45, label=key)
        ax.plot(step[k - 1 :], np.convolve(y, np.ones(k) / k, mode="valid"), lw=1.8, label=f"mean of {k}")
        if log:
            ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_title(label)
        ax.grid(True, which="both", alpha=0.3)
        if n == 1:
            ax.legend()
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, png_path)

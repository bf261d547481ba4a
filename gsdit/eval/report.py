"""Benchmark reports as typed values: :class:`TrackingReport` and :class:`NovelViewReport`.

Each report knows its JSON form (:meth:`~TrackingReport.to_json` / :meth:`~TrackingReport.from_json`,
non-finite numbers as ``null``), its rich table and its plot, and writes both files with
:meth:`~TrackingReport.write` (the plot defaults to the JSON's name with ``.png``). :func:`check_outputs`
refuses an output location that cannot be written before any evaluation runs; :func:`read_report`
reads a written report back as the right type.

The JSON layout is the one of the committed ``benchmarks/results/*.json`` files: ``format``
(``gsdit-eval-tracking`` / ``gsdit-eval-novel-view``), ``version`` 1, the report's fields in order,
and ``plot`` (the plot's file name, relative when it sits beside the JSON) once written.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from gsdit.errors import InputError
from gsdit.eval.tapvid import THRESHOLDS
from gsdit.io.atomic import atomic_path, save_figure
from gsdit.utils.jsonable import jsonable

__all__ = [
    "GROUPS",
    "TRACKING_FORMAT",
    "NOVEL_VIEW_FORMAT",
    "PLOT_SUFFIXES",
    "VideoScores",
    "TrackingReport",
    "NovelViewReport",
    "check_outputs",
    "check_writable",
    "read_report",
    "plot_tracking",
]

GROUPS = ("tapvid", "tapvid3d", "tapvid3d_unscaled")
"""Metric groups of a tracking report: 2D TAP-Vid, 3D TAPVid-3D (``--scaling``, default median) and 3D
without any rescaling (only when the tracker was given depth)."""
TRACKING_FORMAT = "gsdit-eval-tracking"
NOVEL_VIEW_FORMAT = "gsdit-eval-novel-view"
VERSION = 1
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".eps", ".ps")
"""Plot formats (from the file's suffix) that matplotlib's Agg backend writes."""


# --- output locations ---------------------------------------------------------------------------------------


def check_writable(path: Path, flag: str) -> None:
    """``path`` can be created or replaced: not a folder, below a writable folder (or one to be made)."""
    if path.is_dir():
        raise InputError(f"{flag} {path} is a folder, not a file")
    parent = path.parent
    while not parent.exists():
        if parent.is_symlink():  # a dangling link cannot be made into a folder
            raise InputError(f"{flag} {path}: {parent} is a broken link")
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{flag} {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {path}: folder {parent} is not writable")


def check_outputs(
    json_path: str | Path | None, plot_path: str | Path | None
) -> tuple[Path | None, Path | None]:
    """The (JSON, plot) paths a report will be written to, refused now when they cannot be written.

    The plot defaults to the JSON's name with ``.png``; its suffix must be a format matplotlib writes and
    it must not be the JSON itself. Nothing is created.
    """
    js = Path(json_path) if json_path is not None else None
    png = Path(plot_path) if plot_path is not None else (js.with_suffix(".png") if js is not None else None)
    if js is not None:
        check_writable(js, "--json")
    if png is not None:
        flag = "--plot" if plot_path is not None else "--json"
        if png.suffix.lower() not in PLOT_SUFFIXES:
            raise InputError(
                f"{flag} {png}: the plot's suffix must be one of {', '.join(PLOT_SUFFIXES)}"
                + (" (the plot is written beside the JSON with .png)" if plot_path is None else "")
            )
        if js is not None and png.resolve() == js.resolve():
            raise InputError(f"--plot {png} is the same file as --json")
        check_writable(png, flag)
    return js, png


def _write_json(doc: dict[str, Any], json_path: Path) -> None:
    with atomic_path(json_path) as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n")


def _plot_name(png: Path, json_path: Path) -> str:
    return png.name if png.parent == json_path.parent else str(png)


def _fmt(v: Any, pct: bool = True) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, str):
        return v
    return f"{100 * v:.1f}" if pct else f"{v:.2f}"


def _check_format(doc: Any, fmt: str, what: str) -> None:
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise InputError(f"{what}: not a {fmt} report (format {got!r})")
    if doc.get("version") != VERSION:
        got = doc.get("version")
        raise InputError(f"{what}: {fmt} version {got!r} is not supported (expected {VERSION})")


# --- tracking -----------------------------------------------------------------------------------------------


_VIDEO_KEYS = ("name", "num_queries", "frames", "size", "track_seconds")


@dataclass
class VideoScores:
    """One video's tracking scores: one dict of official metrics per group of :data:`GROUPS`."""

    name: str
    num_queries: int
    frames: int
    size: list[int]  # [H, W]
    track_seconds: float
    metrics: dict[str, dict[str, float]]  # group -> metric -> value
    meta: dict[str, Any] = field(default_factory=dict)  # the video's own keys (seed, clip start, ...)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "num_queries": self.num_queries,
            "frames": self.frames,
            "size": list(self.size),
            "track_seconds": self.track_seconds,
            **self.metrics,
        }
        out.update(self.meta)
        return jsonable(out)

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> VideoScores:
        return cls(
            name=doc["name"],
            num_queries=doc["num_queries"],
            frames=doc["frames"],
            size=list(doc["size"]),
            track_seconds=doc["track_seconds"],
            metrics={g: dict(doc[g]) for g in GROUPS if g in doc},
            meta={k: v for k, v in doc.items() if k not in _VIDEO_KEYS and k not in GROUPS},
        )


class _Written:
    """What the typed reports share: written as their JSON (naming their plot) and their plot."""

    def write(self, json_path: str | Path, plot_path: str | Path | None = None) -> Path:
        """Write the JSON and the plot (default: the JSON's name, .png); returns the plot's path."""
        js, png = check_outputs(json_path, plot_path)
        _write_json(replace(self, plot_file=_plot_name(png, js)).to_json(), js)
        self.save_plot(png)
        return png


@dataclass
class TrackingReport(_Written):
    """A tracking benchmark: ``method`` on ``data``, the mean metrics per group and every video's scores."""

    method: str
    data: str
    protocol: dict[str, Any]
    metrics: dict[str, dict[str, float]]  # group -> metric -> mean over videos
    videos: list[VideoScores]
    seconds: float
    track_seconds: float
    plot_file: str | None = None  # the plot written with the JSON (its "plot" key)

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "format": TRACKING_FORMAT,
            "version": VERSION,
            "method": self.method,
            "data": self.data,
            "protocol": self.protocol,
            "metrics": self.metrics,
            "videos": [v.to_json() for v in self.videos],
            "seconds": self.seconds,
            "track_seconds": self.track_seconds,
        }
        if self.plot_file is not None:
            doc["plot"] = self.plot_file
        return jsonable(doc)

    @classmethod
    def from_json(cls, doc: dict[str, Any], what: str = "report") -> TrackingReport:
        _check_format(doc, TRACKING_FORMAT, what)
        return cls(
            method=doc["method"],
            data=doc["data"],
            protocol=doc["protocol"],
            metrics=doc["metrics"],
            videos=[VideoScores.from_json(v) for v in doc["videos"]],
            seconds=doc["seconds"],
            track_seconds=doc["track_seconds"],
            plot_file=doc.get("plot"),
        )

    def save_plot(self, path: str | Path) -> Path:
        plot_tracking([self], path)
        return Path(path)

    def table(self):
        """A rich Table: one row per video and the mean, 2D AJ/<δ/OA and 3D AJ/APD/OA (×100)."""
        from rich.table import Table

        table = Table(
            title=f"tracking · {self.method} on {self.data} (×100; 2D on 256², 3D "
            f"{self.protocol.get('scaling_3d', 'median')} scaling)"
        )
        table.add_column("video", min_width=min(24, max(len(v.name) for v in self.videos)))
        table.add_column("queries", justify="right")
        cols = []
        for g, label in (("tapvid", "2D"), ("tapvid3d", "3D")):
            if g in self.metrics:
                for k, name in (
                    ("average_jaccard", "AJ"),
                    ("average_pts_within_thresh", "<δ avg" if g == "tapvid" else "APD"),
                    ("occlusion_accuracy", "OA"),
                ):
                    table.add_column(f"{label} {name}", justify="right")
                    cols.append((g, k))
        un = self.metrics.get("tapvid3d_unscaled")
        if un is not None:
            aj, apd = _fmt(un["average_jaccard"]), _fmt(un["average_pts_within_thresh"])
            table.caption = f"3D without rescaling: AJ {aj}, APD {apd}"
        for v in self.videos:
            table.add_row(v.name, str(v.num_queries), *[_fmt(v.metrics.get(g, {}).get(k)) for g, k in cols])
        table.add_section()
        n = sum(v.num_queries for v in self.videos)
        table.add_row("[bold]mean", str(n), *[f"[bold]{_fmt(self.metrics[g][k])}" for g, k in cols])
        return table


def plot_tracking(reports: list[TrackingReport], path: str | Path) -> None:
    """Metric against threshold (δ px) for one or more tracking reports: 2D and 3D, <δ and Jaccard."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [g for g in ("tapvid", "tapvid3d") if any(g in r.metrics for r in reports)]
    fig, axes = plt.subplots(1, len(groups), figsize=(5.2 * len(groups), 4.0), squeeze=False)
    for ax, g in zip(axes[0], groups, strict=True):
        for n, r in enumerate(reports):
            if g not in r.metrics:
                continue
            m = r.metrics[g]
            for key, style in (("pts_within", "-o"), ("jaccard", "--s")):
                y = [m.get(f"{key}_{d}") for d in THRESHOLDS]
                y = [np.nan if v is None else 100 * v for v in y]
                label = f"{r.method} · {'<δ' if key == 'pts_within' else 'Jaccard'}"
                ax.plot(THRESHOLDS, y, style, color=f"C{n}", label=label)
        ax.set_xscale("log", base=2)
        ax.set_xticks(THRESHOLDS, [str(d) for d in THRESHOLDS])
        ax.set_ylim(0, 100)
        ax.set_xlabel("threshold δ (px at 256)")
        ax.set_ylabel("%")
        ax.grid(alpha=0.3)
        title = "2D TAP-Vid" if g == "tapvid" else "3D TAPVid-3D"
        ax.set_title(f"{title} · {reports[0].data}")
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


# --- novel view ---------------------------------------------------------------------------------------------


@dataclass
class NovelViewReport(_Written):
    """A novel-view benchmark on ``data``: the summary, per-frame curves and (synth) every run's scores."""

    data: str
    protocol: dict[str, Any]
    lpips: str  # "available" or "unavailable: <why>"
    summary: dict[str, Any]
    curves: dict[str, list[float]]  # score -> [T] (mean over runs on synth; "frame" on rgbd)
    seconds: float
    runs: list[dict[str, Any]] | None = None  # synth: one per (scene, direction)
    plot_file: str | None = None

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "format": NOVEL_VIEW_FORMAT,
            "version": VERSION,
            "data": self.data,
            "protocol": self.protocol,
            "lpips": self.lpips,
            "summary": self.summary,
            "curves": self.curves,
        }
        if self.runs is not None:
            doc["runs"] = self.runs
        doc["seconds"] = self.seconds
        if self.plot_file is not None:
            doc["plot"] = self.plot_file
        return jsonable(doc)

    @classmethod
    def from_json(cls, doc: dict[str, Any], what: str = "report") -> NovelViewReport:
        _check_format(doc, NOVEL_VIEW_FORMAT, what)
        return cls(
            data=doc["data"],
            protocol=doc["protocol"],
            lpips=doc["lpips"],
            summary=doc["summary"],
            curves=doc["curves"],
            seconds=doc["seconds"],
            runs=doc.get("runs"),
            plot_file=doc.get("plot"),
        )

    def table(self):
        """A rich Table of the report: per direction (synth) or the summary (rgbd)."""
        from rich.table import Table

        s = self.summary
        if self.data == "synth":
            table = Table(
                title=f"novel view · arcball 30° on synth ({self.protocol['field']} field); "
                f"LPIPS {'available' if self.lpips == 'available' else 'unavailable'}"
            )
            for c in ("direction", "last PSNR", "last SSIM", "mean PSNR", "PSNR covered", "coverage"):
                table.add_column(c, justify="right" if c != "direction" else "left")
            for d, r in s["per_direction"].items():
                keys = ("last_psnr", "last_ssim", "mean_psnr", "mean_psnr_covered", "mean_coverage")
                table.add_row(d, *[_fmt(r[k], False) for k in keys])
            table.add_section()
            m, last = s["mean_over_frames"], s["last_frame"]
            table.add_row(
                "[bold]all",
                *[
                    _fmt(v, False)
                    for v in (last["psnr"], last["ssim"], m["psnr"], m["psnr_covered"], m["coverage"])
                ],
            )
            return table
        table = Table(title="novel view · frame 0 rendered into the recorded cameras (rgbd)")
        for c in ("", "PSNR", "PSNR covered", "PSNR uncovered", "SSIM", "SSIM covered", "coverage", "LPIPS"):
            table.add_column(c, justify="right" if c else "left")
        m, last, c = s["mean_over_frames"], s["last_frame"], self.curves
        table.add_row(
            "mean over frames > 0",
            *[_fmt(m[k], False) for k in ("psnr", "psnr_covered", "psnr_uncovered", "ssim", "ssim_covered")],
            _fmt(m["coverage"], False),
            "",
        )
        table.add_row(
            "last frame",
            _fmt(last["psnr"], False),
            _fmt(c["psnr_covered"][-1], False),
            _fmt(c["psnr_uncovered"][-1], False),
            _fmt(last["ssim"], False),
            _fmt(c["ssim_covered"][-1], False),
            _fmt(c["coverage"][-1], False),
            _fmt(last["lpips"], False),
        )
        return table

    def save_plot(self, path: str | Path) -> Path:
        """PSNR (all / covered / uncovered) and coverage against frame."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        c = self.curves
        x = c["frame"] if "frame" in c else list(range(len(c["psnr"])))
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.4, 4.0))
        lines = (("psnr", "whole frame"), ("psnr_covered", "covered"), ("psnr_uncovered", "uncovered"))
        for key, label in lines:
            a1.plot(x, [np.nan if v is None else v for v in c[key]], "-o", ms=3, label=label)
        a1.set_xlabel("frame")
        a1.set_ylabel("PSNR (dB)")
        a1.grid(alpha=0.3)
        a1.legend(fontsize=8)
        a2.plot(x, c["coverage"], "-o", ms=3, label="coverage (alpha ≥ 0.5)")
        a2.plot(x, c["ssim"], "-s", ms=3, label="SSIM")
        a2.set_ylim(0, 1.02)
        a2.set_xlabel("frame")
        a2.grid(alpha=0.3)
        a2.legend(fontsize=8)
        if self.data == "synth":
            title = f"arcball 30° · 8 directions · {len(self.protocol['seeds'])} scenes (mean)"
        else:
            title = "frame 0 rendered into the recorded cameras"
        fig.suptitle(f"novel view · {self.data} · {title}")
        fig.tight_layout()
        save_figure(fig, path, dpi=110)
        return Path(path)


def read_report(path: str | Path) -> TrackingReport | NovelViewReport:
    """A report written by :meth:`TrackingReport.write` or :meth:`NovelViewReport.write`."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"report not found: {p}")
    try:
        doc = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"cannot read report {p} ({type(exc).__name__}: {exc})") from exc
    kinds = {TRACKING_FORMAT: TrackingReport, NOVEL_VIEW_FORMAT: NovelViewReport}
    fmt = doc.get("format") if isinstance(doc, dict) else None
    if fmt not in kinds:
        raise InputError(f"{p}: not a gsdit evaluation report (format {fmt!r})")
    return kinds[fmt].from_json(doc, str(p))

"""The repair evaluation's report: :class:`RepairReport` (JSON, markdown, rich table, contact sheet).

Built by :func:`gsdit.eval.repair.eval_repair` from its runs (one per scene and direction, each holding
every method's scores) with :meth:`RepairReport.build`, which averages them:

- ``summary[method]``: ``mean_over_frames`` (per-frame scores averaged over the frames that have the
  region, then over runs), ``pooled`` (each run's PSNR from the MSE over all its pixels of the region,
  averaged over runs) and ``last_frame`` (the paper's protocol: the last frame against the original last
  frame; LPIPS when available);
- ``per_direction[dir]``: hole fraction and each method's mean PSNR / SSIM;
- ``curves[method][score]``: [T] means over runs per frame; ``coverage``: [T];
- ``acceptance``: GS-DiT's gains over the raw guidance against the issue's thresholds (:data:`ACCEPTANCE`)
  and its hole SSIM against Telea's (None without a DiT).

Means skip NaN (a region absent from a frame) and keep inf (an exact match); JSON writes both as ``null``
(:func:`gsdit.utils.jsonable.jsonable`), the tables as ``∞`` / ``–``. :meth:`RepairReport.write` writes
``NAME.json``, ``NAME.md`` beside it and the contact sheet (default ``NAME.png``).
"""

from __future__ import annotations

import json
import math
import re
import shlex
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from gsdit.camera import ARCBALL_DIRECTIONS
from gsdit.errors import InputError
from gsdit.eval.report import check_outputs, check_writable
from gsdit.io.atomic import atomic_path
from gsdit.utils.jsonable import jsonable, portable_paths

__all__ = [
    "REPAIR_FORMAT",
    "METHODS",
    "ACCEPTANCE",
    "SCORES",
    "nan_mean",
    "check_repair_outputs",
    "RepairReport",
]

REPAIR_FORMAT = "gsdit-eval-repair"
VERSION = 1
METHODS = ("guidance", "telea", "generated", "kept")
SCORES = ("psnr_all", "psnr_covered", "psnr_hole", "ssim_all", "ssim_covered", "ssim_hole")
ACCEPTANCE = {"psnr_all_gain_db": 3.0, "psnr_hole_gain_db": 6.0, "psnr_covered_loss_db": 1.0}
"""Issue 14's bar for GS-DiT against its guidance (mean over frames): ≥ 3 dB over all pixels, ≥ 6 dB over
hole pixels, at most 1 dB lower over covered pixels; and, as a goal, a higher hole SSIM than Telea's."""

JSON_DIGITS = 6
"""Significant digits of the numbers in a written report (PSNR to ~1e-4 dB, SSIM to ~1e-6)."""

_LABELS = {"guidance": "guidance", "telea": "Telea", "generated": "GS-DiT", "kept": "GS-DiT, covered kept"}


def nan_mean(values) -> float:
    """Mean without NaNs (and Nones); an inf (exact match) stays inf; NaN when nothing is left."""
    v = np.asarray([np.nan if x is None else x for x in values], dtype=np.float64)
    v = v[~np.isnan(v)]
    return float(v.mean()) if v.size else float("nan")


def check_repair_outputs(
    json_path: str | Path | None, sheet_path: str | Path | None
) -> tuple[Path | None, Path | None, Path | None]:
    """(JSON, markdown, contact sheet) the report will be written to, refused now when they cannot be.

    The markdown is the JSON's name with ``.md``, the sheet defaults to its name with ``.png``. Nothing is
    made."""
    js, png = check_outputs(json_path, sheet_path)
    md = js.with_suffix(".md") if js is not None else None
    if md is not None:
        if md.resolve() == js.resolve() or (png is not None and md.resolve() == png.resolve()):
            raise InputError(f"--json {js}: the markdown report {md} would overwrite the JSON or the sheet")
        check_writable(md, "--json")
    return js, md, png


def _fmt(v: Any, digits: int) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, float) and math.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.{digits}f}"


def _delta(a: Any, b: Any) -> float:
    """a − b, NaN when either is missing."""
    return float("nan") if a is None or b is None else float(a) - float(b)


@dataclass
class RepairReport:
    """Guidance / Telea / GS-DiT against ground-truth novel views (module docstring for the keys)."""

    protocol: dict[str, Any]
    methods: list[str]
    lpips: str  # "available" or "unavailable: <why>"
    summary: dict[
        str, dict[str, dict[str, float]]
    ]  # method -> mean_over_frames | pooled | last_frame -> score
    per_direction: dict[str, dict[str, Any]]
    acceptance: dict[str, Any] | None
    curves: dict[str, dict[str, list[float]]]  # method -> score -> [T]
    coverage: list[float]  # [T] mean coverage of the guidance
    runs: list[dict[str, Any]]
    timings: dict[str, float]  # seconds per stage
    seconds: float
    sheet: np.ndarray | None = field(default=None, repr=False)  # [H, W, 3] uint8, not in the JSON
    sheet_file: str | None = None
    acceptance_kept: dict[str, Any] | None = None  # the same checks for GS-DiT with --keep-covered

    # ------------------------------------------------------------------ building
    @classmethod
    def build(cls, protocol, methods, runs, lpips, timings, seconds, sheet=None) -> RepairReport:
        """Average the runs into the summary, per-direction means, curves and acceptance."""
        methods = list(methods)

        def mean_of(part: str, m: str, key: str, rs=runs) -> float:
            return nan_mean([r["methods"][m][part][key] for r in rs])

        summary = {}
        for m in methods:
            last_keys = [*SCORES, "lpips"]
            summary[m] = {
                "mean_over_frames": {k: mean_of("mean_over_frames", m, k) for k in SCORES},
                "pooled": {k: mean_of("pooled", m, k) for k in ("psnr_all", "psnr_covered", "psnr_hole")},
                "last_frame": {k: mean_of("last_frame", m, k) for k in last_keys},
            }
        per_direction = {}
        for d in (d for d in ARCBALL_DIRECTIONS if any(r["direction"] == d for r in runs)):
            mine = [r for r in runs if r["direction"] == d]
            per_direction[d] = {"hole_fraction": nan_mean([r["hole_fraction"] for r in mine])}
            for m in methods:
                per_direction[d][m] = {k: mean_of("mean_over_frames", m, k, mine) for k in SCORES}
        T = len(runs[0]["coverage"])
        curves = {
            m: {
                k: [nan_mean([r["methods"][m]["per_frame"][k][t] for r in runs]) for t in range(T)]
                for k in SCORES
            }
            for m in methods
        }
        coverage = [nan_mean([r["coverage"][t] for r in runs]) for t in range(T)]
        return cls(
            protocol=protocol,
            methods=methods,
            lpips=lpips,
            summary=summary,
            per_direction=per_direction,
            acceptance=_acceptance(summary) if "generated" in methods else None,
            curves=curves,
            coverage=coverage,
            runs=runs,
            timings=dict(timings),
            seconds=float(seconds),
            sheet=sheet,
            acceptance_kept=_acceptance(summary, "kept") if "kept" in methods else None,
        )

    # ------------------------------------------------------------------ JSON
    def command(self, json_path: str | Path | None = None) -> str:
        """The ``gsdit eval novel-view`` command line that reproduces this report."""
        p = self.protocol
        args = ["gsdit", "eval", "novel-view", "--data", "synth", "--dit", p["dit"] or "none"]
        args += ["--videos", str(len(p["seeds"]))]
        args += ["--size", f"{p['size'][0]}x{p['size'][1]}", "--frames", str(p["frames"])]  # native or not
        if list(p["directions"]) != list(ARCBALL_DIRECTIONS):
            args += ["--directions", ",".join(p["directions"])]
        if p["degrees"] != 30.0:
            args += ["--degrees", f"{p['degrees']:g}"]
        if p["field_kind"] != "depth":
            args += ["--field", p["field_kind"]]
        if p["tracks"] is not None and p["tracks"] != "gt":
            args += ["--tracks", p["tracks"]]
        if p["references"] is not None:
            args += ["--references", p["references"]]
        if p["backend"] != "auto":
            args += ["--backend", p["backend"]]
        if p["telea"]["radius_px"] != 3:
            args += ["--telea-radius", str(p["telea"]["radius_px"])]
        s = p["sampling"]
        if s is not None:
            args += ["--steps", str(s["steps"]), "--guidance-scale", f"{s['guidance_scale']:g}"]
            args += ["--seed", str(s["seed"])]
            if s["prompt"] != "scene caption":
                args += ["--prompt", s["prompt"]]
            if s["offload"] != "none":
                args += ["--offload", s["offload"]]
        if json_path is not None:
            args += ["--json", str(json_path)]
        return shlex.join(args)

    def to_json(self) -> dict[str, Any]:
        doc = {
            "format": REPAIR_FORMAT,
            "version": VERSION,
            "command": self.command(),
            "protocol": self.protocol,
            "methods": self.methods,
            "lpips": self.lpips,
            "summary": self.summary,
            "per_direction": self.per_direction,
            "acceptance": self.acceptance,
            "acceptance_kept": self.acceptance_kept,
            "curves": self.curves,
            "coverage": self.coverage,
            "runs": self.runs,
            "timings": self.timings,
            "seconds": self.seconds,
        }
        if self.sheet_file is not None:
            doc["sheet"] = self.sheet_file
        return jsonable(doc)

    @classmethod
    def from_json(cls, doc: dict[str, Any], what: str = "report") -> RepairReport:
        if not isinstance(doc, dict) or doc.get("format") != REPAIR_FORMAT or doc.get("version") != VERSION:
            got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
            raise InputError(f"{what}: not a {REPAIR_FORMAT} v{VERSION} report (format {got!r})")
        keys = ("protocol", "methods", "lpips", "summary", "per_direction", "acceptance", "curves")
        return cls(
            **{k: doc[k] for k in keys},
            coverage=doc["coverage"],
            runs=doc["runs"],
            timings=doc["timings"],
            seconds=doc["seconds"],
            sheet_file=doc.get("sheet"),
            acceptance_kept=doc.get("acceptance_kept"),
        )

    @classmethod
    def read(cls, path: str | Path) -> RepairReport:
        p = Path(path)
        try:
            return cls.from_json(json.loads(p.read_text()), str(p))
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise InputError(f"cannot read report {p} ({type(e).__name__}: {e})") from None

    def write(self, json_path: str | Path, sheet_path: str | Path | None = None) -> list[Path]:
        """Write the JSON, the markdown beside it and (when built) the contact sheet; returns their paths."""
        js, md, png = check_repair_outputs(json_path, sheet_path)
        written = []
        if self.sheet is not None:
            with atomic_path(png) as tmp:
                Image.fromarray(self.sheet).save(tmp, format="PNG", optimize=True)
            name = png.name if png.parent == js.parent else str(png)
            written.append(png)
        else:
            name = None
        doc = replace(self, sheet_file=name).to_json()
        doc["command"] = self.command(json_path)
        with atomic_path(js) as tmp:
            tmp.write_text(_dumps(_portable(doc)) + "\n")
        with atomic_path(md) as tmp:
            tmp.write_text(_portable(self.markdown(json_path, name)))
        return [js, md, *written]

    def save_sheet(self, path: str | Path) -> Path:
        """Write only the contact sheet (PNG)."""
        if self.sheet is None:
            raise InputError("this report has no contact sheet (no run was kept for it)")
        with atomic_path(path) as tmp:
            Image.fromarray(self.sheet).save(tmp, format="PNG", optimize=True)
        return Path(path)

    # ------------------------------------------------------------------ tables
    def _label(self, m: str) -> str:
        return f"Telea (r = {self.protocol['telea']['radius_px']} px)" if m == "telea" else _LABELS[m]

    def _rows(self) -> list[tuple[str, list[str]]]:
        """(label, cells) of the main table: mean over frames, pooled hole PSNR, last frame."""
        rows = []
        for m in self.methods:
            s = self.summary[m]
            mean, last = s["mean_over_frames"], s["last_frame"]
            cells = [_fmt(mean[k], 2 if k.startswith("psnr") else 3) for k in SCORES]
            cells += [_fmt(s["pooled"]["psnr_hole"], 2), _fmt(last["psnr_all"], 2), _fmt(last["ssim_all"], 3)]
            rows.append((self._label(m), cells))
        return rows

    _HEADER = (
        "PSNR all", "PSNR covered", "PSNR hole", "SSIM all", "SSIM covered", "SSIM hole",
        "PSNR hole (pooled)", "last PSNR", "last SSIM",
    )  # fmt: skip

    def _title(self) -> str:
        p = self.protocol
        n, (H, W), T = len(p["seeds"]), p["size"], p["frames"]
        holes = 100 * (1 - nan_mean(self.coverage))
        return (
            f"repair · {n} held-out synth scenes × {len(p['directions'])} arcball {p['degrees']:g}° "
            "directions, "
            f"{H}×{W}×{T}, {p['field']} field, holes {holes:.1f} % of pixels"
        )

    def _acceptance_lines(self) -> list[str]:
        if self.acceptance is None:
            return ["no GS-DiT in this run (--dit none): guidance and Telea only"]
        lines = _check_lines(self.acceptance, "GS-DiT")
        if self.acceptance_kept is not None:
            lines += _check_lines(self.acceptance_kept, "GS-DiT, covered kept (--keep-covered)")
        return lines

    def table(self):
        """A rich Table: one row per method (mean over frames and runs; pooled hole PSNR; last frame)."""
        from rich.table import Table

        table = Table(title=self._title(), caption="\n".join(self._acceptance_lines()))
        table.add_column("method", no_wrap=True)
        for h in self._HEADER:
            table.add_column(h, justify="right")
        for label, cells in self._rows():
            table.add_row(label, *cells)
        return table

    def markdown(self, json_path: str | Path | None = None, sheet_name: str | None = None) -> str:
        """The report as markdown: command, protocol, the main table, deltas, last frame, per direction."""
        p = self.protocol
        lines = [f"# {self._title()}", "", "```", self.command(json_path), "```", ""]
        seeds = p["seeds"]
        lines += [
            f"- scenes: held-out seeds {seeds[0]}..{seeds[-1]} ({len(seeds)}), `sequence_scene` at "
            f"{p['size'][0]}×{p['size'][1]}, {p['frames']} frames"
            + (" (the DiT's native size)" if p["native_size"] else ""),
            f"- trajectory: {p['trajectory']}, directions {', '.join(p['directions'])}; field: {p['field']}",
            f"- holes: {p['holes']}; Telea: {p['telea']['method']}, radius {p['telea']['radius_px']} px, "
            "per frame over the holes",
            f"- ground truth: {p['per_frame_reference']}; last frame: {p['last_frame_reference']}",
            f"- SSIM over a region: {p['ssim_mask']}; LPIPS {self.lpips}",
        ]
        if p["sampling"] is not None:
            s = p["sampling"]
            lines.append(
                f"- GS-DiT: `{p['dit']}`, {s['steps']} steps, CFG {s['guidance_scale']:g}, seed {s['seed']} "
                f"({s['generator_seed']}), prompt: {s['prompt']}, {s['device']} {s['dtype']}"
            )
        lines.append(
            f"- time: {self.seconds:.1f} s ("
            + ", ".join(f"{k} {v:.1f} s" for k, v in self.timings.items())
            + ")"
        )
        lines += ["", "## Mean over frames and runs", ""]
        lines += _md_table(["method", *self._HEADER], [[label, *cells] for label, cells in self._rows()])
        lines += ["", "## Against the raw guidance (dB / SSIM, mean over frames)", ""]
        base = self.summary["guidance"]["mean_over_frames"]
        rows = []
        for m in self.methods[1:]:
            mine = self.summary[m]["mean_over_frames"]
            rows.append(
                [self._label(m)] + [_fmt(_delta(mine[k], base[k]), 2 if k[0] == "p" else 3) for k in SCORES]
            )
        lines += _md_table(["method", *(f"Δ {h}" for h in self._HEADER[:6])], rows)
        lines += ["", *(f"- {x}" for x in self._acceptance_lines())]
        lines += ["", "## Last frame against the original last frame (the paper's protocol)", ""]
        rows = []
        for m in self.methods:
            last = self.summary[m]["last_frame"]
            rows.append(
                [
                    self._label(m),
                    *(_fmt(last[k], 2 if k[0] == "p" else 3) for k in SCORES),
                    _fmt(last["lpips"], 3),
                ]
            )
        lines += _md_table(["method", *self._HEADER[:6], "LPIPS"], rows)
        lines += ["", "## Per direction: PSNR hole / SSIM hole (mean over frames)", ""]
        rows = []
        for d, r in self.per_direction.items():
            cells = [f"{_fmt(r[m]['psnr_hole'], 2)} / {_fmt(r[m]['ssim_hole'], 3)}" for m in self.methods]
            rows.append([d, f"{100 * r['hole_fraction']:.1f}", *cells])
        lines += _md_table(["direction", "holes %", *(self._label(m) for m in self.methods)], rows)
        if sheet_name is not None:
            lines += ["", f"![contact sheet]({sheet_name})", ""]
        return "\n".join(lines) + "\n"


def _rounded(x: Any, digits: int = JSON_DIGITS) -> Any:
    """Every float of a JSON value to ``digits`` significant digits."""
    if isinstance(x, dict):
        return {k: _rounded(v, digits) for k, v in x.items()}
    if isinstance(x, list):
        return [_rounded(v, digits) for v in x]
    return float(f"{x:.{digits}g}") if isinstance(x, float) else x


_FLAT_LIST = re.compile(r"\[\s+([^\[\]{}\"]*?)\s+\]")


def _dumps(doc: dict[str, Any]) -> str:
    """Indented JSON with lists of numbers on one line each (per-frame curves stay readable and small)."""
    text = json.dumps(_rounded(doc), indent=1, ensure_ascii=False)
    return _FLAT_LIST.sub(lambda m: "[" + re.sub(r"\s+", " ", m.group(1)) + "]", text)


def _portable(x: Any) -> Any:
    """Paths below the working folder relative to it, the home folder as ``~`` (reports name no machine's
    folders; the command line stays valid from where it was run)."""
    here = Path.cwd()
    return x if here.parent == here else portable_paths(x, here)


def _md_table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join([" --- "] + [" ---: "] * (len(header) - 1)) + "|"]
    return out + ["| " + " | ".join(r) + " |" for r in rows]


def _check_lines(a: dict[str, Any], label: str) -> list[str]:
    def ok(flag: bool) -> str:
        return "pass" if flag else "FAIL"

    return [
        f"{label}, all pixels: {_fmt(a['psnr_all_gain_db'], 2)} dB over the guidance (need ≥ "
        f"{ACCEPTANCE['psnr_all_gain_db']:g}): {ok(a['pass']['psnr_all'])}",
        f"{label}, hole pixels: {_fmt(a['psnr_hole_gain_db'], 2)} dB over the guidance (need ≥ "
        f"{ACCEPTANCE['psnr_hole_gain_db']:g}): {ok(a['pass']['psnr_hole'])}",
        f"{label}, covered pixels: {_fmt(a['psnr_covered_change_db'], 2)} dB against the guidance (need ≥ "
        f"−{ACCEPTANCE['psnr_covered_loss_db']:g}): {ok(a['pass']['psnr_covered'])}",
        f"{label}, hole SSIM − Telea's = {_fmt(a['ssim_hole_minus_telea'], 3)} (goal > 0): "
        f"{'beats Telea' if a['pass']['ssim_hole_beats_telea'] else 'does not beat Telea'}",
    ]


def _acceptance(summary: dict[str, Any], method: str = "generated") -> dict[str, Any]:
    g, b = summary[method]["mean_over_frames"], summary["guidance"]["mean_over_frames"]
    t = summary["telea"]["mean_over_frames"]
    gain_all, gain_hole = _delta(g["psnr_all"], b["psnr_all"]), _delta(g["psnr_hole"], b["psnr_hole"])
    change_cov, ssim_vs_telea = (
        _delta(g["psnr_covered"], b["psnr_covered"]),
        _delta(g["ssim_hole"], t["ssim_hole"]),
    )
    return {
        "basis": "mean over frames, then over runs",
        "psnr_all_gain_db": gain_all,
        "psnr_hole_gain_db": gain_hole,
        "psnr_covered_change_db": change_cov,
        "ssim_hole_minus_telea": ssim_vs_telea,
        "thresholds": dict(ACCEPTANCE),
        "pass": {
            "psnr_all": bool(gain_all >= ACCEPTANCE["psnr_all_gain_db"]),
            "psnr_hole": bool(gain_hole >= ACCEPTANCE["psnr_hole_gain_db"]),
            "psnr_covered": bool(change_cov >= -ACCEPTANCE["psnr_covered_loss_db"]),
            "ssim_hole_beats_telea": bool(ssim_vs_telea > 0),
        },
    }

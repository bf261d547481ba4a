"""Repair quality against the sampler's steps and CFG weight: one `gsdit eval novel-view` per setting.

    python benchmarks/dit_steps.py --dit weights/gsdit-dit-cpu-small --settings 1:1,2:1,5:1,25:1,1:3 \\
        --out benchmarks/results/dit-steps-cpu-small

Each ``STEPS:CFG`` entry runs the repair evaluation (:mod:`gsdit.eval.repair`) on the same held-out synthetic
scenes and directions (``--videos``, ``--directions``; arcball 30°, tracks field, seed 0), so the rows differ
only in the sampler. Per setting the full report goes to ``OUT/runs/sS_gC.{json,md,png}`` (ignored by git,
~2 MB each: rerun to see them); ``OUT.json``,
``OUT.md`` and ``OUT.png`` (PSNR and SSIM over hole and covered pixels against the steps) gather the
"GS-DiT" and "GS-DiT, covered kept" rows beside the guidance and Telea rows, which do not depend on the
sampler. It answers which sampler a small model should be run with: a diffusion model's one-step x₀
prediction is the posterior mean (the best PSNR a model can give), more steps trade distortion for detail.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
KEYS = ("psnr_all", "psnr_covered", "psnr_hole", "ssim_all", "ssim_covered", "ssim_hole")


def parse_settings(text: str) -> list[tuple[int, float]]:
    out = []
    for item in text.split(","):
        steps, _, cfg = item.strip().partition(":")
        try:
            out.append((int(steps), float(cfg or 1.0)))
        except ValueError:
            raise SystemExit(f"--settings: {item!r} is not STEPS:CFG (e.g. 25:1)") from None
        if out[-1][0] < 1 or out[-1][1] < 0:
            raise SystemExit(f"--settings: {item!r}: steps must be >= 1 and CFG >= 0")
    return out


def rel(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(REPO))
    except ValueError:
        return str(p)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dit", type=Path, required=True)
    ap.add_argument("--settings", default="1:1,2:1,5:1,25:1", help="STEPS:CFG,... (default %(default)s)")
    ap.add_argument("--videos", type=int, default=4)
    ap.add_argument("--directions", default="left,up-right")
    ap.add_argument("--size", default="64x96")
    ap.add_argument("--frames", type=int, default=17)
    ap.add_argument("--out", type=Path, required=True, help="OUT.json / OUT.md / OUT.png and OUT/runs/")
    a = ap.parse_args(argv)
    settings = parse_settings(a.settings)
    if not a.dit.is_dir():
        raise SystemExit(f"--dit {a.dit}: no such checkpoint folder")
    runs = a.out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    rows, fixed = [], {}
    for steps, cfg in settings:
        name = f"s{steps}_g{cfg:g}"
        cmd = [
            "gsdit", "eval", "novel-view", "--data", "synth", "--dit", rel(a.dit), "--videos", str(a.videos),
            "--size", a.size, "--frames", str(a.frames), "--directions", a.directions, "--field", "tracks",
            "--steps", str(steps), "--guidance-scale", f"{cfg:g}", "--seed", "0",
            "--json", rel(runs / f"{name}.json"),
        ]  # fmt: skip
        print("+", shlex.join(cmd), flush=True)
        exe = Path(sys.executable).with_name("gsdit")
        subprocess.run([str(exe), *cmd[1:]], check=True, cwd=REPO)
        rep = json.loads((runs / f"{name}.json").read_text())
        s = rep["summary"]
        for m in ("guidance", "telea"):
            fixed.setdefault(m, {k: s[m]["mean_over_frames"][k] for k in KEYS})
        row = {"steps": steps, "guidance_scale": cfg, "command": shlex.join(cmd), "seconds": rep["seconds"]}
        for m in ("generated", "kept"):
            row[m] = {k: s[m]["mean_over_frames"][k] for k in KEYS}
        rows.append(row)
    doc = {
        "dit": rel(a.dit),
        "protocol": f"{a.videos} held-out scenes x directions {a.directions}, {a.size}x{a.frames}, "
        "tracks field",
        "command": shlex.join(["python", "benchmarks/dit_steps.py", *(argv or sys.argv[1:])]),
        "sampler_independent": fixed,
        "rows": rows,
    }
    a.out.with_suffix(".json").write_text(json.dumps(doc, indent=1) + "\n")
    write_md(a.out.with_suffix(".md"), doc)
    plot(a.out.with_suffix(".png"), doc)
    print(a.out.with_suffix(".md").read_text())


def write_md(path: Path, doc: dict) -> None:
    head = (
        "| method | steps | CFG | PSNR all | PSNR covered | PSNR hole | SSIM all | SSIM covered | SSIM hole |"
    )
    lines = [
        f"# Repair against the sampler: `{doc['dit']}`",
        "",
        f"Command: `{doc['command']}`  ",
        f"Protocol: {doc['protocol']}; mean over frames; every row is one `gsdit eval novel-view` "
        "(its command is in the JSON).",
        "",
        head,
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for m, label in (("guidance", "guidance"), ("telea", "Telea")):
        v = doc["sampler_independent"][m]
        lines.append(f"| {label} | | | " + " | ".join(_fmt(k, v[k]) for k in KEYS) + " |")
    for m, label in (("generated", "GS-DiT"), ("kept", "GS-DiT, covered kept")):
        for r in doc["rows"]:
            vals = " | ".join(_fmt(k, r[m][k]) for k in KEYS)
            lines.append(f"| {label} | {r['steps']} | {r['guidance_scale']:g} | {vals} |")
    path.write_text("\n".join(lines) + "\n")


def _fmt(key: str, v: float) -> str:
    return f"{v:.3f}" if key.startswith("ssim") else f"{v:.2f}"


def plot(path: Path, doc: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    cfg1 = [r for r in doc["rows"] if r["guidance_scale"] == 1.0]
    for ax, key, label in ((axes[0], "psnr", "PSNR (dB)"), (axes[1], "ssim", "SSIM")):
        for region, style in (("hole", "-o"), ("covered", "--s")):
            k = f"{key}_{region}"
            ax.plot(
                [r["steps"] for r in cfg1], [r["generated"][k] for r in cfg1], style, label=f"GS-DiT {region}"
            )
            ax.axhline(doc["sampler_independent"]["telea"][k], color="grey", ls=style[:-1], lw=1,
                       label=f"Telea {region}")  # fmt: skip
        ax.set_xscale("log")
        ax.set_xlabel("denoising steps (CFG 1)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    fig.suptitle(f"repair against the sampler: {doc['dit']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()

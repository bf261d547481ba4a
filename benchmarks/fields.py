"""Guidance quality of the pseudo 4D field: sizing, time, multi-reference coverage, speed and file size.

    .venv/bin/python benchmarks/fields.py                 # everything (~30-40 min on 2 cores)
    .venv/bin/python benchmarks/fields.py --only source,zoom,slowmo

Every section runs the single-reference field (or the former fixed sizing) as its baseline in the same
run. Writes ``benchmarks/results/fields.json`` (sections merged into an existing file, so a partial rerun
updates only its sections), ``fields.md`` (tables, with the command) and ``fields.png``.

Data: the held-out synthetic benchmark scenes (seeds 0..7, 24 frames, 256², exact depth), the three
DAVIS-2016 clips of ``../shared/data`` (the first 49 frames, centre-cropped to 320×512) with a
*mask-layered depth* (DAVIS ships none: background on a ramp from 12 m at the top to 6 m at the bottom,
the object mask at 4 m — the object moves in front of a far background, the case that made the lattice),
and the 7-Scenes RGB-D recording (96 frames, 640×480, sensor depth and poses).

Sections
- ``source``: the identity camera at every source time reproduces the input (PSNR): synthetic last frame
  (the eval novel-view last-frame protocol) and every 4th frame of each DAVIS clip; adaptive vs fixed.
- ``zoom``: ``zoom 1.5`` (a pure focal change) against the source frame magnified ×1.5 about the principal
  point (bilinear), every frame of each DAVIS clip (min and mean PSNR); ``dolly-zoom:0.4`` coverage.
- ``slowmo``: ``time = t/2`` on a depth field (a synthetic clip and DAVIS camel): the smallest frame-to-frame
  difference over the median one (held frames give 0); nearest-frame times (the former behaviour) beside.
- ``rgbd``: the RGB-D recording rendered into its real cameras (``-t input``): coverage and PSNR over
  covered pixels at frames 20/60/95, single reference (raw and completed depth) vs 4 and auto references.
- ``synth``: ``gsdit eval novel-view --data synth`` (arcball protocol, exact ground truth): depth field,
  single-reference track field, ``--references auto``, and all 24 frames as references (what the source
  video observes at all: the upper bound of coverage for any reference choice).
- ``davis``: D3D-PT tracks (the shipped weights), the source camera: coverage at frames 12/24/36/48 and the
  filled share of the object's vacated silhouette after an edit that lifts the object out of the frame,
  single reference vs 5 references (frames 0, 12, 24, 36, 48).
- ``speed``: render time per frame at 320×512 (DAVIS camel field): fixed sizing (the former renderer) vs
  adaptive, and a 4-reference field vs its single reference, in one process.
- ``storage``: field.npz size and save/load time, compact vs the DESIGN.md layout.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from gsdit.camera import Trajectory, make_trajectory  # noqa: E402
from gsdit.depth.complete import complete_depth  # noqa: E402
from gsdit.eval.novel_view import eval_novel_view  # noqa: E402
from gsdit.field import (  # noqa: E402
    RigidEdit,
    apply_rigid_edit,
    from_depth,
    from_reference_frame,
    from_tracks,
    load_field,
    render_field,
    save_field,
)
from gsdit.field.multi import (  # noqa: E402
    ReferenceField,
    fuse_references,
    pose_distance,
    reference_mask,
    seen_by_poses,
    seen_by_tracks,
)
from gsdit.io.atomic import atomic_path  # noqa: E402
from gsdit.io.rgbd import load_rgbd_folder  # noqa: E402
from gsdit.pipeline.trajectories import subject_depth  # noqa: E402
from gsdit.synth.dataset import sequence_scene  # noqa: E402
from gsdit.synth.raycast import render_scene  # noqa: E402
from gsdit.tracking import make_tracker  # noqa: E402

DATA = REPO.parent / "shared" / "data"
RESULTS = REPO / "benchmarks" / "results"
DAVIS = ("camel", "blackswan", "horsejump-high")
SECTIONS = ("source", "zoom", "slowmo", "rgbd", "synth", "davis", "speed", "storage")
H, W, T_DAVIS = 320, 512, 49


def psnr(a, b, mask=None) -> float:
    d = (np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2
    if mask is not None:
        d = d[mask]
    return float(10 * np.log10(255.0**2 / max(d.mean(), 1e-12)))


def davis(seq: str, T: int = T_DAVIS):
    """(rgb [T,H,W,3] uint8, mask-layered depth [T,H,W], K, masks [T,H,W] bool) at 320×512."""
    frames = sorted(glob.glob(str(DATA / "davis2016" / seq / "frames" / "*.jpg")))[:T]
    masks = sorted(glob.glob(str(DATA / "davis2016" / seq / "masks" / "*.png")))[:T]
    h0, w0 = cv2.imread(frames[0]).shape[:2]
    s = H / h0
    w1 = int(round(w0 * s))
    x0 = (w1 - W) // 2

    def prep(img, interp):
        return cv2.resize(img, (w1, H), interpolation=interp)[:, x0 : x0 + W]

    rgb = np.stack([prep(cv2.imread(f)[..., ::-1], cv2.INTER_AREA) for f in frames])
    m = np.stack([prep(cv2.imread(f, 0), cv2.INTER_NEAREST) > 127 for f in masks])
    ramp = (12.0 - 6.0 * (np.arange(H) / H))[:, None] * np.ones((1, W))
    depth = np.where(m, 4.0, ramp[None]).astype(np.float32)
    K = np.array([[0.9 * W, 0, W / 2], [0, 0.9 * W, H / 2], [0, 0, 1.0]])
    return rgb, depth, K, m


def identity(times, K=None, name="source") -> Trajectory:
    n = len(times)
    Ks = None if K is None else np.repeat(np.asarray(K, float)[None], n, 0)
    return Trajectory(
        np.broadcast_to(np.eye(4), (n, 4, 4)).copy(), Ks, np.asarray(times, float), "relative", name
    )


def magnify(img, s, K):
    cx, cy = K[0, 2], K[1, 2]
    M = np.array([[s, 0, cx - s * cx], [0, s, cy - s * cy]])
    return cv2.warpAffine(img, M, (img.shape[1], img.shape[0]), flags=cv2.INTER_LINEAR)


def synth_scenes(n=8):
    for seed in range(n):
        scene, _ = sequence_scene(seed, 24, 256, 256)
        yield seed, scene, render_scene(scene)


# ----------------------------------------------------------------------------------------------- sections


def sec_source():
    out = {"synth_last_frame": {}, "davis": {}}
    for sizing in ("fixed", "adaptive"):
        vals = []
        for _, _, src in synth_scenes():
            fld = from_depth(src.rgb, src.depth, src.K[0])
            r = render_field(fld, identity([23]), sizing=sizing).rgb_uint8()[0]
            vals.append(psnr(r, src.rgb[23]))
        out["synth_last_frame"][sizing] = {"mean_psnr": float(np.mean(vals)), "per_scene": vals}
    for seq in DAVIS:
        rgb, depth, K, _ = davis(seq)
        fld = from_depth(rgb, depth, K)
        ts = list(range(0, len(rgb), 4))
        row = {}
        for sizing in ("fixed", "adaptive"):
            r = render_field(fld, identity(ts), sizing=sizing).rgb_uint8()
            p = [psnr(r[i], rgb[t]) for i, t in enumerate(ts)]
            row[sizing] = {"mean_psnr": float(np.mean(p)), "min_psnr": float(np.min(p))}
        out["davis"][seq] = row
    return out


def sec_zoom():
    out = {}
    for seq in DAVIS:
        rgb, depth, K, _ = davis(seq)
        fld = from_depth(rgb, depth, K)
        ts = list(range(len(rgb)))
        Kz = K.copy()
        Kz[0, 0] *= 1.5
        Kz[1, 1] *= 1.5
        row = {}
        for sizing in ("fixed", "adaptive"):
            v = render_field(fld, identity(ts, Kz, "zoom"), sizing=sizing)
            r = v.rgb_uint8()
            p = [psnr(r[i], magnify(rgb[t], 1.5, K)) for i, t in enumerate(ts)]
            dz = make_trajectory("dolly-zoom:0.4", len(rgb), K, W, H, subject_depth(depth[0]))
            dv = render_field(fld, dz, sizing=sizing)
            row[sizing] = {
                "min_psnr": float(np.min(p)),
                "mean_psnr": float(np.mean(p)),
                "zoom_coverage": float((v.alpha >= 0.5).mean()),
                "dolly_zoom_coverage": float((dv.alpha >= 0.5).mean()),
                "per_frame_psnr": [round(x, 2) for x in p],
            }
        out[seq] = row
    return out


def _slowmo_ratio(fld, n_src, nearest: bool):
    times = np.arange(2 * (n_src - 1) + 1) / 2.0
    if nearest:
        times = np.round(times)  # the former behaviour: round half to even
    r = render_field(fld, identity(times)).rgb.astype(np.float64)
    diffs = np.abs(np.diff(r, axis=0)).mean(axis=(1, 2, 3))
    return {
        "min_over_median": float(diffs.min() / np.median(diffs)),
        "held_frames": int((diffs < 1e-6).sum()),
    }


def sec_slowmo():
    _, _, src = next(iter(synth_scenes(1)))
    rgb, depth, K, _ = davis("camel", 25)
    out = {}
    for name, fld, n in (
        ("synth-0", from_depth(src.rgb, src.depth, src.K[0]), 24),
        ("davis-camel", from_depth(rgb, depth, K), 25),
    ):
        out[name] = {"nearest_frame": _slowmo_ratio(fld, n, True), "blended": _slowmo_ratio(fld, n, False)}
    return out


def _real_cameras(fld, clip_frames, ks=(20, 60, 95)):
    r = render_field(fld, identity(range(fld.num_frames)))
    cov = (r.alpha >= 0.5).mean(axis=(1, 2))
    rgb = r.rgb_uint8()
    res = {}
    for k in ks:
        m = r.alpha[k] >= 0.5
        res[str(k)] = {"coverage": float(cov[k]), "psnr_covered": psnr(rgb[k], clip_frames[k], m)}
    res["mean_coverage"] = float(cov.mean())
    return res, r.alpha >= 0.5, rgb


def sec_rgbd():
    clip = load_rgbd_folder(DATA / "rgbd-7scenes")
    raw = clip.depth
    done, _ = complete_depth(raw)
    f, K, c2w = clip.frames, clip.K, clip.c2w
    out = {}
    single_raw = from_reference_frame(f, raw, K, c2w, reference=0)
    out["single (raw depth)"], m_single, _ = _real_cameras(single_raw, f)
    single = from_reference_frame(f, done, K, c2w, reference=0)
    out["single (completed)"], _, _ = _real_cameras(single, f)

    def build(r):
        g = from_reference_frame(f, done, K, c2w, reference=r)
        return ReferenceField(g, seen_by_poses(g, done))

    runs = (
        ("4 references (0,32,63,95), nearest in time", [0, 32, 63, 95], None),
        ("4 references (0,32,63,95), nearest camera", [0, 32, 63, 95], pose_distance(c2w)),
    )
    for name, refs, dist in runs:
        t0 = time.perf_counter()
        parts = [build(r) for r in refs]
        fused = fuse_references(parts) if dist is None else fuse_references(parts, dist)
        build_s = time.perf_counter() - t0
        res, m_multi, rgb = _real_cameras(fused, f)
        # PSNR of the multi-reference render over the pixels the single reference covers (same pixels)
        for k in ("20", "60", "95"):
            mk = m_single[int(k)] & m_multi[int(k)]
            res[k]["psnr_on_single_covered"] = psnr(rgb[int(k)], f[int(k)], mk)
        res["build_s"] = build_s
        out[name] = res
    from gsdit.field.multi import choose_references

    t0 = time.perf_counter()
    fused, refs, _ = choose_references(build, clip.num_frames, distance=pose_distance(c2w))
    res, _, _ = _real_cameras(fused, f)
    res["references"] = refs
    res["build_s"] = time.perf_counter() - t0
    out["auto, nearest camera"] = res
    return out


def sec_synth(n_videos=8):
    out = {}
    runs = (
        ("depth field", dict(field="depth")),
        ("single reference (gt tracks)", dict(field="tracks", tracks_method="gt")),
        ("references auto (gt tracks)", dict(field="tracks", tracks_method="gt", references="auto")),
        ("all 24 frames (gt tracks)", dict(field="tracks", tracks_method="gt", references="24")),
    )
    for name, kw in runs:
        t0 = time.perf_counter()
        rep = eval_novel_view("synth", num_videos=n_videos, **kw)
        mof = rep.summary["mean_over_frames"]
        out[name] = {
            "last_frame_psnr": rep.summary["last_frame"]["psnr"],
            "mean_coverage": mof["coverage"],
            "mean_psnr": mof["psnr"],
            "mean_psnr_covered": mof["psnr_covered"],
            "references": sorted({tuple(r.get("references") or []) for r in rep.runs}),
            "seconds": time.perf_counter() - t0,
        }
    return out


def sec_davis():
    out = {}
    refs = [0, 12, 24, 36, 48]
    for seq in DAVIS:
        rgb, depth, K, m = davis(seq)
        T = len(rgb)
        tracker = make_tracker("d3dpt", rgb, depth, K)
        parts, t0 = [], time.perf_counter()
        for r in refs:
            tr = tracker.track(r)
            parts.append(
                ReferenceField(from_tracks(tr, rgb, K=K), seen_by_tracks(tr.visible, tr.xy, tr.depth, depth))
            )
        track_s = time.perf_counter() - t0
        fields = {
            "single (frame 0)": parts[0].field,
            "5 references": fuse_references(parts),
            "5 references, visibility rule": fuse_references(parts, rule="visibility"),
        }
        row = {"track_s_per_reference": track_s / len(refs)}
        lift = RigidEdit(rotation_deg=0.0, axis=(0, 1, 0), translation=(0.0, -4.0, 0.0), start=0, end=0)
        for name, fld in fields.items():
            v = render_field(fld, identity(range(T)))
            cov = (v.alpha >= 0.5).mean(axis=(1, 2))
            e = apply_rigid_edit(fld, reference_mask(fld, m), lift)
            ve = render_field(e, identity(range(T)))
            filled = [float((ve.alpha[t][m[t]] >= 0.5).mean()) for t in range(T)]
            r8 = v.rgb_uint8()
            row[name] = {
                "psnr_covered": float(np.mean([psnr(r8[t], rgb[t], v.alpha[t] >= 0.5) for t in range(T)])),
                "coverage": {str(t): float(cov[t]) for t in (12, 24, 36, 48)},
                "vacated_filled": {str(t): filled[t] for t in (0, 12, 24, 36, 48)},
                "vacated_filled_mean": float(np.mean(filled)),
            }
        out[seq] = row
    return out


def _time_render(fld, traj, sizing, reps=2):
    render_field(fld, traj, sizing=sizing)  # warm (numba)
    best = 1e9
    for _ in range(reps):
        t0 = time.perf_counter()
        render_field(fld, traj, sizing=sizing)
        best = min(best, time.perf_counter() - t0)
    return best / len(traj)


def sec_speed():
    rgb, depth, K, _ = davis("camel", 25)
    T = len(rgb)
    dfield = from_depth(rgb, depth, K)
    arc = make_trajectory("arcball:left", T, K, W, H, subject_depth(depth[0]))
    out = {"depth field, arcball:left, 320x512": {}}
    for sizing in ("fixed", "adaptive"):
        out["depth field, arcball:left, 320x512"][sizing] = _time_render(dfield, arc, sizing)
    tracker = make_tracker("d3dpt", rgb, depth, K)
    parts = []
    for r in (0, 8, 16, 24):
        tr = tracker.track(r)
        parts.append(
            ReferenceField(from_tracks(tr, rgb, K=K), seen_by_tracks(tr.visible, tr.xy, tr.depth, depth))
        )
    single, multi = parts[0].field, fuse_references(parts)
    out["track field, arcball:left, 320x512"] = {
        "single reference, fixed": _time_render(single, arc, "fixed"),
        "single reference, adaptive": _time_render(single, arc, "adaptive"),
        "4 references, adaptive": _time_render(multi, arc, "adaptive"),
    }
    s = out["track field, arcball:left, 320x512"]
    out["ratios"] = {
        "adaptive / fixed (depth field)": out["depth field, arcball:left, 320x512"]["adaptive"]
        / out["depth field, arcball:left, 320x512"]["fixed"],
        "single adaptive / single fixed (track field)": s["single reference, adaptive"]
        / s["single reference, fixed"],
        "4 references / single (adaptive)": s["4 references, adaptive"] / s["single reference, adaptive"],
    }
    return out


def sec_storage():
    rgb, depth, K, _ = davis("camel")
    out = {}
    dfield = from_depth(rgb, depth, K)
    tr = make_tracker("d3dpt", rgb, depth, K).track(0)
    tfield = from_tracks(tr, rgb, K=K)
    with tempfile.TemporaryDirectory() as d:
        for name, fld in (("depth field 49x320x512", dfield), ("track field 49x320x512 (D3D-PT)", tfield)):
            row = {}
            for compact in (False, True):
                p = Path(d) / f"f{int(compact)}.npz"
                t0 = time.perf_counter()
                save_field(fld, p, compact=compact)
                t1 = time.perf_counter()
                back = load_field(p)
                t2 = time.perf_counter()
                alive = fld.alive if fld.alive is not None else np.ones(fld.positions.shape[:2], bool)
                err = float(np.abs(back.positions[alive] - fld.positions[alive]).max())
                row["compact" if compact else "DESIGN.md layout"] = {
                    "MB": p.stat().st_size / 1e6,
                    "save_s": t1 - t0,
                    "load_s": t2 - t1,
                    "max_position_error_m": err,
                }
            out[name] = row
    return out


RUN = {
    "source": sec_source,
    "zoom": sec_zoom,
    "slowmo": sec_slowmo,
    "rgbd": sec_rgbd,
    "synth": sec_synth,
    "davis": sec_davis,
    "speed": sec_speed,
    "storage": sec_storage,
}


# ------------------------------------------------------------------------------------------------ report


def _f(x, nd=2):
    return "—" if x is None else f"{x:.{nd}f}"


def _head(L: list[str], title: str, columns: list[str]) -> None:
    """A section title and the header of its table."""
    L += [f"## {title}", "", "| " + " | ".join(columns) + " |", "|" + " --- |" * len(columns)]


def markdown(res) -> str:
    L = ["# Pseudo 4D field: sizing, time, multi-reference coverage, speed, storage", ""]
    L += [f"Command: `{res.get('command', '')}` (sections: {', '.join(res.get('sections_run', []))})", ""]
    L += [
        f"Machine: {res.get('machine', {})}. Data and protocols: the docstring of benchmarks/fields.py.",
        "",
    ]
    if "source" in res:
        s = res["source"]
        L += [
            "## Source camera reproduces the input "
            "(PSNR dB; fixed = the former 0.6 px sizes + 0.3 px² dilation)",
            "",
        ]
        L += ["| data | fixed | adaptive |", "| --- | --- | --- |"]
        sl = s["synth_last_frame"]
        L += [
            f"| synthetic, last frame (8 held-out scenes) | {_f(sl['fixed']['mean_psnr'])} | "
            f"{_f(sl['adaptive']['mean_psnr'])} |"
        ]
        for seq, row in s["davis"].items():
            L += [
                f"| DAVIS {seq}, every 4th frame (mean / min) | {_f(row['fixed']['mean_psnr'])} / "
                f"{_f(row['fixed']['min_psnr'])} | {_f(row['adaptive']['mean_psnr'])} / "
                f"{_f(row['adaptive']['min_psnr'])} |"
            ]
        L += [""]
    if "zoom" in res:
        _head(
            L,
            "zoom 1.5 against the magnified source frame, every frame (PSNR dB) and coverage",
            ["clip", "sizing", "min PSNR", "mean PSNR", "zoom coverage", "dolly-zoom:0.4 coverage"],
        )
        for seq, row in res["zoom"].items():
            for sizing, v in row.items():
                L += [
                    f"| {seq} | {sizing} | {_f(v['min_psnr'])} | {_f(v['mean_psnr'])} | "
                    f"{_f(v['zoom_coverage'], 3)} | "
                    f"{_f(v['dolly_zoom_coverage'], 3)} |"
                ]
        L += [""]
    if "slowmo" in res:
        L += [
            "## Slow motion time = t/2 on a depth field "
            "(smallest / median frame-to-frame difference; held frames)",
            "",
        ]
        L += ["| clip | nearest frame (former) | blended |", "| --- | --- | --- |"]
        for name, row in res["slowmo"].items():
            a, b = row["nearest_frame"], row["blended"]
            L += [
                f"| {name} | {_f(a['min_over_median'], 3)} ({a['held_frames']} held) | "
                f"{_f(b['min_over_median'], 3)} ({b['held_frames']} held) |"
            ]
        L += [""]
    if "rgbd" in res:
        _head(
            L,
            "RGB-D recording rendered into its real cameras (coverage / PSNR over covered pixels)",
            ["field", "frame 20", "frame 60", "frame 95", "mean coverage", "build s"],
        )
        for name, row in res["rgbd"].items():
            cells = []
            for k in ("20", "60", "95"):
                c = f"{_f(row[k]['coverage'], 3)} / {_f(row[k]['psnr_covered'], 1)}"
                if "psnr_on_single_covered" in row[k]:
                    c += f" ({_f(row[k]['psnr_on_single_covered'], 1)} on the single's pixels)"
                cells.append(c)
            refs = f" {row['references']}" if "references" in row else ""
            L += [
                f"| {name}{refs} | {' | '.join(cells)} | {_f(row['mean_coverage'], 3)} | "
                f"{_f(row.get('build_s'), 0)} |"
            ]
        L += [""]
    if "synth" in res:
        _head(
            L,
            "Synthetic arcball protocol (8 held-out scenes × 8 directions, exact ground truth)",
            ["field", "last-frame PSNR", "mean coverage", "mean PSNR (all pixels)", "PSNR covered", "s"],
        )
        for name, row in res["synth"].items():
            L += [
                f"| {name} | {_f(row['last_frame_psnr'])} | {_f(row['mean_coverage'], 3)} | "
                f"{_f(row['mean_psnr'])} | "
                f"{_f(row['mean_psnr_covered'])} | {_f(row['seconds'], 0)} |"
            ]
        L += [""]
    if "davis" in res:
        L += [
            "## DAVIS with D3D-PT tracks, source camera: "
            "coverage and the vacated silhouette of a lifted object",
            "",
        ]
        L += [
            "| clip | field | coverage 12 / 24 / 36 / 48 | PSNR covered "
            "| vacated filled 0 / 12 / 24 / 36 / 48 (mean) |",
            "| --- | --- | --- | --- | --- |",
        ]
        for seq, row in res["davis"].items():
            for name, v in row.items():
                if not isinstance(v, dict):
                    continue
                c = " / ".join(_f(v["coverage"][k], 3) for k in ("12", "24", "36", "48"))
                f = " / ".join(_f(v["vacated_filled"][k], 2) for k in ("0", "12", "24", "36", "48"))
                p = _f(v.get("psnr_covered"))
                L += [f"| {seq} | {name} | {c} | {p} | {f} ({_f(v['vacated_filled_mean'], 2)}) |"]
        L += [""]
    if "speed" in res:
        L += ["## Render speed (s per frame, best of 2, one process)", ""]
        for k, v in res["speed"].items():
            L += [f"- {k}: " + ", ".join(f"{a} {_f(b, 3)}" for a, b in v.items())]
        L += [""]
    if "storage" in res:
        L += [
            "## field.npz",
            "",
            "| field | layout | MB | save s | load s | max position error (m) |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for name, row in res["storage"].items():
            for layout, v in row.items():
                L += [
                    f"| {name} | {layout} | {_f(v['MB'], 1)} | {_f(v['save_s'])} | {_f(v['load_s'])} | "
                    f"{v['max_position_error_m']:.2e} |"
                ]
        L += [""]
    return "\n".join(L)


def plot(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    if "zoom" in res:
        for seq, row in res["zoom"].items():
            for sizing, style in (("fixed", "--"), ("adaptive", "-")):
                axes[0].plot(row[sizing]["per_frame_psnr"], style, label=f"{seq} {sizing}")
        axes[0].axhline(27, color="k", lw=0.8)
        axes[0].set(title="zoom 1.5 vs magnified source", xlabel="frame", ylabel="PSNR dB")
        axes[0].legend(fontsize=6)
    if "synth" in res:
        names = list(res["synth"])
        axes[1].bar(range(len(names)), [res["synth"][n]["mean_coverage"] for n in names])
        axes[1].set_xticks(
            range(len(names)), [n.replace(" (gt tracks)", "") for n in names], rotation=20, fontsize=7
        )
        axes[1].set(title="synthetic arcball: mean coverage", ylim=(0, 1))
    if "davis" in res:
        seqs = list(res["davis"])
        x = np.arange(len(seqs))
        for i, name in enumerate(("single (frame 0)", "5 references")):
            axes[2].bar(x + 0.4 * i, [res["davis"][s][name]["coverage"]["48"] for s in seqs], 0.4, label=name)
        axes[2].set_xticks(x + 0.2, seqs)
        axes[2].set(title="DAVIS: coverage at frame 48 (D3D-PT)", ylim=(0, 1))
        axes[2].legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", default=",".join(SECTIONS), help="comma-separated sections")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    bad = [s for s in only if s not in SECTIONS]
    if bad:
        raise SystemExit(f"fields.py: unknown section {bad[0]!r}; choose from {', '.join(SECTIONS)}")
    if not DATA.is_dir():
        raise SystemExit(f"fields.py: needs ../shared/data ({DATA} is absent)")
    js = args.out / "fields.json"
    res = json.loads(js.read_text()) if js.is_file() else {}
    cmd = " ".join(
        [".venv/bin/python", "benchmarks/fields.py", *(argv if argv is not None else sys.argv[1:])]
    )
    res.setdefault("commands", {})
    for s in only:
        t0 = time.perf_counter()
        print(f"[fields] {s} ...", flush=True)
        res[s] = RUN[s]()
        res["commands"][s] = cmd
        print(f"[fields] {s} done in {time.perf_counter() - t0:.0f} s", flush=True)
        res["command"] = cmd
        res["sections_run"] = sorted(set(res.get("sections_run", [])) | {s})
        res["machine"] = {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()}
        args.out.mkdir(parents=True, exist_ok=True)
        with atomic_path(js) as tmp:
            tmp.write_text(json.dumps(res, indent=1) + "\n")
        with atomic_path(args.out / "fields.md") as tmp:
            tmp.write_text(markdown(res) + "\n")
    plot(res, args.out / "fields.png")
    print(markdown(res))


if __name__ == "__main__":
    main()

"""A picture of camera trajectories: 3D camera paths with frustums, focal length and angle over time.

Used by ``gsdit trajectory preview``. The 3D panel shows the plotted frame with OpenCV camera axes mapped
to the plot as (x, z, −y), so "up" in the source image is up in the picture and the source camera looks
into the picture. Frustums are drawn from the per-frame intrinsics, so a zoom narrows them visibly.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gsdit.camera.intrinsics import default_K, fov_from_K, validate_K
from gsdit.camera.retime import describe_retime
from gsdit.camera.se3 import invert_se3, rotation_angle, transform_points
from gsdit.camera.trajectory import Trajectory, validate_trajectory
from gsdit.errors import InputError
from gsdit.io.atomic import save_figure

__all__ = ["preview_trajectory", "estimate_pivot", "describe_trajectory"]


def estimate_pivot(c2w: np.ndarray, min_angle_deg: float = 1.0) -> np.ndarray | None:  # c2w: [T,4,4] -> [3]
    """The point where all optical axes meet (least squares), or None when they are parallel or miss it.

    Minimises Σ_t |(I − z_t z_tᵀ)(X − c_t)|² over X, with c_t the centres and z_t the axes; for an
    arcball or orbit this is exactly the pivot. Needs axes spread by at least ``min_angle_deg``.
    """
    c, z = c2w[:, :3, 3], c2w[:, :3, 2]
    P = np.eye(3)[None] - z[:, :, None] * z[:, None, :]  # [T,3,3] projectors orthogonal to each axis
    A = P.sum(0)
    b = (P @ c[:, :, None]).sum(0)[:, 0]
    # The smallest eigenvalue of A/T is ~ sin²(spread of the axes): zero for parallel axes.
    if np.linalg.eigvalsh(A / len(c2w))[0] < np.sin(np.radians(min_angle_deg)) ** 2 / 4:
        return None
    X = np.linalg.solve(A, b)
    # Only a point that the axes really pass through (within 0.1% of the distance) counts as a pivot.
    miss = np.linalg.norm((P @ (X - c)[:, :, None])[:, :, 0], axis=1)
    if np.any(miss > 1e-3 * np.linalg.norm(X - c, axis=1) + 1e-9):
        return None
    return X


def _range(v: np.ndarray, fmt: str = ".4g") -> str:
    lo, hi = float(np.min(v)), float(np.max(v))
    return f"{lo:{fmt}}" if lo == hi else f"{lo:{fmt}} … {hi:{fmt}}"


def describe_trajectory(
    traj: Trajectory,
    K: np.ndarray | None = None,  # [3, 3] source intrinsics, for a trajectory that keeps them (K None)
    width: int | None = None,
    height: int | None = None,
) -> str:
    """A few lines on ``traj`` for ``gsdit trajectory preview``/``validate``: name, frames and mode,
    intrinsics range (and field of view with the image size), re-timing kind and source-time range, and
    how far the new camera gets from the source one (relative mode)."""
    validate_trajectory(traj)
    T = len(traj)
    mode = {
        "relative": "relative (offsets from the source camera at each frame's source time)",
        "global": "global (absolute poses in the clip's world)",
    }[traj.mode]
    lines = [f"{traj.name}: {T} frame{'s' if T != 1 else ''}, mode {mode}"]
    Ks = traj.K if traj.K is not None else (None if K is None else validate_K(K, where="K")[None])
    if Ks is None:
        lines.append("  K: the source camera's (not stored)")
    else:
        own = "per frame" if traj.K is not None else "the source camera's"
        lines.append(
            f"  K ({own}): fx {_range(Ks[:, 0, 0])} px, fy {_range(Ks[:, 1, 1])} px, "
            f"principal point ({_range(Ks[:, 0, 2])}, {_range(Ks[:, 1, 2])})"
        )
        if width is not None and height is not None:
            fovs = np.array([fov_from_K(k, width, height) for k in Ks])
            lines.append(
                f"  field of view at {width}x{height}: {_range(fovs[:, 0], '.3g')}° horizontal, "
                f"{_range(fovs[:, 1], '.3g')}° vertical"
            )
    s = traj.source_times()
    span = f"{s[0]:.4g} → {s[-1]:.4g}" if np.all(np.diff(s) >= 0) or np.all(np.diff(s) <= 0) else _range(s)
    lines.append(f"  re-timing: {describe_retime(traj.time)}; source time {span}")
    if traj.mode == "relative":
        angle = np.degrees(rotation_angle(traj.c2w[:, :3, :3]))
        dist = np.linalg.norm(traj.c2w[:, :3, 3], axis=1)
        lines.append(
            f"  from the source camera: up to {angle.max():.3g}° turned, {dist.max():.4g} scene units moved"
        )
    return "\n".join(lines)


def _to_plot(p: np.ndarray) -> np.ndarray:  # [..., 3] camera coords (x right, y down, z fwd) -> plot coords
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def _frustum_lines(
    c2w: np.ndarray,  # [4, 4]
    K: np.ndarray,  # [3, 3]
    width: int,
    height: int,
    depth: float,
) -> list[np.ndarray]:  # segments [2, 3] (or polylines) in the pose's parent frame
    """Edges of the view pyramid of one camera cut at z = ``depth``; the top edge is listed last."""
    corners_px = np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]])
    rays = np.linalg.solve(K, np.concatenate([corners_px, np.ones((4, 1))], axis=1).T).T  # z = 1
    corners = transform_points(c2w, rays * depth)
    centre = c2w[:3, 3]
    lines = [np.stack([centre, corners[i]]) for i in range(4)]
    lines.append(corners[[1, 2, 3, 0]])  # sides and bottom
    lines.append(corners[[0, 1]])  # top edge (image row 0)
    return lines


def _draw_frustum(ax, c2w, K, width, height, depth, color, lw=1.0, alpha=1.0) -> None:
    lines = _frustum_lines(c2w, K, width, height, depth)
    for i, seg in enumerate(lines):
        q = _to_plot(seg)
        ax.plot(
            q[:, 0], q[:, 1], q[:, 2], color=color, lw=lw * (2.2 if i == len(lines) - 1 else 1.0), alpha=alpha
        )


def preview_trajectory(
    trajectories: list[Trajectory] | Trajectory,
    out_path: str | os.PathLike,
    K: np.ndarray | None = None,  # [3, 3] source intrinsics (None: default_K(width, height))
    width: int = 512,
    height: int = 320,
    src_c2w: np.ndarray | None = None,  # [N, 4, 4] source poses of a posed clip
    points: np.ndarray | None = None,  # [P, 3] scene points for context
    point_colors: np.ndarray | None = None,  # [P, 3] RGB in [0, 1] (or uint8)
    pivot: np.ndarray | str | None = "auto",  # [3] in source-camera coords, "auto" (axes meet) or None
    subject_depth: float | None = None,
    title: str | None = None,
) -> None:
    """Draw the camera path(s) to an image file (format from the suffix, e.g. .png), atomically.

    Without ``src_c2w`` everything is in source-camera coordinates: the source camera at the origin,
    relative trajectories as they are (global ones as absolute poses). With ``src_c2w`` everything is in
    the world frame re-expressed in the first source camera's coordinates, the source path drawn in grey;
    ``points`` are then world points (else source-camera points). Frustums (every few frames, coloured
    by time with viridis, thick top edge = image top) use each frame's intrinsics. The side panels show
    the focal length fx(t), and the angle and distance between the new and the source camera over time.
    ``subject_depth`` (d0 of a dolly zoom) adds the source view's rectangle on the plane z = d0 and the
    last frame's frustum out to that plane: for a dolly zoom the two meet exactly.
    """
    from matplotlib import colormaps
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    trajs = [trajectories] if isinstance(trajectories, Trajectory) else list(trajectories)
    if not trajs:
        raise InputError("preview needs at least one trajectory")
    for tr in trajs:
        validate_trajectory(tr)
    K = default_K(width, height) if K is None else validate_K(K, where="K")
    out_path = Path(out_path)
    fig = Figure(figsize=(12.0, 6.4), dpi=110, layout="constrained")
    supported = fig.canvas.get_supported_filetypes()
    if out_path.suffix.lstrip(".").lower() not in supported:
        raise InputError(f"preview output {out_path} must end in one of .{', .'.join(sorted(supported))}")

    # 1. Poses in the plotted frame, and each new camera relative to its source camera (for the angle).
    base = None
    if src_c2w is not None:
        src = np.asarray(src_c2w, dtype=np.float64)
        if src.ndim != 3 or src.shape[1:] != (4, 4):
            raise InputError(f"source c2w must be [N,4,4], got {src.shape}")
        base = invert_se3(src[0])
    paths, rels = [], []
    for tr in trajs:
        if base is not None:
            paths.append(base @ tr.to_global(src).c2w)
            rels.append(tr.camera_from_source(src))
        else:
            paths.append(tr.c2w)
            rels.append(tr.c2w if tr.mode == "relative" else None)
    src_path = base @ src if base is not None else np.eye(4)[None]

    # 2. Scene size: frustum depth and axis limits.
    centres = np.concatenate([p[:, :3, 3] for p in paths] + [src_path[:, :3, 3]])
    # The pivot is fixed in source-camera coordinates; in the world it follows the source camera.
    pivot_paths: list[np.ndarray | None] = []  # per trajectory [T, 3] in the plotted frame
    for path, rel in zip(paths, rels, strict=True):
        local = path if rel is None else rel
        if isinstance(pivot, str) and pivot == "auto":
            pv = estimate_pivot(local)
        else:
            pv = None if pivot is None else np.asarray(pivot, dtype=np.float64).reshape(3)
        if pv is None:
            pivot_paths.append(None)
        elif rel is None or base is None:
            pivot_paths.append(np.tile(pv, (len(path), 1)))
        else:  # source camera in the plotted frame = path · rel⁻¹
            pivot_paths.append(transform_points(path @ invert_se3(rel), pv[None])[:, 0])
    anchors = np.concatenate([centres] + [q for q in pivot_paths if q is not None])
    size = float(np.ptp(anchors, axis=0).max())
    size = size if size > 1e-6 else 1.0
    box = np.concatenate([anchors, anchors[:1] + [0.0, 0.0, 0.35 * size]])
    pts = None
    if points is not None:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if base is not None:
            pts = transform_points(base, pts)
        if len(pts):
            lo, hi = np.percentile(pts, [2, 98], axis=0)
            box = np.concatenate([box, lo[None], hi[None]])
    show_subject = subject_depth is not None and np.isfinite(subject_depth) and subject_depth > 0
    if show_subject:
        rect = _frustum_lines(src_path[0], K, width, height, float(subject_depth))[4]
        box = np.concatenate([box, rect])
    fdepth = max(0.14 * size, 0.06 * float(np.ptp(box, axis=0).max()))

    # 3. The 3D panel.
    retimed = any(tr.time is not None for tr in trajs)
    rows = 3 if retimed else 2
    gs = fig.add_gridspec(rows, 2, width_ratios=(1.55, 1.0))
    ax = fig.add_subplot(gs[:, 0], projection="3d")
    cmap = colormaps["viridis"]
    line_colours = [colormaps["tab10"](i % 10) for i in range(len(trajs))]
    if pts is not None and len(pts):
        sel = np.random.default_rng(0).permutation(len(pts))[:20000]
        col = "0.6"
        if point_colors is not None:
            col = np.asarray(point_colors).reshape(-1, 3)[
                np.all(np.isfinite(np.asarray(points).reshape(-1, 3)), 1)
            ]
            col = (col / 255.0 if col.dtype == np.uint8 else np.clip(col, 0, 1))[sel]
        q = _to_plot(pts[sel])
        ax.scatter(q[:, 0], q[:, 1], q[:, 2], s=1.0, c=col, alpha=0.5, depthshade=False, linewidths=0)
    for tr, path, colour, pvs in zip(trajs, paths, line_colours, pivot_paths, strict=True):
        T = len(tr)
        Ks = tr.intrinsics(K)
        u = np.arange(T) / max(T - 1, 1)
        q = _to_plot(path[:, :3, 3])
        ax.plot(q[:, 0], q[:, 1], q[:, 2], color=colour, lw=1.0)
        ax.scatter(q[:, 0], q[:, 1], q[:, 2], c=u, cmap=cmap, vmin=0, vmax=1, s=9, depthshade=False)
        step = max(1, (T - 1) // 8)
        shown = sorted(set(range(0, T, step)) | {T - 1, (T - 1) // 2})
        for t in shown:
            _draw_frustum(ax, path[t], Ks[t], width, height, fdepth, cmap(u[t]), lw=0.9)
            if pvs is not None:  # the optical axis up to the pivot: an arcball keeps looking at it
                pv, a = pvs[t], path[t, :3, 3]
                z = path[t, :3, 2]
                reach = float(np.dot(pv - a, z))
                if reach > 0 and np.linalg.norm(a + reach * z - pv) < 1e-3 * size:
                    seg = _to_plot(np.stack([a, pv]))
                    ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=cmap(u[t]), lw=0.6, alpha=0.35, ls=":")
        if len(trajs) > 1:
            far = int(np.argmax(np.linalg.norm(path[:, :3, 3] - src_path[0, :3, 3], axis=1)))
            ax.text(q[far, 0], q[far, 1], q[far, 2] + 0.4 * fdepth, tr.name, fontsize=7, color=colour)
    if show_subject:
        q = _to_plot(rect[[0, 1, 2, 3, 0]])
        ax.plot(q[:, 0], q[:, 1], q[:, 2], color="black", lw=1.0, ls="--")
        ax.text(q[0, 0], q[0, 1], q[0, 2], f" subject plane z = {subject_depth:g}", fontsize=7, color="black")
        for seg in _frustum_lines(src_path[0], K, width, height, float(subject_depth))[:4]:
            q = _to_plot(seg)
            ax.plot(q[:, 0], q[:, 1], q[:, 2], color="black", lw=0.5, alpha=0.4)
        for tr, path in zip(trajs, paths, strict=True):
            c, last = path[-1], len(tr) - 1
            depth = float(subject_depth) - float(np.dot(c[:3, 2], c[:3, 3] - src_path[0, :3, 3]))
            if depth > 0:
                for seg in _frustum_lines(c, tr.intrinsics(K)[last], width, height, depth)[:4]:
                    q = _to_plot(seg)
                    ax.plot(q[:, 0], q[:, 1], q[:, 2], color=cmap(1.0), lw=0.6, alpha=0.6)
    # The source camera(s) last, so that the identity frames of a trajectory do not hide it.
    if len(src_path) > 1:
        q = _to_plot(src_path[:, :3, 3])
        ax.plot(q[:, 0], q[:, 1], q[:, 2], color="0.55", lw=1.0, ls="--")
    # (Global trajectories without source poses have no source camera to draw.)
    if base is not None or any(tr.mode == "relative" for tr in trajs):
        for t in range(len(src_path)):
            if t == 0 or t % max(1, len(src_path) // 6) == 0:
                colour = "black" if t == 0 else "0.55"
                _draw_frustum(ax, src_path[t], K, width, height, fdepth, colour, lw=1.3)
        q0 = _to_plot(src_path[0, :3, 3])
        ax.text(
            q0[0], q0[1], q0[2] - 0.6 * fdepth, "source", color="black", fontsize=8, ha="center", va="top"
        )
    marked: list[np.ndarray] = []
    for pvs in pivot_paths:
        if pvs is None or any(m.shape == pvs.shape and np.allclose(m, pvs, atol=1e-6) for m in marked):
            continue
        marked.append(pvs)
        q = _to_plot(pvs)
        ax.scatter([q[0, 0]], [q[0, 1]], [q[0, 2]], marker="x", s=60, color="crimson", depthshade=False)
        if float(np.ptp(pvs, axis=0).max()) > 1e-9:
            ax.plot(q[:, 0], q[:, 1], q[:, 2], color="crimson", lw=0.8, ls=":")
            label = "pivot (moves with the source camera)"
        else:
            label = "pivot (" + ", ".join(f"{v:.3g}" for v in np.round(pvs[0], 6) + 0.0) + ")"
        ax.text(q[0, 0], q[0, 1], q[0, 2] + 0.4 * fdepth, label, fontsize=8, color="crimson", ha="center")
    qb = _to_plot(box)
    mid, half = (qb.max(0) + qb.min(0)) / 2, 0.55 * float(np.ptp(qb, axis=0).max())
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x (right)")
    ax.set_ylabel("z (forward)")
    ax.set_zlabel("−y (up)")
    ax.view_init(elev=18.0, azim=-58.0)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    frame = "first source camera's coordinates" if base is not None else "source-camera coordinates"
    if base is None and any(tr.mode == "global" for tr in trajs):
        frame = "world frame (no source poses given)"
    names = ", ".join(tr.name for tr in trajs)
    ax.set_title(title or f"{names}  —  {frame}", fontsize=10)
    sm = ax.scatter([], [], c=[], cmap=cmap, vmin=0, vmax=1)
    fig.colorbar(sm, ax=ax, shrink=0.5, pad=0.08, label="progress t / (T−1)")

    # 4. Focal length and angle from the source view over time.
    axf = fig.add_subplot(gs[0, 1])
    axa = fig.add_subplot(gs[1, 1], sharex=axf)
    axf.axhline(K[0, 0], color="0.5", ls="--", lw=1.0, label=f"source fx = {K[0, 0]:.1f}")
    axd = axa.twinx()
    for tr, rel, colour in zip(trajs, rels, line_colours, strict=True):
        t = np.arange(len(tr))
        axf.plot(t, tr.intrinsics(K)[:, 0, 0], marker=".", ms=3, lw=1.2, color=colour, label=tr.name)
        if rel is not None:
            angle = np.degrees(rotation_angle(rel[:, :3, :3]))
            axa.plot(t, angle, marker=".", ms=3, lw=1.2, color=colour, label=tr.name)
            axd.plot(t, np.linalg.norm(rel[:, :3, 3], axis=1), lw=1.0, ls="--", color=colour)
    axd.set_ylabel("distance from source camera (dashed)")
    axd.set_ylim(bottom=0.0)
    axf.set_ylabel("focal length fx (px)")
    axf.set_title("intrinsics over time", fontsize=10)
    axf.legend(fontsize=7, loc="best")
    axf.grid(alpha=0.3)
    axa.set_ylim(bottom=0.0)
    axa.set_ylabel("angle from source view (°)")
    axa.set_xlabel("frame t")
    axa.grid(alpha=0.3)
    if retimed:  # source time vs output frame: freeze = flat, slow motion = shallow, reverse = falling
        axt = fig.add_subplot(gs[2, 1], sharex=axf)
        axa.set_xlabel("")
        for tr, colour in zip(trajs, line_colours, strict=True):
            t = np.arange(len(tr))
            label = describe_retime(tr.time)
            axt.plot(t, tr.source_times(), marker=".", ms=3, lw=1.2, color=colour, label=label)
        axt.set_ylabel("source time")
        axt.set_xlabel("output frame t")
        axt.set_title("re-timing", fontsize=10)
        axt.legend(fontsize=7, loc="best")
        axt.grid(alpha=0.3)
    if all(r is None for r in rels):
        axa.text(0.5, 0.5, "needs source poses", transform=axa.transAxes, ha="center", color="0.4")

    save_figure(fig, out_path)

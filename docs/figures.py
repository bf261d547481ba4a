"""The pictures of docs/cameras.md, generated from gsdit's own code (so they cannot drift from it).

    .venv/bin/python docs/figures.py            # writes docs/img/*.png

- ``axes.png``: gsdit's (OpenCV) camera axes beside OpenGL's (nerfstudio, camera_path.json), with a frustum;
- ``pixels.png``: continuous pixel coordinates (pixel centres at +0.5, a centred principal point at W/2, H/2);
- ``presets.png``: the preset cameras (arcball in 8 directions, orbit, dolly zoom, zoom) as
  ``gsdit trajectory preview`` draws them;
- ``crafter.png``: one ``traj.txt`` read as TrajectoryCrafter's and as ViewCrafter's: not the same path.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gsdit.camera import K_from_fov, make_trajectory, preview_trajectory
from gsdit.io.atomic import save_figure

OUT = Path(__file__).resolve().parent / "img"


def _arrow3d(ax, o, d, color, label):
    ax.quiver(*o, *d, color=color, arrow_length_ratio=0.15, linewidth=2)
    ax.text(*(np.asarray(o) + 1.15 * np.asarray(d)), label, color=color, fontsize=11, weight="bold")


def axes_figure(path: Path) -> None:
    """OpenCV (gsdit) and OpenGL camera axes, drawn in one world frame (plot z up)."""
    fig = Figure(figsize=(9, 4.2), dpi=120)
    # A camera looking along +Y of the plot; image up is +Z of the plot.
    for i, (title, axes) in enumerate(
        [
            ("gsdit / OpenCV: x right, y down, z forward", {"x": (1, 0, 0), "y": (0, 0, -1), "z": (0, 1, 0)}),
            (
                "OpenGL (nerfstudio): x right, y up, z backward",
                {"x": (1, 0, 0), "y": (0, 0, 1), "z": (0, -1, 0)},
            ),
        ]
    ):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        w, h, f = 0.8, 0.5, 1.0  # the image plane at distance f in front of the camera
        corners = np.array([[-w, f, h], [w, f, h], [w, f, -h], [-w, f, -h], [-w, f, h]])
        for c in corners[:4]:
            ax.plot([0, c[0]], [0, c[1]], [0, c[2]], color="0.6", lw=1)
        ax.plot(corners[:, 0], corners[:, 1], corners[:, 2], color="0.4", lw=1.2)
        ax.plot(corners[:2, 0], corners[:2, 1], corners[:2, 2], color="k", lw=3)  # image top edge
        for name, color in (("x", "tab:red"), ("y", "tab:green"), ("z", "tab:blue")):
            _arrow3d(ax, (0, 0, 0), np.array(axes[name]) * 0.7, color, name)
        ax.set_title(title, fontsize=10)
        ax.set_xlim(-1, 1), ax.set_ylim(-1, 1.2), ax.set_zlim(-1, 1)
        ax.set_box_aspect((1, 1.1, 1))
        ax.view_init(elev=18, azim=-62)
        ax.set_xticks([]), ax.set_yticks([]), ax.set_zticks([])
    fig.suptitle(
        "Camera axes (thick edge: top of the image; the camera looks into the picture). Unreal: left-handed, "
        "centimetres.",
        fontsize=11,
    )
    save_figure(fig, path)


def pixels_figure(path: Path) -> None:
    """A 4×3 image in continuous pixel coordinates."""
    W, H = 4, 3
    fig = Figure(figsize=(5.2, 4.2), dpi=120)
    ax = fig.subplots()
    for x in range(W + 1):
        ax.plot([x, x], [0, H], color="0.5", lw=1)
    for y in range(H + 1):
        ax.plot([0, W], [y, y], color="0.5", lw=1)
    cx, cy = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    ax.scatter(cx, cy, s=14, color="tab:blue", label="pixel centres (j+0.5, i+0.5)")
    ax.scatter(
        [W / 2], [H / 2], s=80, marker="+", color="tab:red", label="centred principal point (W/2, H/2)"
    )
    ax.annotate("(0, 0): top-left corner", (0, 0), (0.3, -0.45), fontsize=9, arrowprops={"arrowstyle": "->"})
    ax.annotate(
        "pixel (row 2, col 0): centre (0.5, 2.5)",
        (0.5, 2.5),
        (1.1, 3.25),
        fontsize=8,
        arrowprops={"arrowstyle": "->"},
    )
    ax.set_xlim(-0.3, W + 0.3), ax.set_ylim(H + 0.45, -0.7)
    ax.set_aspect("equal")
    ax.set_xlabel("x (right)"), ax.set_ylabel("y (down)")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.42), fontsize=8, ncol=1)
    ax.set_title("Continuous pixel coordinates", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def presets_figure(path: Path) -> None:
    """The preset cameras of a 49-frame 320×512 clip whose subject is 2 m away."""
    W, H, T = 512, 320, 49
    K = K_from_fov(W, H, 60.0)
    specs = ["arcball:left", "arcball:up-right", "orbit:right:20", "dolly-zoom:0.4", "zoom:1.5"]
    trajs = [make_trajectory(s, T, K, W, H, subject_depth=2.0) for s in specs]
    preview_trajectory(trajs, path, K=K, width=W, height=H, subject_depth=2.0, title="presets (49 frames)")


def crafter_figure(path: Path) -> None:
    """The same three lines of numbers as TrajectoryCrafter and ViewCrafter read them (subject at 2 m)."""
    import tempfile

    from gsdit.camera.formats import ImportContext, get_format

    W, H, T = 512, 320, 25
    K = K_from_fov(W, H, 60.0)
    ctx = ImportContext(num_frames=T, width=W, height=H, K=K, subject_depth=2.0)
    with tempfile.TemporaryDirectory() as d:
        txt = Path(d) / "traj.txt"
        txt.write_text("0 -10 -20\n0 15 30\n0 0.1 0.2\n")
        trajs = []
        for name in ("trajectorycrafter", "viewcrafter"):
            (traj,) = get_format(name).read(txt, ctx)
            trajs.append(type(traj)(traj.c2w, traj.K, traj.time, traj.mode, f"as {name}"))
    title = 'traj.txt "0 -10 -20 / 0 15 30 / 0 0.1 0.2" read by each tool\'s rules'
    preview_trajectory(trajs, path, K=K, width=W, height=H, title=title)


def main(argv: list[str] | None = None) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    axes_figure(OUT / "axes.png")
    pixels_figure(OUT / "pixels.png")
    presets_figure(OUT / "presets.png")
    crafter_figure(OUT / "crafter.png")
    print(f"wrote {', '.join(sorted(p.name for p in OUT.glob('*.png')))} to {OUT.relative_to(Path.cwd())}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()

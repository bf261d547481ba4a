"""`gsdit track` end to end (dis, init, a tiny D3D-PT), its clean failures, and the track video drawing."""

from pathlib import Path

import cv2
import numpy as np
import pytest
from cli_run import run

from gsdit.io.video import read_video, write_video
from gsdit.tracking import Tracks, load_tracks
from gsdit.tracking.visualize import draw_tracks, query_colors

T, H, W, SHIFT = 6, 64, 96, 2  # the texture moves SHIFT px to the right every frame


def error_line(err: str) -> str:
    """The one `error:` line of a failed run (log lines such as `INFO loaded ...` may precede it)."""
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def files_under(d: Path) -> list[Path]:
    return sorted(p for p in d.rglob("*") if p.is_file()) if d.exists() else []


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A smooth random texture translating right by SHIFT px a frame (mp4), with a depth .npy."""
    d = tmp_path_factory.mktemp("clip")
    rng = np.random.default_rng(0)
    canvas = cv2.GaussianBlur(rng.random((H, W + SHIFT * T, 3)).astype(np.float32), (0, 0), 1.5)
    canvas = (canvas - canvas.min()) / (canvas.max() - canvas.min())
    off = SHIFT * T
    frames = np.stack([canvas[:, off - SHIFT * t : off - SHIFT * t + W] for t in range(T)])
    write_video(d / "clip.mp4", frames, fps=8, crf=10)
    depth = 2.0 + np.linspace(0, 1, W, dtype=np.float32)[None, None] + 0.1 * np.arange(T)[:, None, None]
    depth = np.broadcast_to(depth, (T, H, W)).astype(np.float32)
    np.save(d / "depth.npy", depth)
    return d, depth


def fx_of_fov(width, fov_deg):
    return width / 2 / np.tan(np.radians(fov_deg) / 2)


def test_dis_tracks_the_translation_and_writes_a_video(clip, tmp_path, capsys):
    d, depth = clip
    out = tmp_path / "res" / "tracks.npz"  # the folder does not exist yet
    argv = ["track", d / "clip.mp4", "--depth", d / "depth.npy", "--method", "dis", "--out", out]
    code, stdout, err = run([*argv, "--query-frame", 2, "--fov", 60], capsys)
    assert code == 0, err
    tr = load_tracks(out)
    assert tr.shape == (T, H, W) and tr.query_frame == 2
    np.testing.assert_allclose(tr.K[0, 0], fx_of_fov(W, 60), rtol=1e-6)
    # The query frame is the pixel grid with its own depth; interior points follow the texture.
    gx, gy = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    np.testing.assert_allclose(tr.xy[2], np.stack([gx, gy], -1), atol=1e-5)
    np.testing.assert_allclose(tr.depth[2], depth[2], rtol=1e-6)
    inner = (slice(12, H - 12), slice(24, W - 24))
    for t in (0, 5):
        dx = tr.xy[t][inner][..., 0] - gx[inner]
        dy = tr.xy[t][inner][..., 1] - gy[inner]
        assert np.median(np.abs(dx - SHIFT * (t - 2))) < 0.3 and np.median(np.abs(dy)) < 0.3
        assert tr.visible[t][inner].mean() > 0.9
    vis = out.parent / "tracks_vis.mp4"
    video, _ = read_video(vis)
    assert video.shape == (T, H, W, 3)
    assert "dis" in stdout and str(out) in stdout and str(vis) in stdout
    assert files_under(out.parent) == sorted([out, vis])


def test_init_without_depth_and_custom_vis(clip, tmp_path, capsys):
    d, _ = clip
    out, vis = tmp_path / "init.npz", tmp_path / "videos" / "v.mp4"
    code, _, err = run(["track", d / "clip.mp4", "-m", "init", "--out", out, "--vis", vis], capsys)
    assert code == 0, err
    tr = load_tracks(out)
    gx, gy = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    assert np.array_equal(tr.xy, np.broadcast_to(np.stack([gx, gy], -1), (T, H, W, 2)))
    assert tr.visible.all() and np.all(tr.depth == 1.0)  # no depth: the baselines use 1 m
    assert read_video(vis)[0].shape == (T, H, W, 3)
    assert files_under(tmp_path) == sorted([out, vis])


def test_d3dpt_with_tiny_weights(clip, tmp_path, capsys):
    from gsdit.tracking.model import D3DPT, D3DPTConfig
    from gsdit.tracking.weights import save_weights

    d, depth = clip
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    cfg = D3DPTConfig(
        feature_dim=16, context_dim=16, hidden_dim=16, motion_dim=24, widths=(8, 8, 16), iters=2
    )
    save_weights(D3DPT(cfg), tmp_path / "w")
    out = tmp_path / "o" / "t.npz"
    argv = ["track", d / "clip.mp4", "--depth", d / "depth.npy", "--weights", tmp_path / "w", "--out", out]
    code, stdout, err = run([*argv, "--no-vis", "--device", "cpu", "-n", 4], capsys)
    assert code == 0, err
    tr = load_tracks(out)
    assert tr.shape == (4, H, W) and np.isfinite(tr.xy).all() and np.isfinite(tr.depth).all()
    np.testing.assert_allclose(tr.depth[0], depth[0], rtol=1e-6)  # the query frame keeps its depth
    assert files_under(out.parent) == [out]  # --no-vis
    assert "d3dpt" in stdout


def test_d3dpt_with_a_cotracker3_initialisation(clip, tmp_path, capsys):
    """--init cotracker3 loads a checkpoint of the released size (random weights here) and tracks."""
    torch = pytest.importorskip("torch")
    from gsdit.tracking.cotracker import CoTracker3Offline
    from gsdit.tracking.model import D3DPT, D3DPTConfig
    from gsdit.tracking.weights import save_weights

    d, _ = clip
    torch.manual_seed(0)
    save_weights(
        D3DPT(D3DPTConfig(feature_dim=16, context_dim=16, hidden_dim=16, widths=(8, 8, 16))), tmp_path / "w"
    )
    torch.save(CoTracker3Offline().state_dict(), tmp_path / "scaled_offline.pth")
    out = tmp_path / "o" / "t.npz"
    argv = ["track", d / "clip.mp4", "--depth", d / "depth.npy", "--weights", tmp_path / "w", "--out", out]
    extra = ["--init", "cotracker3", "--init-weights", tmp_path / "scaled_offline.pth", "--init-stride", 16]
    code, _, err = run([*argv, *extra, "--no-vis", "--device", "cpu", "-n", 3], capsys)
    assert code == 0, err
    tr = load_tracks(out)
    assert tr.shape == (3, H, W) and np.isfinite(tr.xy).all()
    # Bad initialisation options fail before any work, with one line naming the option.
    np.save(tmp_path / "junk.pth", np.zeros(3))
    cases = [
        (["--init", "cotracker3"], "--init-weights"),
        (["--init", "raft"], "--init"),
        (["--init-weights", tmp_path / "scaled_offline.pth"], "--init cotracker3"),
        (["--init", "cotracker3", "--init-weights", tmp_path / "none.pth"], "none.pth"),
        (["--init", "cotracker3", "--init-weights", tmp_path / "junk.pth"], "junk.pth"),
        (["--init-stride", 0], "--init-stride"),
        (["-m", "dis", "--init", "cotracker3"], "--method d3dpt"),
    ]
    out2 = tmp_path / "o2" / "t.npz"
    for opts, needle in cases:
        argv = [
            "track",
            d / "clip.mp4",
            "--depth",
            d / "depth.npy",
            "--weights",
            tmp_path / "w",
            "--out",
            out2,
        ]
        if "dis" in opts:
            argv = [a for a in argv if a not in ("--weights", tmp_path / "w")]
        code, _, err = run([*argv, *opts], capsys)
        assert code == 2 and needle in error_line(err), (opts, err)
        assert not out2.parent.exists(), opts


def test_tracks_feed_render_field_from_tracks(clip, tmp_path, capsys):
    d, depth = clip
    tracks = tmp_path / "tracks.npz"
    argv = ["track", d / "clip.mp4", "--depth", d / "depth.npy", "-m", "dis", "--out", tracks, "--no-vis"]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    out = tmp_path / "render"
    argv = [
        "render",
        d / "clip.mp4",
        "--field-from",
        "tracks",
        "--tracks",
        tracks,
        "-t",
        "static",
        "--out",
        out,
    ]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    guidance, _ = read_video(out / "static" / "guidance.mp4")
    source, _ = read_video(d / "clip.mp4")
    assert guidance.shape == (T, H, W, 3)
    # The static camera re-renders the tracked points where the tracks put them: close to the input.
    c = (slice(8, H - 8), slice(16, W - 16))
    err_px = np.abs(guidance[:, c[0], c[1]].astype(int) - source[:, c[0], c[1]].astype(int)).mean()
    assert err_px < 14, err_px  # zero-motion (init) tracks give about 25 here


def test_bad_inputs_exit_2_with_one_line_and_no_files(clip, tmp_path, capsys):
    d, depth = clip
    np.save(tmp_path / "short.npy", depth[:3])
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "o" / "tracks.npz"
    base = [d / "clip.mp4", "--depth", d / "depth.npy"]
    cases = [
        (["track", d / "missing.mp4", "-m", "dis", "--out", out], "missing.mp4"),
        (
            ["track", d / "clip.mp4", "--depth", tmp_path / "short.npy", "-m", "dis", "--out", out],
            "short.npy",
        ),
        (["track", *base, "-m", "raft", "--out", out], "raft"),
        (["track", *base, "-m", "dis", "--weights", tmp_path / "w", "--out", out], "--weights"),
        (["track", *base, "-m", "dis", "--query-frame", T, "--out", out], "--query-frame"),
        (["track", *base, "-m", "dis", "--query-frame", -1, "--out", out], "--query-frame"),
        (["track", *base, "-m", "init", "--out", tmp_path / "afile" / "t.npz"], "afile"),
        (["track", *base, "-m", "init", "--out", out, "--vis", tmp_path / "afile" / "v.mp4"], "afile"),
        (["track", *base, "-m", "init", "--out", tmp_path / "o" / "t.txt"], ".npz"),
        (["track", d / "clip.mp4", "--weights", tmp_path / "nowhere", "--out", out], "nowhere"),
        (["track", d / "clip.mp4", "--weights", d / "depth.npy", "--out", out], "weights"),
    ]
    before = files_under(tmp_path)
    for argv, needle in cases:
        code, _, err = run(argv, capsys)
        assert code == 2, (argv, err)
        assert needle in error_line(err), (argv, err)
        assert files_under(tmp_path) == before, argv
        assert not (tmp_path / "o").exists(), argv


def test_d3dpt_needs_depth(clip, tmp_path, capsys):
    from gsdit.tracking.model import D3DPT, D3DPTConfig
    from gsdit.tracking.weights import save_weights

    d, _ = clip
    cfg = D3DPTConfig(feature_dim=16, context_dim=16, hidden_dim=16, motion_dim=24, widths=(8, 8, 16))
    save_weights(D3DPT(cfg), tmp_path / "w" / "tiny")
    out = tmp_path / "o" / "t.npz"
    code, _, err = run(["track", d / "clip.mp4", "--weights", tmp_path / "w" / "tiny", "--out", out], capsys)
    assert code == 2 and "--depth" in error_line(err)
    assert not (tmp_path / "o").exists()


# --- drawing ----------------------------------------------------------------------------------------


def one_point_tracks(xy, visible, size=48):
    """Dense tracks in which the query pixel (size//2, size//2) moves along ``xy`` [T, 2]."""
    n = len(xy)
    g = np.stack(np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5), -1).astype(np.float32)
    dense = np.repeat(g[None], n, axis=0)
    vis = np.ones((n, size, size), bool)
    c = size // 2
    dense[:, c, c] = xy
    vis[:, c, c] = visible
    return Tracks(xy=dense, depth=np.ones((n, size, size)), visible=vis)


def test_query_colors_are_a_smooth_wheel():
    c = query_colors(np.array([[90.0, 32.0], [6.0, 32.0], [48.0, 60.0], [48.0, 32.0]]), 64, 96)
    right, left, below, centre = c.astype(int)
    assert right[0] == 255 and right[1] == right[2] < 100  # hue 0: red
    assert left[0] < 100 and left[1] == left[2] == 255  # hue 180°: cyan
    assert below[1] == 255 and below[2] < below[0]  # hue 90°: yellow-green
    assert centre.min() > 150  # low saturation at the centre
    # Neighbouring query points get neighbouring colours (away from the centre).
    xs = np.stack([np.arange(0, 40, 0.5) + 0.25, np.full(80, 10.25)], -1)
    assert np.abs(np.diff(query_colors(xs, 64, 96).astype(int), axis=0)).max() <= 6


def test_visible_point_is_a_disc_in_its_colour_at_its_position():
    frames = np.full((1, 48, 48, 3), 40, np.uint8)
    tr = one_point_tracks(np.array([[10.5, 30.5]]), [True])
    img = draw_tracks(frames, tr, stride=48, trail=0, radius=3)[0]
    colour = query_colors(np.array([[24.5, 24.5]]), 48, 48)[0]
    for di, dj in ((0, 0), (1, 1), (-2, 0), (0, 2)):  # inside the disc
        assert np.array_equal(img[30 + di, 10 + dj], colour)
    assert np.all(img[30, 15] == 40) and np.all(img[24, 24] == 40)  # outside, and the query position
    assert np.count_nonzero(np.any(img != 40, -1)) < 60  # only about π r² pixels change


def test_occluded_point_is_a_ring():
    frames = np.full((1, 48, 48, 3), 40, np.uint8)
    tr = one_point_tracks(np.array([[20.5, 20.5]]), [False])
    img = draw_tracks(frames, tr, stride=48, trail=0, radius=4)[0].astype(int)
    colour = query_colors(np.array([[24.5, 24.5]]), 48, 48)[0].astype(int)
    changed = np.any(img != 40, -1)
    assert not changed[19:22, 19:22].any()  # the centre is untouched
    for i, j in ((20, 24), (20, 16), (24, 20), (16, 20)):  # on the ring, 4 px from the centre
        assert np.abs(img[i, j] - colour).max() < 60, (i, j, img[i, j])
    assert not changed[20, 27:].any() and not changed[:14, 20].any()  # nothing outside the ring


def test_trails_fade_and_never_bridge_an_occlusion():
    frames = np.full((4, 48, 48, 3), 0, np.uint8)
    xy = np.array([[4.5, 24.5], [14.5, 24.5], [24.5, 24.5], [34.5, 24.5]])
    mid = [9, 19, 29]  # columns of the segment midpoints 0→1, 1→2, 2→3 (row 24)
    lit = draw_tracks(frames, one_point_tracks(xy, [True, True, True, True]), stride=48, radius=2)
    level = [int(lit[3, 24, j].max()) for j in mid]
    assert 0 < level[0] < level[1] < level[2]  # older segments fade
    cut = draw_tracks(frames, one_point_tracks(xy, [True, False, True, True]), stride=48, radius=2)
    assert cut[3, 24, mid[2]].max() == level[2]  # 2→3: both ends visible
    assert cut[3, 24, mid[0]].max() == 0 and cut[3, 24, mid[1]].max() == 0  # both touch occluded frame 1
    assert not np.any(cut[2, 24, :20])  # at frame 2 the trail back to frames 0, 1 is gone
    # frame 1 (occluded): a ring around column 14 (OpenCV centre of x = 14.5), no trail from frame 0
    assert cut[1, 24, 16].max() > 100 and cut[1, 24, 14].max() == 0 and not np.any(cut[1, 24, 5:11])


def test_draw_tracks_checks_shapes():
    from gsdit.errors import InputError

    tr = one_point_tracks(np.array([[10.5, 10.5]]), [True])
    with pytest.raises(InputError, match="frames"):
        draw_tracks(np.zeros((2, 48, 48, 3), np.uint8), tr)

"""Video / frame-folder I/O and the paper's preprocessing (gsdit.io)."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from paths import DATA

from gsdit.errors import InputError
from gsdit.io import (
    load_clip,
    preprocess_geometry,
    read_masks,
    read_video,
    write_frames,
    write_video,
)
from gsdit.io.frames import natural_key, select_indices
from gsdit.io.intrinsics import DEFAULT_FOV_DEG, K_from_fov, check_image_size, default_K, load_K


def smooth_frames(T: int, H: int, W: int) -> np.ndarray:
    """A smooth colour pattern that moves over time (survives H.264 well), [T, H, W, 3] uint8."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    out = []
    for t in range(T):
        r = 128 + 90 * np.sin(2 * np.pi * (xx / W + 0.05 * t))
        g = 128 + 90 * np.cos(2 * np.pi * yy / H)
        b = np.full_like(xx, 60.0 + 20 * t)
        out.append(np.stack([r, g, b], -1))
    return np.round(np.stack(out)).astype(np.uint8)


def write_pngs(folder: Path, frames: np.ndarray, names: list[str]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for f, n in zip(frames, names, strict=True):
        assert cv2.imwrite(str(folder / n), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))


# ---------------------------------------------------------------------------------------------------------
# video files


def test_mp4_round_trip(tmp_path):
    frames = smooth_frames(6, 48, 64)
    out = write_video(tmp_path / "a.mp4", frames, fps=12)
    assert out.is_file() and [p.name for p in tmp_path.iterdir()] == ["a.mp4"]  # no temp file left
    back, fps = read_video(tmp_path / "a.mp4")
    assert back.shape == frames.shape and back.dtype == np.uint8
    assert fps == pytest.approx(12.0)
    err = np.abs(back.astype(int) - frames.astype(int))
    assert err.mean() < 2.5 and np.percentile(err, 99) < 12


def test_mp4_float_and_ntsc_rate(tmp_path):
    frames = smooth_frames(3, 48, 64).astype(np.float32) / 255.0
    write_video(tmp_path / "f.mp4", frames, fps=30000 / 1001)
    back, fps = read_video(tmp_path / "f.mp4")
    assert fps == pytest.approx(29.97, abs=1e-3)
    assert np.abs(back / 255.0 - frames).mean() < 0.01


def test_odd_size_is_edge_padded(tmp_path):
    frames = smooth_frames(3, 33, 47)
    write_video(tmp_path / "odd.mp4", frames, fps=24)
    back, _ = read_video(tmp_path / "odd.mp4")
    assert back.shape == (3, 34, 48, 3)
    err = np.abs(back[:, :33, :47].astype(int) - frames.astype(int))
    assert err.mean() < 3
    # the extra row/column repeats the last one
    assert np.abs(back[:, 33].astype(int) - back[:, 32].astype(int)).mean() < 3
    assert np.abs(back[:, :, 47].astype(int) - back[:, :, 46].astype(int)).mean() < 3


def test_grey_mask_video(tmp_path):
    masks = np.zeros((4, 32, 48), dtype=bool)
    masks[:, 8:24, 12:36] = True
    write_video(tmp_path / "m.mp4", masks, fps=24)
    back, _ = read_video(tmp_path / "m.mp4")
    assert back.shape == (4, 32, 48, 3)
    assert np.abs(back[..., 0].astype(int) - back[..., 2].astype(int)).max() <= 3  # grey
    assert np.array_equal(back[..., 1] > 127, masks)


def test_frame_selection_on_video(tmp_path):
    T = 9
    frames = np.stack([np.full((16, 16, 3), 20 + 25 * t, np.uint8) for t in range(T)])
    write_video(tmp_path / "s.mp4", frames, fps=24)
    sel, fps = read_video(tmp_path / "s.mp4", stride=3, start=1, max_frames=2)
    assert sel.shape[0] == 2 and fps == pytest.approx(8.0)
    np.testing.assert_allclose(sel.reshape(2, -1).mean(1), [20 + 25 * 1, 20 + 25 * 4], atol=3)
    all_after, _ = read_video(tmp_path / "s.mp4", start=5)
    assert all_after.shape[0] == 4
    with pytest.raises(InputError, match="past the last frame"):
        read_video(tmp_path / "s.mp4", start=9)


def test_video_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_video(tmp_path / "missing.mp4")
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(InputError, match=r"cannot decode video bad\.mp4"):
        read_video(bad)
    (tmp_path / "x.gif").write_bytes(b"GIF89a")
    with pytest.raises(InputError, match="unsupported video file x.gif"):
        read_video(tmp_path / "x.gif")
    with pytest.raises(InputError, match="stride"):
        read_video(bad, stride=0)
    with pytest.raises(InputError, match="max_frames"):
        read_video(bad, max_frames=0)


def test_write_video_is_atomic(tmp_path):
    with pytest.raises(InputError):
        write_video(tmp_path / "bad.mp4", np.zeros((2, 8, 8, 4), np.uint8), fps=24)
    with pytest.raises(InputError, match="fps"):
        write_video(tmp_path / "bad.mp4", np.zeros((2, 8, 8, 3), np.uint8), fps=0)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------------------
# frame folders


def test_natural_order_png_folder(tmp_path):
    frames = np.stack([np.full((8, 12, 3), v, np.uint8) for v in (10, 20, 30, 40)])
    write_pngs(tmp_path / "f", frames, ["f1.png", "f2.png", "f10.png", "f11.png"])
    (tmp_path / "f" / "notes.txt").write_text("ignored")
    back, fps = read_video(tmp_path / "f")
    assert fps == 24.0  # documented default for folders
    assert np.array_equal(back, frames)  # PNG is lossless; f2 before f10
    assert sorted(["a10", "a9", "a100"], key=natural_key) == ["a9", "a10", "a100"]
    sel, fps = read_video(tmp_path / "f", stride=2, start=1, fps=30)
    assert fps == 15.0 and np.array_equal(sel, frames[[1, 3]])


def test_jpg_folder_and_pattern(tmp_path):
    frames = smooth_frames(3, 24, 40)
    folder = tmp_path / "mixed"
    folder.mkdir()
    for t, f in enumerate(frames):
        cv2.imwrite(str(folder / f"frame-{t:06d}.color.jpg"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(folder / f"frame-{t:06d}.depth.png"), np.full((12, 20), 1000, np.uint16))
    back, _ = read_video(folder, pattern="*.color.jpg")
    assert back.shape == (3, 24, 40, 3)
    assert np.abs(back.astype(int) - frames.astype(int)).mean() < 3
    with pytest.raises(InputError, match="no image files matching"):
        read_video(folder, pattern="*.nothing")


def test_folder_errors(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="has no image files"):
        read_video(tmp_path / "empty")
    write_pngs(tmp_path / "mix", np.zeros((1, 480, 854, 3), np.uint8), ["00000.png"])
    write_pngs(tmp_path / "mix", np.zeros((1, 480, 640, 3), np.uint8), ["00012.png"])
    with pytest.raises(
        InputError, match=r"frame 00012\.png is 640x480, the first frame 00000\.png is 854x480"
    ):
        read_video(tmp_path / "mix")
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "00000.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="cannot read image"):
        read_video(tmp_path / "broken")


def test_write_frames_round_trip(tmp_path):
    frames = smooth_frames(3, 10, 14)
    write_frames(tmp_path / "out", frames)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["00000.png", "00001.png", "00002.png"]
    back, _ = read_video(tmp_path / "out")
    assert np.array_equal(back, frames)
    write_frames(tmp_path / "out", frames[:1])  # replaced as a whole
    assert len(list((tmp_path / "out").iterdir())) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no temp folder left


def test_select_indices():
    assert select_indices(10, start=2, stride=3) == [2, 5, 8]
    assert select_indices(10, start=2, stride=3, max_frames=2) == [2, 5]
    with pytest.raises(InputError):
        select_indices(3, start=3)


# ---------------------------------------------------------------------------------------------------------
# preprocessing geometry


def blob_image(H: int, W: int, centres: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blobs at continuous pixel coordinates (pixel centre j+0.5), float [H, W]."""
    yy, xx = np.mgrid[0:H, 0:W] + 0.5
    img = np.zeros((H, W))
    for x, y in centres:
        img += np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * sigma**2))
    return img


def blob_centroid(img: np.ndarray, guess: np.ndarray, r: int) -> np.ndarray:
    yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]] + 0.5
    m = (np.abs(xx - guess[0]) <= r) & (np.abs(yy - guess[1]) <= r)
    w = img * m
    return np.array([(w * xx).sum() / w.sum(), (w * yy).sum() / w.sum()])


@pytest.mark.parametrize(("mode", "size"), [("crop", (64, 96)), ("resize", (50, 70)), ("pad", (120, 120))])
def test_K_follows_the_pixels(mode, size):
    """3D points projected with K_src, drawn, preprocessed: they must land where K' projects them."""
    H0, W0 = 90, 160
    K0 = np.array([[120.0, 0, 80.0], [0, 120.0, 45.0], [0, 0, 1]])
    pts = np.array([[0.0, 0.0, 2.0], [-0.3, -0.2, 1.5], [0.25, 0.15, 1.8], [-0.1, 0.2, 2.5]])
    proj = (K0 @ pts.T).T
    xy0 = proj[:, :2] / proj[:, 2:]
    # one frame per point, so that the blobs do not pull each other's centroids
    imgs = np.stack([blob_image(H0, W0, p[None], sigma=2.5) for p in xy0]).astype(np.float32)
    geo = preprocess_geometry((H0, W0), size, mode)
    out = geo.apply_frames(np.repeat(imgs[..., None], 3, axis=-1))[..., 0]
    assert out.shape == (len(pts), *size)
    K1 = geo.apply_K(K0)
    proj1 = (K1 @ pts.T).T
    xy1 = proj1[:, :2] / proj1[:, 2:]
    np.testing.assert_allclose(geo.apply_points(xy0), xy1, atol=1e-9)
    for img, p in zip(out, xy1, strict=True):
        c = blob_centroid(img, p, r=int(np.ceil(12 * max(geo.scale))))
        np.testing.assert_allclose(c, p, atol=0.02)  # a half-pixel convention slip would be >= 0.12


def test_crop_without_scaling_is_exact():
    frames = np.random.default_rng(0).integers(0, 256, (2, 48, 80, 3), dtype=np.uint8)
    geo = preprocess_geometry((48, 80), (48, 64), "crop")
    assert geo.scaled_hw == (48, 80) and geo.offset == (0, 8)
    assert np.array_equal(geo.apply_frames(frames), frames[:, :, 8:72])
    assert np.array_equal(geo.apply_depth(frames[..., 0].astype(np.float32)), frames[:, :, 8:72, 0])


def test_nearest_for_depth_and_masks():
    depth = np.ones((1, 90, 160), np.float32)
    depth[:, :, 70:] = 5.0  # an occlusion edge
    depth[:, :10] = 0.0  # no measurement
    for mode, size in [("crop", (64, 64)), ("resize", (37, 51)), ("pad", (100, 100))]:
        geo = preprocess_geometry((90, 160), size, mode)
        d = geo.apply_depth(depth)
        assert d.shape == (1, *size)
        assert set(np.unique(d)) <= {0.0, 1.0, 5.0}  # never blended across the edge
        m = geo.apply_masks(depth > 2)
        assert m.dtype == bool and np.array_equal(m, d > 2)
    geo = preprocess_geometry((90, 160), (100, 100), "pad")
    d = geo.apply_depth(depth)
    assert geo.offset[0] < 0 and np.all(d[:, 0] == 0)  # padding has no depth


def test_geometry_errors():
    with pytest.raises(InputError, match="resize mode"):
        preprocess_geometry((10, 10), (5, 5), "stretch")
    with pytest.raises(InputError, match="size"):
        preprocess_geometry((10, 10), (0, 5))
    assert preprocess_geometry((10, 20), "5x8").out_hw == (5, 8)


def test_load_clip(tmp_path):
    frames = smooth_frames(7, 60, 100)
    write_video(tmp_path / "v.mp4", frames, fps=20)
    clip = load_clip(tmp_path / "v.mp4", size=(40, 40), stride=2, start=1, max_frames=3)
    assert clip.frames.shape == (3, 40, 40, 3) and clip.fps == pytest.approx(10.0)
    assert clip.meta["frame_indices"] == [1, 3, 5] and clip.meta["source_size"] == (60, 100)
    assert clip.name == "v"
    # default K: 60° horizontal FoV at the source size, transformed with the crop
    geo = preprocess_geometry((60, 100), (40, 40))
    np.testing.assert_allclose(clip.K, geo.apply_K(default_K(100, 60)))
    # 100x60 -> 67x40 -> centre crop 40x40 from x0 = 13: the principal point is centred to half a pixel
    np.testing.assert_allclose(clip.K[:2, 2], [33.5 - 13, 20.0], atol=1e-9)
    fov = load_clip(tmp_path / "v.mp4", size=(40, 40), fov=90.0, max_frames=1)
    np.testing.assert_allclose(fov.K, geo.apply_K(K_from_fov(100, 60, 90.0)))
    K = np.array([[80.0, 0, 50.0], [0, 80.0, 30.0], [0, 0, 1]])
    given = load_clip(tmp_path / "v.mp4", size=(30, 50), K=K, max_frames=1, resize_mode="resize")
    np.testing.assert_allclose(given.K, [[40.0, 0, 25.0], [0, 40.0, 15.0], [0, 0, 1]])
    with pytest.raises(InputError, match="either K or fov"):
        load_clip(tmp_path / "v.mp4", K=K, fov=60.0)
    (tmp_path / "K.json").write_text('{"fx": 80, "cx": 50, "cy": 30}')
    from_file = load_clip(tmp_path / "v.mp4", K=tmp_path / "K.json", max_frames=1)
    np.testing.assert_allclose(from_file.K, K)
    assert from_file.meta["K_source"] == str(tmp_path / "K.json")


def test_intrinsics_inputs(tmp_path):
    """io.intrinsics: the default, a field of view, files (the floor below gsdit.camera)."""
    np.testing.assert_allclose(K_from_fov(100, 60, 90.0), [[50.0, 0, 50.0], [0, 50.0, 30.0], [0, 0, 1]])
    np.testing.assert_allclose(default_K(100, 60), K_from_fov(100, 60, DEFAULT_FOV_DEG))
    np.savetxt(tmp_path / "K.txt", K_from_fov(64, 48, 60.0))
    np.testing.assert_allclose(load_K(tmp_path / "K.txt", 64, 48), K_from_fov(64, 48, 60.0))
    with pytest.raises(InputError, match="field of view must be in"):
        K_from_fov(10, 10, 180.0)
    with pytest.raises(InputError, match="outside the 16x12 image"):
        load_K(tmp_path / "K.txt", 16, 12)
    with pytest.raises(InputError, match="not found"):
        load_K(tmp_path / "nope.txt")
    with pytest.raises(InputError, match="image size must be positive"):
        check_image_size(0, 4)


def test_masks_follow_the_frames(tmp_path):
    T, H0, W0 = 4, 60, 100
    frames = np.zeros((T, H0, W0, 3), np.uint8)
    masks = np.zeros((T, H0, W0), bool)
    for t in range(T):
        masks[t, 20:40, 30 + 10 * t : 50 + 10 * t] = True
    frames[masks] = 255
    write_pngs(tmp_path / "frames", frames, [f"{t:05d}.png" for t in range(T)])
    write_frames(tmp_path / "masks", masks)
    clip = load_clip(tmp_path / "frames", size=(32, 48), masks=tmp_path / "masks", stride=2)
    assert clip.masks.shape == (2, 32, 48) and clip.masks.dtype == bool
    # the masks are registered with the frames (nearest vs area resampling differ only at the border)
    agree = clip.masks == (clip.frames[..., 0] > 127)
    assert agree.mean() > 0.97
    direct = read_masks(tmp_path / "masks", indices=[0, 2], size=(32, 48))
    assert np.array_equal(direct, clip.masks)


def test_palette_masks_use_object_ids(tmp_path):
    from PIL import Image

    ids = np.zeros((6, 8), np.uint8)
    ids[1:3, 1:3], ids[4:, 5:] = 1, 2
    (tmp_path / "m").mkdir()
    im = Image.fromarray(ids, mode="P")
    im.putpalette([0, 0, 0, 128, 0, 0, 0, 128, 0] + [0] * 759)
    im.save(tmp_path / "m" / "00000.png")
    assert np.array_equal(read_masks(tmp_path / "m")[0], ids > 0)


# ---------------------------------------------------------------------------------------------------------
# real data


def test_davis_camel():
    folder = DATA / "davis2016" / "camel"
    if not (folder / "frames").is_dir():
        pytest.skip(f"real data not found at {folder}")
    n = len(os.listdir(folder / "frames"))
    clip = load_clip(folder / "frames", size=(320, 512), max_frames=8, stride=2, masks=folder / "masks")
    assert clip.frames.shape == (8, 320, 512, 3) and clip.name == "camel"
    assert clip.meta["source_size"] == (480, 854) and clip.meta["frame_indices"] == list(range(0, 16, 2))
    assert clip.masks.shape == (8, 320, 512) and 0.02 < clip.masks.mean() < 0.6
    # the camel is brighter-than-nothing content: masked pixels are not uniformly black
    assert clip.frames[clip.masks].std() > 5
    full, fps = read_video(folder / "frames", max_frames=2)
    assert full.shape == (2, 480, 854, 3) and fps == 24.0
    assert n >= 8


def test_atomic_outputs_get_normal_permissions(tmp_path):
    """mkstemp/mkdtemp create 0600/0700 temporaries; the renamed outputs get the umask's usual mode."""
    import os

    from gsdit.io.atomic import atomic_dir, atomic_path

    mask = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "a.txt") as tmp:
            tmp.write_text("x")
        with atomic_dir(tmp_path / "d") as tmp:
            (tmp / "f").write_text("y")
    finally:
        os.umask(mask)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755


def test_save_figure_writes_atomically_and_closes_pyplot_figures(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    from gsdit.io.atomic import save_figure

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    assert save_figure(fig, tmp_path / "a.png", dpi=50) == tmp_path / "a.png"
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not plt.fignum_exists(fig.number)  # pyplot's figure is closed
    save_figure(Figure(), tmp_path / "b.svg")  # a bare Figure: format from the suffix
    assert b"<svg" in (tmp_path / "b.svg").read_bytes()[:400]
    save_figure(Figure(), tmp_path / "c")  # no suffix: PNG
    assert (tmp_path / "c").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.svg", "c"]  # no temporaries left


def test_frame_numbers_and_matching(tmp_path):
    """Frame-indexed folders are matched by the last number in the file names (io.frames docstring)."""
    from gsdit.io.frames import file_number, frame_numbers, match_frame_files

    assert file_number("00012.png") == 12 and file_number("frame-000012.depth.png") == 12
    assert file_number("cam2_0007.jpg") == 7 and file_number("mask.png") is None
    assert frame_numbers(["a1.png", "a2.png"]) == [1, 2]
    assert frame_numbers(["a1.png", "b.png"]) is None and frame_numbers(["x_1.png", "y_1.png"]) is None
    files = [Path(f"{k:05d}.png") for k in range(10)]
    assert match_frame_files(files, "depth", "d", numbers=[2, 5]) == [files[2], files[5]]
    own = files[:3]  # one per clip frame, 0..T-1: the clip's own folder
    assert match_frame_files(own, "depth", "d", numbers=[4, 6, 8]) == own
    with pytest.raises(InputError, match="depth folder d has no file for frame 3"):
        match_frame_files(files[:3] + files[4:], "depth", "d", numbers=[0, 3, 6])
    one_based = [Path(f"{k:04d}.png") for k in range(1, 11)]
    assert match_frame_files(one_based, "mask", "m", numbers=[3, 4], first_number=1) == one_based[2:4]
    with pytest.raises(InputError, match="numbered from 1, the clip's source frames from 0"):
        match_frame_files(one_based, "mask", "m", numbers=[3, 4], first_number=0)
    plain = [Path(n) for n in ("a.png", "b.png", "c.png", "d.png")]  # no numbers: by position
    assert match_frame_files(plain, "mask", "m", numbers=[1, 3], positions=[1, 3]) == [plain[1], plain[3]]
    assert match_frame_files(plain[:2], "mask", "m", numbers=[1, 3], positions=[1, 3]) == plain[:2]
    with pytest.raises(InputError, match="mask folder m has 3 files, the clip has 2 frames"):
        match_frame_files(plain[:3], "mask", "m", numbers=[1, 3], positions=[1, 3])


def test_clip_depth_completed_is_checked():
    from gsdit.io.clip import Clip

    frames = np.zeros((2, 4, 5, 3), np.uint8)
    K = np.eye(3)
    depth = np.ones((2, 4, 5), np.float32)
    clip = Clip(frames=frames, fps=8.0, K=K, depth=depth, depth_completed=np.zeros((2, 4, 5), bool))
    assert clip.depth_completed.shape == (2, 4, 5)
    assert clip.with_(depth_completed=None).depth_completed is None
    with pytest.raises(InputError, match="depth_completed must be bool"):
        clip.with_(depth_completed=np.zeros((2, 4, 4), bool))
    with pytest.raises(InputError, match="depth_completed must be bool"):
        clip.with_(depth_completed=np.zeros((2, 4, 5), np.float32))
    with pytest.raises(InputError, match="needs the depth"):
        Clip(frames=frames, fps=8.0, K=K, depth_completed=np.zeros((2, 4, 5), bool))

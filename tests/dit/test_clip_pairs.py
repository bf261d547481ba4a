"""GS-DiT pairs from the user's clips: frame 0's field rendered along the clip's own cameras leaves holes
exactly where content unseen in frame 0 enters (checked against exact ground truth), the holes grow over
the clip, the build is deterministic, and ``gsdit dit pairs --clips`` runs on a clip folder."""

import hashlib
import json

import cv2
import numpy as np
import pytest
from cli_run import run
from disocclusion import FRAMES, HEIGHT, WIDTH, disocclusion_scene, ground_truth_holes, render

from gsdit.dit.pair_files import PAIR_FILES, read_coverage
from gsdit.dit.pairs import ClipArrays, PairOptions, build_clip_pair
from gsdit.io.video import read_video, write_video
from gsdit.synth.groundtruth import dense_tracks

SIZE = f"{HEIGHT}x{WIDTH}"
OPTS = PairOptions(frames=FRAMES, size=SIZE)


@pytest.fixture(scope="module")
def scene():
    """(scene, render, ground-truth holes [T, H, W])."""
    s = disocclusion_scene()
    r = render(s)
    return s, r, ground_truth_holes(s, r)


def _arrays(scene, **kw) -> ClipArrays:
    s, r, _ = scene
    return ClipArrays(name="ball", frames=r.rgb, K=s.K, fps=s.fps, depth=r.depth, **kw)


def _iou(a, b) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def _near_edge(gt: np.ndarray, px: int) -> np.ndarray:  # [H, W] bool: within px of a ground-truth hole edge
    k = np.ones((2 * px + 1, 2 * px + 1), np.uint8)
    g = gt.astype(np.uint8)
    return (cv2.dilate(g, k) - cv2.erode(g, k)) > 0


def _clip_folder(scene, root):
    s, r, _ = scene
    d = root / "clips" / "ball"
    d.mkdir(parents=True)
    write_video(d / "video.mp4", r.rgb, s.fps, crf=10)
    np.save(d / "depth.npy", r.depth)
    (d / "caption.txt").write_text("a ball rolling past\n")
    return root / "clips"


CLI = ["dit", "pairs", "--frames", FRAMES, "--size", SIZE]


@pytest.fixture(scope="module")
def cli_pairs(scene, tmp_path_factory):
    """(d) ``gsdit dit pairs --clips CLIPS --out PAIRS`` on a folder holding the scene's clip (video.mp4,
    depth.npy, caption.txt): the default pair, frame 0's tracks from the shipped D3D-PT."""
    from gsdit.cli import main  # capsys is per test: the module fixture runs the CLI directly

    root = tmp_path_factory.mktemp("cli-pairs")
    clips = _clip_folder(scene, root)
    with pytest.raises(SystemExit) as done:
        main([str(a) for a in [*CLI, "--clips", clips, "--out", root / "pairs"]])
    assert done.value.code in (0, None)
    return clips, root / "pairs"


def test_exact_tracks_leave_holes_exactly_where_ground_truth_says(scene, tmp_path):
    """With frame 0's exact tracks the field and render alone decide the holes. The only disagreements
    the geometry allows are pixels a Gaussian edge half covers (coverage near 0.5 along each hole's
    outline: one-pixel bands) and the ~1 px rim of the ball that turns into view: measured IoU 0.95 with
    98% of the disagreeing pixels within 2 px of a true hole edge; a hole in the wrong place, or a field
    that carries later frames' content (the former depth lifting: IoU 0), fails both bounds."""
    s, _, gt = scene
    rec = build_clip_pair(_arrays(scene, tracks=dense_tracks(s, 0)), tmp_path, OPTS)
    holes = read_coverage(tmp_path / "ball") < 0.5
    assert holes.shape == gt.shape == (FRAMES, HEIGHT, WIDTH)
    assert holes[0].mean() == 0.0  # frame 0 is the field's own frame: fully covered
    assert gt[1:].mean() > 0.05  # the scene does uncover something (~10 % of the pixels on average)
    assert _iou(holes[1:], gt[1:]) >= 0.9
    mismatch = holes ^ gt
    near = np.stack([_near_edge(gt[t], 2) for t in range(FRAMES)])
    assert (mismatch & near).sum() >= 0.95 * mismatch.sum()
    assert rec["field"] == {
        "source": "tracks",
        "references": [0],
        "tracks": "given",
        "gaussians": HEIGHT * WIDTH,
    }
    np.testing.assert_allclose(rec["hole_fraction"], holes.mean(axis=(1, 2)), atol=1e-12)


def test_d3dpt_pair_holes_match_ground_truth_and_grow(scene, cli_pairs):
    """The default pair: frame 0's tracks from the shipped D3D-PT (small CPU weights) on the mp4 clip. Its
    errors drag background next to the ball along with it (spurious holes beside the ball) and blur hole
    edges: measured IoU 0.50, recall 0.74, precision 0.61 (the same on the uncompressed frames). The
    bounds (IoU >= 0.35, recall >= 0.6) sit well above what a misplaced mask of the same size scores
    (IoU 0.07 for random pixels) and catch a guidance without holes (IoU 0)."""
    _, _, gt = scene
    pair = cli_pairs[1] / "ball"
    rec = json.loads((pair / "pair.json").read_text())
    holes = read_coverage(pair) < 0.5
    assert rec["field"]["tracks"] == "d3dpt" and rec["field"]["references"] == [0]
    assert rec["depth"]["source"] == "depth.npy"
    assert holes[0].mean() < 0.002
    assert _iou(holes[1:], gt[1:]) >= 0.35
    assert (holes & gt)[1:].sum() >= 0.6 * gt[1:].sum()
    # (b) the holes grow over the clip as the ball and the camera uncover more
    frac = np.asarray(rec["hole_fraction"])
    np.testing.assert_allclose(frac, holes.mean(axis=(1, 2)), atol=1e-12)
    assert np.all(np.diff(frac) >= -0.005), frac
    assert frac[-1] > frac[FRAMES // 2] > frac[1] > frac[0] and frac[-1] > 0.1
    # the guidance is black in its holes and shows frame 0 where covered; the video is the clip
    video, _ = read_video(pair / "video.mp4")
    guide, _ = read_video(pair / "guidance.mp4")
    assert video.shape == guide.shape == (FRAMES, HEIGHT, WIDTH, 3)
    assert guide[holes].mean() < 40 and guide[~holes].mean() > 60
    assert (pair / "caption.txt").read_text() == "a ball rolling past\n"
    assert sorted(p.name for p in pair.iterdir()) == sorted(PAIR_FILES)


def test_clip_pair_is_deterministic(cli_pairs, tmp_path):
    """The same clip folder and options again, through the library: every file identical, byte for byte
    (what a distributed job that reruns a clip relies on)."""
    clips, out = cli_pairs
    rec = build_clip_pair(clips / "ball", tmp_path, OPTS)
    assert rec == json.loads((out / "ball" / "pair.json").read_text())
    for name in PAIR_FILES:
        a, b = (out / "ball" / name).read_bytes(), (tmp_path / "ball" / name).read_bytes()
        assert hashlib.sha256(a).hexdigest() == hashlib.sha256(b).hexdigest(), name


def test_depth_lifting_option_has_no_holes(scene, tmp_path):
    """``field_from=depth`` keeps the former pairs: each frame lifted with its own depth, no holes."""
    rec = build_clip_pair(_arrays(scene), tmp_path, PairOptions(frames=FRAMES, size=SIZE, field_from="depth"))
    assert rec["field"]["source"] == "depth" and max(rec["hole_fraction"]) < 0.01


def test_cli_pairs_resume_refuse_and_references(cli_pairs, tmp_path, capsys):
    """A rerun keeps the finished pair; other options into the same folder are refused in one line with
    the pair untouched; ``--references 0,16`` (the last frame is a reference too) closes most holes."""
    clips, out = cli_pairs
    pair = out / "ball"
    mtime = (pair / "guidance.mp4").stat().st_mtime_ns
    code, _, err = run([*CLI, "--clips", clips, "--out", out], capsys)
    assert code == 0, err
    assert (pair / "guidance.mp4").stat().st_mtime_ns == mtime
    code, _, err = run([*CLI, "--clips", clips, "--out", out, "--field-from", "depth"], capsys)
    assert code == 2 and "not made with these options" in err and "Traceback" not in err
    assert (pair / "guidance.mp4").stat().st_mtime_ns == mtime
    code, _, err = run([*CLI, "--clips", clips, "--out", tmp_path / "multi", "--references", "0,16"], capsys)
    assert code == 0, err
    m = json.loads((tmp_path / "multi" / "ball" / "pair.json").read_text())
    single = json.loads((pair / "pair.json").read_text())
    assert m["field"]["references"] == [0, 16] and m["options"]["references"] == "0,16"
    assert np.mean(m["hole_fraction"]) < 0.5 * np.mean(single["hole_fraction"])

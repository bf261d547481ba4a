"""``--references`` in the pipeline (gsdit.pipeline.references): option checks, the clip checks made before
depth and tracking, and ``gsdit render`` end to end on a posed RGB-D folder and on an unposed clip."""

from __future__ import annotations

import json
from dataclasses import replace

import cv2
import numpy as np
import pytest
from cli_run import run
from posed_scene import posed_scene

from gsdit.errors import InputError
from gsdit.field import load_field
from gsdit.io.clip import Clip
from gsdit.io.video import write_video
from gsdit.pipeline.field import check_field_options
from gsdit.pipeline.options import FieldFrom, FieldOptions
from gsdit.pipeline.references import (
    build_multi_reference,
    check_reference_clip,
    check_reference_options,
    reference_motion,
)


def write_rgbd_folder(d, scene) -> None:
    """A 7-Scenes-layout folder: colour PNGs, 16-bit depth in mm, camera-to-world poses, K."""
    d.mkdir(parents=True, exist_ok=True)
    for k in range(len(scene.frames)):
        cv2.imwrite(str(d / f"frame-{k:06d}.color.png"), scene.frames[k][..., ::-1])
        cv2.imwrite(str(d / f"frame-{k:06d}.depth.png"), np.round(scene.depth[k] * 1000).astype(np.uint16))
        np.savetxt(d / f"frame-{k:06d}.pose.txt", scene.c2w[k])
    np.savetxt(d / "camera-intrinsics.txt", scene.K)


@pytest.fixture(scope="module")
def rgbd(tmp_path_factory):
    d = tmp_path_factory.mktemp("rgbd") / "scene"
    write_rgbd_folder(d, posed_scene(height=48, width=64, f=60.0))
    return d


@pytest.fixture(scope="module")
def unposed(tmp_path_factory):
    from gsdit.synth import make_scene, render_scene

    d = tmp_path_factory.mktemp("unposed")
    r = render_scene(make_scene(seed=5, num_frames=9, height=48, width=64))
    write_video(d / "clip.mp4", r.rgb, fps=8, crf=12)
    np.save(d / "depth.npy", r.depth)
    return d


def _clip(posed: bool, T: int = 3) -> Clip:
    s = posed_scene(offsets=np.linspace(-0.2, 0.2, T))
    return Clip(frames=s.frames, fps=8.0, K=s.K, c2w=s.c2w if posed else None, depth=s.depth, name="s")


# ----------------------------------------------------------------------------------------------------
# Option checks
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "change,needle",
    [
        (dict(motion="nope"), "--motion"),
        (dict(tracker="nope"), "--tracker"),
        (dict(references="x"), "--references"),
        (dict(references="0"), "--references"),
        (dict(references="2", tracks="t.npz", field_from=FieldFrom.tracks), "--references"),
        (dict(references="2", tracks="t.npz"), "--references"),  # named before the --tracks rule
        (dict(references="2", field_from=FieldFrom.tracks), "--references"),
        (dict(references="0,2", static_frame=1), "--references"),
        (dict(sizing="nope"), "--sizing"),
    ],
)
def test_field_options_refuse_bad_reference_options(change, needle):
    with pytest.raises(InputError, match=needle) as info:
        check_field_options(replace(FieldOptions(), **change))
    assert "\n" not in str(info.value)


def test_good_reference_options_pass():
    for refs in (None, "auto", "3", "0,5,99"):  # frames are checked against the clip later
        for motion in ("auto", "tracks", "poses"):
            check_reference_options(replace(FieldOptions(), references=refs, motion=motion, tracker="dis"))


def test_clip_checks_frames_and_poses():
    opts = replace(FieldOptions(), references="0,2")
    check_reference_clip(_clip(True), opts)
    with pytest.raises(InputError, match="frame 5 outside"):
        check_reference_clip(_clip(True), replace(opts, references="0,5"))
    with pytest.raises(InputError, match="exceeds"):
        check_reference_clip(_clip(True), replace(opts, references="4"))
    with pytest.raises(InputError, match="--motion poses needs camera poses"):
        check_reference_clip(_clip(False), replace(opts, motion="poses"))
    check_reference_clip(_clip(False), replace(FieldOptions(), motion="poses"))  # no --references: no-op
    assert reference_motion(_clip(True), opts) == "poses" and reference_motion(_clip(False), opts) == "tracks"
    assert reference_motion(_clip(True), replace(opts, motion="tracks")) == "tracks"


def test_build_multi_reference_with_poses_explicit_and_auto():
    clip = _clip(True, T=5)
    fld, refs, history = build_multi_reference(clip, replace(FieldOptions(), references="0,4"))
    assert refs == [0, 4] and fld.references == [0, 4] and history == []
    fld, refs, history = build_multi_reference(clip, replace(FieldOptions(), references="auto"))
    assert refs[0] == 0 and len(set(refs)) == len(refs) and len(history) == len(refs)
    assert history[-1].min() >= 0.98 or len(refs) == 5
    with pytest.raises(InputError, match="needs depth"):
        build_multi_reference(replace(clip, depth=None), replace(FieldOptions(), references="2"))


# ----------------------------------------------------------------------------------------------------
# gsdit render
# ----------------------------------------------------------------------------------------------------
def _coverage(out) -> float:
    return json.loads((out / "summary.json").read_text())["cameras"][0]["coverage"]


def test_render_posed_rgbd_with_two_references(rgbd, tmp_path, capsys):
    out = tmp_path / "multi"
    argv = ["render", rgbd, "--references", "0,2", "--motion", "poses", "-t", "input", "--save-field"]
    code, _, err = run([*argv, "--out", out], capsys)
    assert code == 0, err
    fld = load_field(out / "field.npz")
    assert fld.references == [0, 2] and fld.source == "tracks"
    # the same clip from one reference (frame 0 held static in the world): less of the real cameras
    single = tmp_path / "single"
    code, _, err = run(["render", rgbd, "--static-frame", 0, "-t", "input", "--out", single], capsys)
    assert code == 0, err
    assert _coverage(out) > _coverage(single) + 0.05 and _coverage(out) > 0.97


def test_render_unposed_clip_with_dis_references(unposed, tmp_path, capsys):
    out = tmp_path / "dis"
    argv = ["render", unposed / "clip.mp4", "--depth", unposed / "depth.npy", "--references", "2"]
    argv += ["--tracker", "dis", "-t", "static", "--save-field", "--sizing", "fixed", "--out", out]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    fld = load_field(out / "field.npz")
    assert fld.references == [0, 8] and fld.num_gaussians == 2 * 48 * 64
    assert _coverage(out) > 0.9

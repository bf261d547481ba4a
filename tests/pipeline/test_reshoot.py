"""reshoot(): one field along many cameras into an output folder, called directly (no CLI)."""

import json

import numpy as np
import pytest

from gsdit.camera import make_trajectory
from gsdit.errors import InputError
from gsdit.field import from_depth
from gsdit.io.video import read_video
from gsdit.pipeline.reshoot import camera_folder_name, reshoot
from gsdit.synth import make_scene, render_scene, scene_clip


@pytest.fixture(scope="module")
def scene():
    s = make_scene(seed=2, num_frames=5, height=40, width=56)
    clip = scene_clip(s, render_scene(s))
    return clip, from_depth(clip.frames, clip.depth, clip.K)


def test_reshoot_writes_every_camera_and_its_manifest(scene, tmp_path):
    clip, field = scene
    trajs = [make_trajectory(s, 5, clip.K, 56, 40) for s in ("static", "zoom:1.5", "static")]
    res = reshoot(clip, field, trajs, tmp_path / "out", backend="cpu")
    assert [c.folder.name for c in res.cameras] == ["static", "zoom-1.5", "static-2"]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    on_disk = sorted(
        p.relative_to(tmp_path / "out").as_posix() for p in (tmp_path / "out").rglob("*") if p.is_file()
    )
    assert summary["files"] == on_disk  # the manifest lists exactly what gsdit wrote
    static, _ = read_video(tmp_path / "out" / "static" / "guidance.mp4")
    assert static.shape == (5, 40, 56, 3)
    # The identity camera sees what the source saw: coverage is the field's own, near 1.
    assert res.cameras[0].coverage > 0.95
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no temporary left


def test_reshoot_extra_outputs_are_listed(scene, tmp_path):
    clip, field = scene
    trajs = [make_trajectory("static", 5, clip.K, 56, 40)]
    reshoot(clip, field, trajs, tmp_path / "o", extra_outputs=lambda d: (d / "x.txt").write_text("1"))
    assert "x.txt" in json.loads((tmp_path / "o" / "summary.json").read_text())["files"]


def test_reshoot_refuses_a_camera_of_another_length(scene, tmp_path):
    clip, field = scene
    with pytest.raises(InputError):
        reshoot(clip, field, [make_trajectory("static", 7, clip.K, 56, 40)], tmp_path / "o")
    assert not any(tmp_path.iterdir())


def test_reshoot_global_camera_needs_poses(scene, tmp_path):
    clip, field = scene
    traj = make_trajectory("static", 5, clip.K, 56, 40)
    traj = type(traj)(c2w=np.repeat(np.eye(4)[None], 5, 0), mode="global", name="g")
    with pytest.raises(InputError, match="poses"):
        reshoot(clip.with_(c2w=None), field, [traj], tmp_path / "o")


def test_camera_folder_name_is_safe_and_unique():
    taken: set[str] = set()
    assert camera_folder_name("../../etc", taken) == "etc"
    assert camera_folder_name("a/b", taken) == "a_b"
    assert camera_folder_name("a/b", taken) == "a_b-2"
    assert camera_folder_name("...", taken) == "camera"

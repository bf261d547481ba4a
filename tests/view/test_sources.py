"""Loading what ``gsdit view`` shows: an output folder, a field.npz, a clip with depth (no browser)."""

import shutil

import numpy as np
import pytest
from view.fixtures import H, T, W

from gsdit.errors import InputError
from gsdit.field import load_field
from gsdit.pipeline.options import ClipOptions, DepthOptions
from gsdit.view.scene import MAX_POINTS, point_cloud, point_subset, world_poses
from gsdit.view.sources import load_view_source


def test_output_folder_brings_its_field_and_cameras(rendered):
    src = load_view_source(ClipOptions(video=rendered))
    assert src.kind == "output" and src.out_dir == rendered
    assert list(src.cameras) == ["arcball-left-30", "zoom-1.5"]
    assert src.field.image_size == (H, W) and src.num_frames == T
    assert src.fps == 8.0
    np.testing.assert_array_equal(src.field.positions, load_field(rendered / "field.npz").positions)


def test_output_folder_without_field_is_rebuilt_from_its_input(rendered, clip_dir, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(rendered, out)
    (out / "field.npz").unlink()
    with pytest.raises(InputError, match="--save-field"):
        load_view_source(ClipOptions(video=out))
    src = load_view_source(ClipOptions(video=out), DepthOptions(depth=str(clip_dir / "depth.npy")))
    assert src.field.image_size == (H, W) and len(src.cameras) == 2


def test_field_npz_writes_beside_it_in_its_output_folder(rendered, tmp_path):
    src = load_view_source(ClipOptions(video=rendered / "field.npz"))
    assert src.kind == "field" and src.out_dir == rendered and len(src.cameras) == 2
    alone = tmp_path / "f.npz"
    shutil.copy(rendered / "field.npz", alone)
    with pytest.raises(InputError, match="--out"):
        load_view_source(ClipOptions(video=alone))
    assert load_view_source(ClipOptions(video=alone), out=tmp_path / "o").out_dir == tmp_path / "o"
    assert not (tmp_path / "o").exists()  # nothing written until the page saves


def test_clip_with_depth(clip_dir, tmp_path):
    src = load_view_source(
        ClipOptions(video=clip_dir / "clip.mp4"),
        DepthOptions(depth=str(clip_dir / "depth.npy")),
        out=tmp_path,
    )
    assert src.kind == "clip" and src.num_frames == T and src.cameras == {}
    with pytest.raises(InputError, match="no depth"):
        load_view_source(ClipOptions(video=clip_dir / "clip.mp4"), out=tmp_path / "o")


def test_point_cloud_is_capped_and_stable_over_time(rendered):
    src = load_view_source(ClipOptions(video=rendered))
    assert len(point_subset(10 * MAX_POINTS)) == MAX_POINTS
    small = point_subset(src.field.num_gaussians, cap=100)
    a, b = point_cloud(src.field, 0, subset=small), point_cloud(src.field, 3, subset=small)
    assert a.points.shape == (100, 3) and a.colors.dtype == np.uint8
    assert not np.allclose(a.points, b.points) or src.field.source == "depth"
    # the world of an unposed clip is the source camera's: relative cameras are drawn as they are
    cam = src.cameras["arcball-left-30"]
    np.testing.assert_allclose(world_poses(cam), cam.c2w)

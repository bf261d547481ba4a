"""Preset strings (gsdit.camera.presets): the arcball pivot (@PIVOT, @subject), arcball:all, subject depth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gsdit.camera import (
    ARCBALL_DIRECTIONS,
    arcball,
    default_K,
    expand_spec,
    make_trajectory,
    needs_subject_depth,
    orbit,
)
from gsdit.camera.preview import estimate_pivot
from gsdit.errors import InputError
from gsdit.pipeline.trajectories import subject_depth

W, H = 512, 320
K = default_K(W, H)


def project(c2w: np.ndarray, Kt: np.ndarray, X) -> np.ndarray:
    X = np.atleast_2d(np.asarray(X, dtype=np.float64))
    x = (X - c2w[:3, 3]) @ c2w[:3, :3]
    uv = x @ Kt.T
    return uv[:, :2] / uv[:, 2:3]


def test_default_pivot_unchanged_bit_for_bit():
    for d in ARCBALL_DIRECTIONS:
        np.testing.assert_array_equal(make_trajectory(f"arcball:{d}", 49, K, W, H).c2w, arcball(d, 49).c2w)
        np.testing.assert_array_equal(
            make_trajectory(f"arcball:{d}:20", 49, K, W, H, subject_depth=6.0).c2w, arcball(d, 49, 20.0).c2w
        )
    assert make_trajectory("arcball:left", 49, K, W, H).name == "arcball-left-30"
    np.testing.assert_array_equal(make_trajectory("orbit:up:15", 9, K, W, H).c2w, orbit("up", 9, 15.0).c2w)


@pytest.mark.parametrize("spec", ["arcball:left@6", "arcball:up-right:20@6", "orbit:down:25@6"])
def test_numeric_pivot(spec):
    tr = make_trajectory(spec, 21, K, W, H)
    assert tr.name.endswith("-pivot6")
    np.testing.assert_allclose(estimate_pivot(tr.c2w), [0.0, 0.0, 6.0], atol=1e-9)
    for t in range(21):
        np.testing.assert_allclose(project(tr.c2w[t], K, [[0, 0, 6.0]])[0], [W / 2, H / 2], atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(tr.c2w[t, :3, 3] - [0, 0, 6.0]), 6.0, atol=1e-12)


def test_arcball_subject_orbits_a_subject_at_6m():
    """The acceptance case: a clip whose subject stands 6 m away, arcball:left@subject."""
    depth = np.full((H, W), 25.0, np.float32)  # a far background
    depth[H // 4 : 3 * H // 4, W // 4 : 3 * W // 4] = 6.0  # the subject fills the centre
    d0 = subject_depth(depth)  # what the CLI computes
    assert d0 == pytest.approx(6.0)
    T = 49
    tr = make_trajectory("arcball:left@subject", T, K, W, H, subject_depth=d0)
    mid = tr.c2w[T // 2]
    uv = project(mid, K, [[0.0, 0.0, 6.0]])[0]
    assert abs(uv[0] - W / 2) <= 0.05 * W and abs(uv[1] - H / 2) <= 0.05 * H
    assert math.degrees(math.acos((np.trace(mid[:3, :3]) - 1) / 2)) == pytest.approx(30.0)
    # With the paper's pivot (0, 0, 2) the same subject swings far off-centre: the reason for @subject.
    off = project(make_trajectory("arcball:left", T, K, W, H).c2w[T // 2], K, [[0.0, 0.0, 6.0]])[0]
    assert abs(off[0] - W / 2) > 0.2 * W


def test_subject_pivot_needs_depth():
    for spec in ("arcball:left@subject", "orbit:left:20@subject", "arcball:all@subject"):
        assert needs_subject_depth(spec)
    with pytest.raises(InputError) as e:
        make_trajectory("arcball:left@subject", 9, K, W, H)
    msg = str(e.value)
    assert "@subject needs the subject depth" in msg and "\n" not in msg


def test_arcball_all_expands_to_eight():
    specs = expand_spec("arcball:all")
    assert specs == [f"arcball:{d}" for d in ARCBALL_DIRECTIONS]
    assert expand_spec("arcball:all:20@subject|freeze:4") == [
        f"arcball:{d}:20@subject|freeze:4" for d in ARCBALL_DIRECTIONS
    ]
    assert len(expand_spec("orbit:all:45")) == 8
    for spec in ("static", "arcball:left", "zoom:2", "move:pan-left:20", "my.json"):
        assert expand_spec(spec) == [spec]
    trajs = [make_trajectory(s, 9, K, W, H, subject_depth=6.0) for s in expand_spec("arcball:all@subject")]
    assert len(trajs) == 8 and len({t.name for t in trajs}) == 8
    with pytest.raises(InputError, match="'arcball:all' stands for 8 cameras; expand it with"):
        make_trajectory("arcball:all", 9, K, W, H)


def test_needs_subject_depth():
    assert needs_subject_depth("dolly-zoom:0.5") and needs_subject_depth("move:dolly:0.2|slow:2")
    assert not needs_subject_depth("arcball:left") and not needs_subject_depth("arcball:left@6|freeze:2")
    assert not needs_subject_depth("zoom:2") and not needs_subject_depth("static")


@pytest.mark.parametrize(
    "spec, message",
    [
        ("arcball:left@-2", "the pivot depth must be positive"),
        ("arcball:left@0", "the pivot depth must be positive"),
        ("arcball:left@far", "pivot depth @PIVOT (a depth in scene units, or subject) must be a number"),
        ("arcball:left@nan", "must be finite"),
        ("zoom:2@3", "only arcball, orbit and move take @PIVOT"),
        ("orbit:all", "'orbit:all' stands for 8 cameras"),
        ("arcball:left:30:2", "expected arcball:DIR[:DEG][@PIVOT]"),
    ],
)
def test_pivot_errors(spec, message):
    with pytest.raises(InputError) as e:
        make_trajectory(spec, 9, K, W, H, subject_depth=3.0)
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_preset_named_file_is_still_the_preset(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "static").write_text("not a trajectory")
    assert make_trajectory("static", 3, K, W, H).name == "static"

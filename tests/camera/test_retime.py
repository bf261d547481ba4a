"""Re-timing (gsdit.camera.retime): freeze / bullet time, slow motion, reverse — exact per-frame times."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gsdit.camera import (
    Trajectory,
    arcball,
    default_K,
    describe_trajectory,
    make_trajectory,
    orbit,
    preview_trajectory,
    retime_freeze,
    retime_reverse,
    retime_slow,
    save_trajectory,
    static,
)
from gsdit.camera.retime import apply_retime, describe_retime, parse_retime, retime_times, split_retime
from gsdit.errors import InputError
from gsdit.field import from_depth
from gsdit.field.render import render_field

K = default_K(64, 48)


def test_split_and_parse():
    assert split_retime("arcball:left|freeze:24") == ("arcball:left", "freeze:24")
    assert split_retime("arcball:left") == ("arcball:left", None)
    assert parse_retime("slow:2|reverse|freeze:3.5") == [("slow", 2.0), ("reverse", None), ("freeze", 3.5)]


def test_freeze_times_exact_and_camera_unchanged():
    tr = retime_freeze(arcball("left", 49), 24)
    np.testing.assert_array_equal(tr.time, np.full(49, 24.0))
    np.testing.assert_array_equal(tr.c2w, arcball("left", 49).c2w)
    assert tr.name == "arcball-left-30-freeze-24"
    frac = retime_freeze(static(5), 2.25)
    np.testing.assert_array_equal(frac.time, np.full(5, 2.25))


def test_slow_motion_times_exact():
    tr = retime_slow(static(49), 2)
    assert len(tr) == 97
    np.testing.assert_array_equal(tr.time, np.arange(97) / 2)
    np.testing.assert_array_equal(retime_slow(static(49), 3).time, np.arange(145) / 3)
    fast = retime_slow(static(49), 0.5)  # plays twice as fast
    np.testing.assert_array_equal(fast.time, np.arange(0, 49, 2, dtype=float))
    odd = retime_slow(static(10), 1.5)  # ⌊9·1.5⌋ + 1 = 14 frames, never past the clip
    assert len(odd) == 14
    np.testing.assert_allclose(odd.time, np.arange(14) / 1.5, rtol=0, atol=1e-15)
    assert odd.time[-1] <= 9


def test_slow_resamples_a_camera_path_over_its_progress():
    src = orbit("left", 9, 40.0)
    tr = retime_slow(src, 2)
    assert len(tr) == 17
    np.testing.assert_allclose(tr.c2w[::2], src.c2w, atol=1e-12)  # every other frame is an original
    angles = Rotation.from_matrix(tr.c2w[:, :3, :3]).magnitude()
    np.testing.assert_allclose(angles, np.radians(40.0 * np.arange(17) / 16), atol=1e-12)


def test_reverse_times_exact_camera_unchanged():
    tr = retime_reverse(orbit("up", 7, 20.0))
    np.testing.assert_array_equal(tr.time, [6.0, 5, 4, 3, 2, 1, 0])
    np.testing.assert_array_equal(tr.c2w, orbit("up", 7, 20.0).c2w)


def test_chains_apply_left_to_right():
    np.testing.assert_array_equal(retime_times("slow:2|reverse", 5), np.arange(9)[::-1] / 2)
    np.testing.assert_array_equal(retime_times("reverse|slow:2", 5), 4 - np.arange(9) / 2)
    np.testing.assert_array_equal(retime_times("slow:2|freeze:1", 5), np.ones(9))
    tr = apply_retime(static(5), "reverse|slow:2")
    np.testing.assert_array_equal(tr.time, 4 - np.arange(9) / 2)
    # Re-timing a re-timed trajectory composes the time maps: reverse of [2, 2.5, 3] etc.
    base = Trajectory(np.tile(np.eye(4), (3, 1, 1)), time=[2.0, 3.0, 4.0])
    np.testing.assert_array_equal(retime_slow(base, 2).time, [2.0, 2.5, 3.0, 3.5, 4.0])
    np.testing.assert_array_equal(retime_reverse(base).time, [4.0, 3.0, 2.0])


def test_make_trajectory_builds_presets_for_the_retimed_count():
    tr = make_trajectory("arcball:left|slow:2", 49, K, 64, 48)
    assert len(tr) == 97 and tr.name == "arcball-left-30-slow-2"
    np.testing.assert_array_equal(tr.c2w, arcball("left", 97).c2w)  # built for 97 frames: peak exact
    np.testing.assert_array_equal(tr.time, np.arange(97) / 2)
    bullet = make_trajectory("arcball:left|freeze:24", 49, K, 64, 48)
    np.testing.assert_array_equal(bullet.c2w, arcball("left", 49).c2w)
    np.testing.assert_array_equal(bullet.time, np.full(49, 24.0))
    rev = make_trajectory("move:pan-left:20|reverse", 9, K, 64, 48)
    np.testing.assert_array_equal(rev.time, np.arange(9)[::-1].astype(float))
    assert Rotation.from_matrix(rev.c2w[-1, :3, :3]).magnitude() == pytest.approx(math.radians(20))


def test_make_trajectory_retimes_files(tmp_path):
    path = tmp_path / "orbit.json"
    save_trajectory(orbit("left", 9, 40.0), path)
    tr = make_trajectory(f"{path}|slow:2", 9, K, 64, 48)
    assert len(tr) == 17 and tr.name == "orbit-left-40-slow-2"
    np.testing.assert_array_equal(tr.time, np.arange(17) / 2)
    path2 = tmp_path / "timed.json"
    save_trajectory(Trajectory(np.tile(np.eye(4), (3, 1, 1)), time=[1.0, 2.0, 3.0], name="timed"), path2)
    np.testing.assert_array_equal(make_trajectory(f"{path2}|reverse", 9, K, 64, 48).time, [3.0, 2.0, 1.0])
    np.testing.assert_array_equal(make_trajectory(f"{path2}|slow:2", 9, K, 64, 48).time, [1, 1.5, 2, 2.5, 3])


@pytest.mark.parametrize(
    "spec, message",
    [
        ("static|freeze:60", "T must lie within the clip [0, 48]"),
        ("static|freeze:-1", "T must lie within the clip"),
        ("static|slow:0", "FACTOR must be positive"),
        ("static|slow:x", "FACTOR must be a number, got 'x'"),
        ("static|freeze", "unknown re-timing 'freeze'"),
        ("static|rewind", "unknown re-timing 'rewind'; expected one of freeze:T, slow:FACTOR, reverse"),
        ("static|reverse:2", "unknown re-timing 'reverse:2'"),
        ("|slow:2", "no camera before '|'"),
    ],
)
def test_retime_errors(spec, message):
    with pytest.raises(InputError) as e:
        make_trajectory(spec, 49, K, 64, 48)
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_describe_retime_kinds():
    assert describe_retime(None) == "none"
    assert describe_retime(np.full(5, 3.0)) == "freeze (bullet time) at source time 3"
    assert describe_retime(np.arange(9) / 2) == "slow motion ×2"
    assert describe_retime(np.arange(5)[::-1].astype(float)) == "reverse"
    assert describe_retime(np.arange(9)[::-1] / 2) == "reverse, slow motion ×2"
    assert describe_retime(np.arange(0, 9, 2.0)) == "fast ×2"
    assert describe_retime(np.array([0.0, 3.0, 1.0])) == "custom"


def test_describe_trajectory_text():
    text = describe_trajectory(make_trajectory("move:zoom:2|slow:2", 5, K, 64, 48), K, 64, 48)
    lines = text.splitlines()
    assert lines[0].startswith("move-zoom2-slow-2: 9 frames, mode relative")
    assert "fx 55.43 … 110.9 px" in lines[1] and "principal point (32, 24)" in lines[1]
    assert "horizontal" in lines[2]
    assert lines[3] == "  re-timing: slow motion ×2; source time 0 → 4"
    frozen = describe_trajectory(make_trajectory("arcball:left|freeze:2", 5, K, 64, 48))
    assert "re-timing: freeze (bullet time) at source time 2; source time 2 → 2" in frozen
    assert "K: the source camera's (not stored)" in frozen and "up to 30° turned" in frozen


def test_preview_shows_retiming(tmp_path):
    trajs = [make_trajectory(s, 9, K, 64, 48) for s in ("arcball:left|freeze:4", "static|slow:2|reverse")]
    out = tmp_path / "p.png"
    preview_trajectory(trajs, out, K=K, width=64, height=48)
    assert out.stat().st_size > 1000


@pytest.mark.parametrize("retime", ["freeze:3", "slow:2", "reverse", "slow:2|reverse"])
def test_render_shows_the_asked_source_frames(retime):
    # Frame t of the clip is a flat grey of level 20·t + 10: the rendered frame i must show source time
    # time[i] — a depth field blends the two frames around a fractional time (same depth: same surface).
    N, Hh, Ww = 6, 8, 10
    frames = np.stack([np.full((Hh, Ww, 3), 20 * t + 10, np.uint8) for t in range(N)])
    field = from_depth(frames, np.full((N, Hh, Ww), 2.0, np.float32), default_K(Ww, Hh))
    traj = make_trajectory(f"static|{retime}", N, default_K(Ww, Hh), Ww, Hh)
    video = render_field(field, traj)
    shown = (video.rgb[:, Hh // 2, Ww // 2, 0] * 255 - 10) / 20
    np.testing.assert_allclose(shown, traj.time, atol=0.05)

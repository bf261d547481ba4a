"""The look-through cache and idle pre-rendering (gsdit.view.frames, ViewerApp's worker)."""

import time

import numpy as np
import pytest
from view.fixtures import T

from gsdit.field import render_field
from gsdit.pipeline.options import ClipOptions
from gsdit.view.frames import FrameCache, frame_key, prefetch_order
from gsdit.view.sources import load_view_source


def test_prefetch_order_visits_every_other_frame_nearest_first():
    for t, n in [(0, 1), (0, 5), (4, 5), (2, 7), (10, 48)]:
        order = prefetch_order(t, n)
        assert sorted(order) == [f for f in range(n) if f != t]
        dist = [abs(f - t) for f in order]
        assert dist == sorted(dist)
    assert prefetch_order(3, 7)[:4] == [4, 2, 5, 1]


def test_cache_keeps_the_most_recent_frames_within_its_bound():
    img = np.zeros((4, 5, 3), np.uint8)  # 60 bytes
    cache = FrameCache(max_bytes=3 * img.nbytes)
    keys = [frame_key(np.eye(4), np.eye(3), float(t)) for t in range(5)]
    assert len(set(keys)) == 5
    for i, k in enumerate(keys[:3]):
        cache.put(k, img + i)
    assert cache.get(keys[0])[0, 0, 0] == 0  # keys[0] is now the most recent
    cache.put(keys[3], img + 3)  # drops the least recent: keys[1]
    assert keys[1] not in cache and keys[0] in cache and keys[2] in cache and keys[3] in cache
    assert cache.nbytes == 3 * img.nbytes and len(cache) == 3
    cached = cache.get(keys[3])
    with pytest.raises(ValueError):
        cached[0, 0, 0] = 9  # shared frames are read-only
    assert FrameCache(0).get(keys[0]) is None
    nothing = FrameCache(0)
    nothing.put(keys[0], img)
    assert len(nothing) == 0
    with pytest.raises(ValueError):
        FrameCache(-1)


def test_key_is_the_render_inputs():
    a = frame_key(np.eye(4), np.eye(3), 2.0)
    moved = np.eye(4)
    moved[0, 3] = 1e-9
    assert frame_key(moved, np.eye(3), 2.0) != a
    assert frame_key(np.eye(4), 2 * np.eye(3), 2.0) != a
    assert frame_key(np.eye(4), np.eye(3), 2.5) != a
    assert frame_key(np.eye(4).astype(np.float32), np.eye(3), 2) == a


def _wait(cond, seconds=30.0):
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > seconds:
            return False
        time.sleep(0.02)
    return True


def test_idle_time_prerenders_the_selected_camera_exactly(rendered, start_app):
    app = start_app(load_view_source(ClipOptions(video=rendered)))
    name = "arcball-left-30"
    app.select_camera(name)
    app.set_time(2)
    keys = [app._one_frame(name, t)[0] for t in range(T)]
    assert _wait(lambda: all(k in app.cache for k in keys)), "idle time did not pre-render every frame"
    full = render_field(app.source.field, app.source.cameras[name]).rgb_uint8()
    for t, k in enumerate(keys):  # what the cache serves is the render, bit for bit
        np.testing.assert_array_equal(app.cache.get(k), full[t])
        np.testing.assert_array_equal(app.look_through(t=t), full[t])


def test_no_prefetch_and_no_cache(rendered, start_app):
    src = load_view_source(ClipOptions(video=rendered))
    app = start_app(src, prefetch=False)
    app.select_camera("zoom-1.5")
    app.set_time(1)
    time.sleep(1.0)
    cached = [app._one_frame("zoom-1.5", t)[0] in app.cache for t in range(T)]
    assert not any(cached[2:])  # only what was asked for: frame 0 (the camera chosen) and frame 1
    bare = start_app(src, cache_mb=0)
    got = bare.look_through(t=3, camera="zoom-1.5")
    assert len(bare.cache) == 0 and not bare.prefetch
    np.testing.assert_array_equal(got, render_field(src.field, src.cameras["zoom-1.5"]).rgb_uint8()[3])


def test_a_moved_viewer_camera_is_a_new_frame(rendered, start_app):
    app = start_app(load_view_source(ClipOptions(video=rendered)), prefetch=False)
    before = app.look_through(t=1, camera="viewer")
    c2w = app.viewer_c2w.copy()
    c2w[0, 3] += 0.05
    app.set_viewer_camera(c2w)
    after = app.look_through(t=1, camera="viewer")
    assert np.abs(after.astype(int) - before.astype(int)).max() > 0


def test_prefetch_queues_only_what_fits_beside_the_current_frame(rendered, start_app):
    app = start_app(load_view_source(ClipOptions(video=rendered)), prefetch=False)
    name = "arcball-left-30"
    nbytes = app.look_through(t=0, camera=name).nbytes
    app.cache = FrameCache(max_bytes=3 * nbytes)  # the current frame and two more
    app.prefetch = True
    app.select_camera(name)
    app.set_time(3)
    near = [app._one_frame(name, t)[0] for t in (3, 4, 2)]
    assert _wait(lambda: all(k in app.cache for k in near)), "the nearest frames were not pre-rendered"
    time.sleep(0.5)
    assert len(app.cache) == 3 and all(k in app.cache for k in near)  # none of them pushed out


def test_a_failing_render_does_not_stop_the_page(rendered, start_app):
    app = start_app(load_view_source(ClipOptions(video=rendered)), prefetch=False)
    real = app._look
    calls = {"n": 0}

    def flaky(key, one):
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("rasterizer broke")
        return real(key, one)

    app._look = flaky
    app.select_camera("zoom-1.5")
    assert _wait(lambda: "rasterizer broke" in app.gui_status.value), app.gui_status.value
    app.set_time(2)  # the worker is still alive: the next request is served
    key = app._one_frame("zoom-1.5", 2)[0]
    assert _wait(lambda: key in app.cache)

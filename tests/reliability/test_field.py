"""Reliability of the pseudo 4D Gaussian field (``gsdit.field``): builder options, tracks, field.npz.

API cases expect one :class:`InputError` naming the bad input; CLI cases (``gsdit render``) expect one
``error:`` line, exit code 2 and an unchanged file tree (``harness.assert_refused``).
"""

from __future__ import annotations

import numpy as np
import pytest
from harness import assert_refused

from gsdit.errors import InputError
from gsdit.field import PseudoGaussianField, from_depth, from_reference_frame, from_tracks, load_field
from gsdit.field.field import save_field
from gsdit.io.video import write_video
from gsdit.tracking import Tracks, save_tracks

T, H, W = 3, 16, 24
K = np.array([[20.0, 0.0, W / 2], [0.0, 20.0, H / 2], [0.0, 0.0, 1.0]])


def _frames() -> np.ndarray:
    return np.random.default_rng(0).integers(0, 256, (T, H, W, 3), dtype=np.uint8)


def _depth() -> np.ndarray:
    return np.full((T, H, W), 2.0, np.float32)


def _tracks(**change) -> Tracks:
    gx, gy = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    arrays = dict(
        xy=np.broadcast_to(np.stack([gx, gy], -1), (T, H, W, 2)).astype(np.float32).copy(),
        depth=_depth(),
        visible=np.ones((T, H, W), bool),
    )
    arrays.update(change)
    return Tracks(**arrays, query_frame=0, K=K)


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A 3-frame 24x16 video with a constant depth .npy, in a folder of its own."""
    d = tmp_path_factory.mktemp("field-clip")
    write_video(d / "clip.mp4", _frames().astype(np.float32) / 255.0, fps=8, crf=10)
    np.save(d / "depth.npy", _depth())
    return d


def _render(clip, out, *extra):
    return ["render", clip / "clip.mp4", "--depth", clip / "depth.npy", "-t", "static", "--out", out, *extra]


# ----------------------------------------------------------------------------------------------------
# Builder options
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("opacity", [float("nan"), -1.0, 0.0, 1.5, float("inf")])
def test_options_bad_opacity_from_depth(opacity):
    """opacity NaN, negative, zero or above 1 (defect before: rendered black or nothing)."""
    with pytest.raises(InputError, match="opacity"):
        from_depth(_frames(), _depth(), K, opacity=opacity)


@pytest.mark.parametrize("builder", ["tracks", "reference"])
def test_options_bad_opacity_other_builders(builder):
    """opacity NaN in from_tracks and from_reference_frame (defect before: a black render)."""
    with pytest.raises(InputError, match="opacity"):
        if builder == "tracks":
            from_tracks(_tracks(), _frames(), opacity=float("nan"))
        else:
            from_reference_frame(_frames(), _depth(), K, opacity=float("nan"))


def test_options_infinite_scale_px():
    """scale_px = inf (defect before: infinite Gaussians)."""
    with pytest.raises(InputError, match="scale_px"):
        from_depth(_frames(), _depth(), K, scale_px=float("inf"))


@pytest.mark.parametrize("scale_px", [float("nan"), 0.0, -1.0])
def test_options_non_positive_scale_px(scale_px):
    """scale_px NaN, zero or negative (clean before)."""
    with pytest.raises(InputError, match="scale_px"):
        from_depth(_frames(), _depth(), K, scale_px=scale_px)


@pytest.mark.parametrize("value", ["nan", "-1"])
def test_options_cli_bad_opacity(clip, tmp_path, capsys, value):
    """gsdit render --opacity nan / -1 (clean before: the CLI checks it; the builders now do too)."""
    assert_refused(_render(clip, tmp_path / "out", "--opacity", value), tmp_path, capsys, "--opacity")


def test_options_cli_infinite_scale_px(clip, tmp_path, capsys):
    """gsdit render --scale-px inf (defect before: rendered)."""
    assert_refused(_render(clip, tmp_path / "out", "--scale-px", "inf"), tmp_path, capsys, "--scale-px")


def test_options_non_finite_c2w():
    """from_reference_frame with NaN poses (defect before: a NaN field)."""
    c2w = np.broadcast_to(np.eye(4), (T, 4, 4)).copy()
    c2w[1, 0, 3] = np.nan
    with pytest.raises(InputError, match="c2w"):
        from_reference_frame(_frames(), _depth(), K, c2w)


def test_options_wrong_depth_shape():
    """Depth of another size than the frames (clean before)."""
    with pytest.raises(InputError, match="depth"):
        from_depth(_frames(), np.ones((T, H, W + 1), np.float32), K)


# ----------------------------------------------------------------------------------------------------
# Tracks
# ----------------------------------------------------------------------------------------------------
def test_tracks_negative_depth():
    """Tracks with negative depth (defect before: those points silently vanished)."""
    depth = _depth()
    depth[1, 2, 3] = -1.0
    with pytest.raises(InputError, match="tracks depth"):
        from_tracks(_tracks(depth=depth), _frames())


def test_tracks_non_finite_xy():
    """Tracks with NaN positions (defect before: those points silently vanished)."""
    xy = _tracks().xy
    xy[2, 0, 0] = np.nan
    with pytest.raises(InputError, match="tracks xy"):
        from_tracks(_tracks(xy=xy), _frames())


def test_tracks_non_finite_depth():
    """Tracks with infinite depth (defect before: those points silently vanished)."""
    depth = _depth()
    depth[0, 0, 0] = np.inf
    with pytest.raises(InputError, match="tracks depth"):
        from_tracks(_tracks(depth=depth), _frames())


def test_tracks_no_positive_depth():
    """Tracks whose depth is 0 everywhere (defect before: an empty field, a blank render)."""
    with pytest.raises(InputError, match="no positive"):
        from_tracks(_tracks(depth=np.zeros((T, H, W), np.float32)), _frames())


def test_tracks_cli_negative_depth(clip, tmp_path, capsys):
    """gsdit render --field-from tracks with a tracks.npz of negative depth (defect before: rendered
    nothing where the depth was negative)."""
    bad = tmp_path / "bad.npz"
    save_tracks(_tracks(depth=-_depth()), bad)
    argv = _render(clip, tmp_path / "out", "--field-from", "tracks", "--tracks", bad)
    assert_refused(argv, tmp_path, capsys, "tracks depth")


def test_tracks_cli_object_array(clip, tmp_path, capsys):
    """A tracks.npz holding an object (pickled) array is not unpickled (clean before)."""
    evil = tmp_path / "evil.npz"
    np.savez(evil, xy=np.array([{"a": 1}], dtype=object), depth=_depth(), visible=np.ones((T, H, W), bool))
    argv = _render(clip, tmp_path / "out", "--field-from", "tracks", "--tracks", evil)
    assert_refused(argv, tmp_path, capsys, "evil.npz")


def test_tracks_cli_missing_key(clip, tmp_path, capsys):
    """A tracks.npz without its depth array (clean before)."""
    bad = tmp_path / "bad.npz"
    np.savez(bad, xy=np.zeros((T, H, W, 2), np.float32), visible=np.ones((T, H, W), bool))
    argv = _render(clip, tmp_path / "out", "--field-from", "tracks", "--tracks", bad)
    assert_refused(argv, tmp_path, capsys, "bad.npz", "depth")


# ----------------------------------------------------------------------------------------------------
# field.npz
# ----------------------------------------------------------------------------------------------------
def _field() -> PseudoGaussianField:
    return from_depth(_frames(), _depth(), K)


def _write_field(path, **change) -> None:
    f = _field()
    arrays = dict(
        positions=f.positions, colors=f.colors, scales=f.scales, opacities=f.opacities, K=f.K,
        image_size=np.asarray(f.image_size, np.int64), source=np.asarray(f.source), alive=f.alive,
    )  # fmt: skip
    arrays.update(change)
    np.savez(path, **arrays)


@pytest.mark.parametrize("key", ["positions", "colors", "scales"])
def test_fieldnpz_non_finite_values(tmp_path, key):
    """field.npz with NaN positions, colours or scales (defect before: loaded, rendered holes)."""
    f = _field()
    a = np.array(getattr(f, key), copy=True)
    a.reshape(-1)[5] = np.nan
    _write_field(tmp_path / "field.npz", **{key: a})
    with pytest.raises(InputError, match=f"field.npz: field {key}"):
        load_field(tmp_path / "field.npz")


@pytest.mark.parametrize("value", [5.0, 0.0, -1.0])
def test_fieldnpz_opacity_out_of_range(tmp_path, value):
    """field.npz with opacities outside (0, 1] (defect before: loaded, drawn black or not at all)."""
    _write_field(tmp_path / "field.npz", opacities=np.full(H * W, value, np.float32))
    with pytest.raises(InputError, match="opacities"):
        load_field(tmp_path / "field.npz")


@pytest.mark.parametrize("value", [0.0, -0.01])
def test_fieldnpz_non_positive_scales(tmp_path, value):
    """field.npz with scales <= 0 (defect before: loaded)."""
    _write_field(tmp_path / "field.npz", scales=np.full(H * W, value, np.float32))
    with pytest.raises(InputError, match="scales"):
        load_field(tmp_path / "field.npz")


def test_fieldnpz_object_array(tmp_path):
    """A field.npz holding an object array is not unpickled (clean before)."""
    _write_field(tmp_path / "field.npz", positions=np.array([{"a": 1}], dtype=object))
    with pytest.raises(InputError, match="field.npz"):
        load_field(tmp_path / "field.npz")


def test_fieldnpz_round_trip_still_loads(tmp_path):
    """A field written by save_field loads back (clean before): exactly in the DESIGN.md layout, within the
    compact file's tolerance (0.05 % of depth) by default."""
    save_field(_field(), tmp_path / "field.npz", compact=False)
    np.testing.assert_array_equal(load_field(tmp_path / "field.npz").positions, _field().positions)
    save_field(_field(), tmp_path / "field.npz")
    g = load_field(tmp_path / "field.npz")
    np.testing.assert_allclose(g.positions, _field().positions, rtol=5e-4, atol=1e-6)
    np.testing.assert_array_equal(g.alive, _field().alive)


# ----------------------------------------------------------------------------------------------------
# Compact field.npz (gsdit.field.storage)
# ----------------------------------------------------------------------------------------------------
def _compact_arrays(tmp_path) -> dict:
    """The arrays of a compact file of a track field that moves (so it has a displacement array)."""
    tracks = _tracks()
    xy = tracks.xy.copy()
    xy[1:] += 2.5
    save_field(from_tracks(_tracks(xy=xy), _frames()), tmp_path / "good.npz")
    with np.load(tmp_path / "good.npz") as z:
        return {k: z[k] for k in z.files}


def _corrupt(arrays: dict, case: str) -> dict:
    a = dict(arrays)
    M = a["w"].shape[0]
    if case == "version":
        a["version"] = np.asarray(3)
    elif case == "format":
        a["format"] = np.asarray("other-field")
    elif case == "truncated w":
        a["w"] = a["w"][: M // 2]
    elif case == "truncated disp":
        a["disp"] = a["disp"][:-1]
    elif case == "alive bits":
        a["alive_bits"] = a["alive_bits"][:-3]
    elif case == "alive count":
        a["alive_bits"] = a["alive_bits"].copy()
        a["alive_bits"][0] = 0  # fewer alive entries than w and disp hold
    elif case == "negative shape":
        a["shape"] = np.asarray([-T, H * W])
    elif case == "oversized shape":
        a["shape"] = np.asarray([T, 10**9])
    elif case == "negative exact_index":
        a["exact_index"] = np.asarray([-1])
        a["exact_positions"] = np.zeros((1, 3), np.float32)
    elif case == "oversized exact_index":
        a["exact_index"] = np.asarray([M])
        a["exact_positions"] = np.zeros((1, 3), np.float32)
    elif case == "exact_positions length":
        a["exact_positions"] = np.zeros((4, 3), np.float32)
    elif case == "negative reference":
        a["reference"] = np.full(H * W, -2, np.int16)
    elif case == "negative depth":
        a["w"] = -a["w"]
    elif case == "colors length":
        a["colors"] = a["colors"][:-1]
    elif case == "object colors":
        a["colors"] = np.array([{"a": 1}], dtype=object)
    return a


@pytest.mark.parametrize(
    "case, message",
    [
        ("version", "version 3"),
        ("format", "not a gsdit-field"),
        ("truncated w", "field w"),
        ("truncated disp", "field disp"),
        ("alive bits", "alive_bits"),
        ("alive count", "field w"),
        ("negative shape", "shape"),
        ("oversized shape", "alive_bits"),
        ("negative exact_index", "exact_index"),
        ("oversized exact_index", "exact_index"),
        ("exact_positions length", "exact_positions"),
        ("negative reference", "reference"),
        ("negative depth", "depths"),
        ("colors length", "colors"),
        ("object colors", "field.npz"),
    ],
)
def test_compact_fieldnpz_corrupt(tmp_path, case, message):
    """A compact field.npz of another version, with arrays shorter than the packed alive count says, or
    with negative/oversized values (new format): one InputError naming the file."""
    path = tmp_path / "field.npz"
    np.savez(path, **_corrupt(_compact_arrays(tmp_path), case))
    with pytest.raises(InputError, match=message) as e:
        load_field(path)
    assert str(e.value).startswith(f"{path}: ")


def test_compact_fieldnpz_truncated_file(tmp_path):
    """A compact field.npz cut short (an interrupted copy): InputError naming it (new format)."""
    path = tmp_path / "field.npz"
    _compact_arrays(tmp_path)
    data = (tmp_path / "good.npz").read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="field.npz"):
        load_field(path)

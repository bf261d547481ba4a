"""Adaptive sizing (gsdit.field.sizing) and the renderer's sizing modes (gsdit.field.render)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from gsdit.camera import Trajectory
from gsdit.errors import InputError
from gsdit.field import from_depth, render_field
from gsdit.field.render import normalise_coverage
from gsdit.field.sizing import KAPPA, RENDER_EPS2D, SHARP_PX, adaptive_scales

H, W, F = 32, 48, 40.0
K = np.array([[F, 0, W / 2], [0, F, H / 2], [0, 0, 1.0]])


def _texture(x: np.ndarray, y: np.ndarray) -> np.ndarray:  # smooth colours, periods of ~20 px
    return np.stack(
        [
            0.5 + 0.3 * np.sin(x / 3.1) * np.cos(y / 4.3),
            0.5 + 0.3 * np.cos((x + y) / 3.7),
            0.5 + 0.25 * np.sin(y / 2.9),
        ],
        -1,
    ).astype(np.float32)


def _plane():
    ii, jj = np.mgrid[0:H, 0:W]
    img = _texture(jj + 0.5, ii + 0.5)
    return img, from_depth(img[None], np.full((1, H, W), 2.0, np.float32), K)


def psnr(a, b) -> float:
    return float(10 * np.log10(1.0 / np.mean((np.asarray(a, np.float64) - b) ** 2)))


def test_adaptive_scales_follow_the_formula():
    rng = np.random.default_rng(0)
    z = rng.uniform(0.5, 5.0, 200)
    foot = rng.uniform(0.001, 0.05, 200)
    f_out = 60.0
    got = adaptive_scales(foot, z, f_out).astype(np.float64)
    m = np.maximum(foot * f_out / z, 1.0)  # output pixels per source pixel, floored at 1
    s = np.sqrt(np.maximum(SHARP_PX**2, (KAPPA * m) ** 2 - RENDER_EPS2D))
    np.testing.assert_allclose(got, s * z / f_out, rtol=1e-5)
    assert (m > 1).any() and (foot * f_out / z < 1).any()  # both sides of the floor were exercised


def test_adaptive_total_size_is_0_4_px_at_the_source_and_grows_with_magnification():
    f_out, z = 50.0, np.array([2.0])

    def total_px(m: float) -> float:  # the drawn screen standard deviation, dilation included
        s = adaptive_scales(np.array([m * z[0] / f_out]), z, f_out)[0] * f_out / z[0]
        return float(np.sqrt(s**2 + RENDER_EPS2D))

    assert total_px(1.0) == pytest.approx(0.4, rel=1e-5)
    assert total_px(0.5) == pytest.approx(total_px(1.0), rel=1e-6)  # below m = 1: the floor
    assert total_px(0.1) == pytest.approx(total_px(1.0), rel=1e-6)
    assert total_px(1.5) == pytest.approx(0.6, rel=1e-5)  # zoom 1.5
    assert total_px(3.0) == pytest.approx(1.2, rel=1e-5)
    # a dilation bigger than the wanted total: the Gaussian keeps its SHARP_PX floor
    s = adaptive_scales(np.array([z[0] / f_out]), z, f_out, eps2d=0.3)[0] * f_out / z[0]
    assert s == pytest.approx(SHARP_PX, rel=1e-5)
    # behind the near plane the depth is clamped, not divided by 0
    assert np.all(np.isfinite(adaptive_scales(np.array([0.01, 0.01]), np.array([0.0, -1.0]), f_out)))


def test_adaptive_reproduces_the_source_view_and_fixed_is_blurrier():
    img, fld = _plane()
    traj = Trajectory(np.eye(4)[None])
    adaptive = render_field(fld, traj)  # sizing="adaptive" is the default
    fixed = render_field(fld, traj, sizing="fixed")
    assert psnr(adaptive.rgb[0], img) >= 40.0
    assert psnr(fixed.rgb[0], img) < psnr(adaptive.rgb[0], img) - 10.0
    assert (adaptive.alpha[0] >= 0.5).all()


def test_adaptive_zoom_matches_the_magnified_input():
    img, fld = _plane()
    Kz = K.copy()
    Kz[0, 0] *= 1.5
    Kz[1, 1] *= 1.5
    out = render_field(fld, Trajectory(np.eye(4)[None], K=Kz))
    ii, jj = np.mgrid[0:H, 0:W].astype(np.float32)
    # output pixel centre (x, y) sees source point (x - cx) / 1.5 + cx; -0.5: cv2's pixel-index convention
    xs = (jj + 0.5 - K[0, 2]) / 1.5 + K[0, 2] - 0.5
    ys = (ii + 0.5 - K[1, 2]) / 1.5 + K[1, 2] - 0.5
    magnified = cv2.remap(img, xs.astype(np.float32), ys.astype(np.float32), cv2.INTER_LINEAR)
    assert psnr(out.rgb[0], magnified) >= 27.0
    assert (out.alpha[0] >= 0.5).mean() == 1.0


def test_normalise_coverage_formula():
    rng = np.random.default_rng(1)
    alpha = rng.uniform(0, 1, (6, 7)).astype(np.float32)
    alpha[0, 0], alpha[0, 1] = 0.0, 1.0
    colour = rng.uniform(0, 1, (6, 7, 3)).astype(np.float32)
    bg = np.array([0.1, 0.6, 0.3], np.float32)
    rgb = alpha[..., None] * colour + (1 - alpha[..., None]) * bg  # a composite of one colour over bg
    got = normalise_coverage(rgb, alpha, bg)
    k = np.minimum(1.0, alpha / 0.5)[..., None]
    want = np.clip(colour * k + bg * (1 - k), 0, 1)
    want[0, 0] = bg  # nothing drawn: the background
    np.testing.assert_allclose(got, want, atol=1e-5)
    high = alpha >= 0.5
    np.testing.assert_allclose(got[high], colour[high], atol=1e-5)  # covered: the colour itself


@pytest.mark.parametrize("bad", ["nope", "Adaptive", "", None])
def test_bad_sizing_is_an_input_error(bad):
    _, fld = _plane()
    with pytest.raises(InputError, match="sizing"):
        render_field(fld, Trajectory(np.eye(4)[None]), sizing=bad)

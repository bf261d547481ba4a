"""PSNR / SSIM / LPIPS: hand-derived values, scikit-image agreement, and LPIPS' unavailable path."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from gsdit.errors import InputError
from gsdit.eval.image import LPIPS_BACKBONE_FILES, LPIPSUnavailable, lpips_distance, psnr, ssim, ssim_map

C1, C2 = 0.01**2, 0.03**2


def test_psnr_hand_values():
    a = np.zeros((8, 9, 3))
    assert psnr(a, a + 0.1) == pytest.approx(20.0)  # MSE 0.01 -> 10 log10(1 / 0.01)
    assert psnr(a, a) == np.inf
    assert psnr(a * 255, a * 255 + 25.5, data_range=255.0) == pytest.approx(20.0)
    # Masked: 0.1 off inside the mask, 0.5 off outside -> only the inside counts.
    b = a + 0.5
    mask = np.zeros((8, 9), bool)
    mask[2:5, 3:7] = True
    b[mask] = 0.1
    assert psnr(a, b, mask=mask) == pytest.approx(20.0)
    # Unmasked: MSE = (12·0.01 + 60·0.25) / 72 over pixels (× channels, equal weight).
    assert psnr(a, b) == pytest.approx(10 * np.log10(72 / (12 * 0.01 + 60 * 0.25)))
    assert np.isnan(psnr(a, b, mask=np.zeros((8, 9), bool)))


def test_ssim_of_constant_images_hand_value():
    # Constant images: μx = 0.5, μy = 0.6, σ = 0 everywhere -> S = (2·0.3 + C1)·C2 / ((0.25 + 0.36 + C1)·C2).
    a = np.full((16, 20, 3), 0.5)
    want = (0.6 + C1) / (0.61 + C1)
    assert ssim(a, a + 0.1) == pytest.approx(want, rel=1e-12)
    assert ssim(a, a) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(ssim_map(a, a + 0.1), want, rtol=1e-12)


def test_masked_ssim():
    rng = np.random.default_rng(0)
    a = rng.uniform(size=(32, 40, 3))
    b = a.copy()
    b[:, 20:] = rng.uniform(size=(32, 20, 3))  # right half differs
    # Windows of radius 5 centred at columns < 15 see only identical pixels -> S = 1 there.
    mask = np.zeros((32, 40), bool)
    mask[:, :15] = True
    assert ssim(a, b, mask=mask) == pytest.approx(1.0, abs=1e-12)
    assert ssim(a, b) < 0.9
    # An all-true mask reproduces the unmasked value (both average the cropped interior).
    assert ssim(a, b, mask=np.ones((32, 40), bool)) == pytest.approx(ssim(a, b), abs=1e-15)
    # A mask inside the 5-px border strip only has no interior pixel -> NaN.
    border = np.zeros((32, 40), bool)
    border[:5] = True
    assert np.isnan(ssim(a, b, mask=border))


def test_ssim_matches_scikit_image():
    if importlib.util.find_spec("skimage") is None:
        pytest.skip("scikit-image is not installed")
    from skimage.metrics import structural_similarity

    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[0:37, 0:53] / 40.0
    smooth = np.stack([np.sin(3 * xx + yy), np.cos(2 * yy), xx * yy], -1) * 0.5 + 0.5
    cases = [
        (rng.uniform(size=(24, 31, 3)), rng.uniform(size=(24, 31, 3))),
        (smooth, np.clip(smooth + rng.normal(0, 0.05, smooth.shape), 0, 1)),
        (smooth, smooth**1.5),
    ]
    for a, b in cases:
        ref = structural_similarity(
            a,
            b,
            gaussian_weights=True,
            sigma=1.5,
            use_sample_covariance=False,
            data_range=1.0,
            channel_axis=-1,
        )
        assert ssim(a, b) == pytest.approx(ref, abs=1e-12)
    g = smooth[..., 0]
    ref = structural_similarity(
        g, g**2, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1.0
    )
    assert ssim(g, g**2) == pytest.approx(ref, abs=1e-12)


def test_torch_inputs_and_bad_shapes():
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(2)
    a, b = rng.uniform(size=(2, 16, 16, 3)).astype(np.float32)
    assert ssim(torch.from_numpy(a), torch.from_numpy(b)) == pytest.approx(ssim(a, b), abs=1e-12)
    assert psnr(torch.from_numpy(a), b) == pytest.approx(psnr(a, b), abs=1e-12)
    with pytest.raises(InputError, match="same shape"):
        psnr(a, b[:8])
    with pytest.raises(InputError, match="mask"):
        psnr(a, b, mask=np.ones((4, 4), bool))
    with pytest.raises(InputError, match="at least 11"):
        ssim(a[:10], b[:10])


def test_lpips_unavailable_names_where_it_looked(tmp_path):
    img = np.zeros((32, 32, 3))
    with pytest.raises(LPIPSUnavailable, match="LPIPS unavailable: no weights at") as err:
        lpips_distance(img, img, weights_dir=tmp_path)
    assert str(tmp_path / LPIPS_BACKBONE_FILES["alex"]) in str(err.value)
    assert isinstance(err.value, RuntimeError)
    with pytest.raises(InputError, match="net"):
        lpips_distance(img, img, net="resnet")


def test_lpips_without_the_package(tmp_path):
    if importlib.util.find_spec("lpips") is not None:
        pytest.skip("lpips is installed here")
    (tmp_path / LPIPS_BACKBONE_FILES["vgg"]).write_bytes(b"not really weights")
    img = np.zeros((32, 32, 3))
    with pytest.raises(LPIPSUnavailable, match="lpips package"):
        lpips_distance(img, img, net="vgg", weights_dir=tmp_path)


def test_lpips_default_location_when_unavailable():
    # Whatever this machine has, the call either computes a real distance or says why not.
    if importlib.util.find_spec("lpips") is not None:
        pytest.skip("lpips is installed here; the real-weights path is not exercised by this suite")
    img = np.zeros((32, 32, 3))
    with pytest.raises(LPIPSUnavailable, match="LPIPS unavailable"):
        lpips_distance(img, img)

"""keep_covered: the guidance where the field covers the pixel, GS-DiT's frames in the holes."""

import numpy as np
import pytest

from gsdit.dit.composite import covered_weight, keep_covered
from gsdit.errors import InputError


def _videos(T=3, H=20, W=24):
    rng = np.random.default_rng(0)
    gen = rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8)
    guide = rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8)
    covered = np.ones((T, H, W), bool)
    covered[:, 6:14, 8:16] = False  # one 8x8 hole
    return gen, guide, covered


def test_deep_inside_each_region_the_pixels_come_from_one_source():
    gen, guide, covered = _videos()
    out = keep_covered(gen, guide, covered, feather=1)
    # 2 px or more from the hole border: the guidance; inside the hole and 1 px out of it: GS-DiT
    assert np.array_equal(out[:, :3], guide[:, :3])
    assert np.array_equal(out[:, 16:], guide[:, 16:])
    assert np.array_equal(out[:, 6:14, 8:16], gen[:, 6:14, 8:16])
    # the border band is a blend of the two, pixel by pixel between them
    band = out[:, 5, 10].astype(int)
    lo = np.minimum(gen[:, 5, 10], guide[:, 5, 10]).astype(int)
    hi = np.maximum(gen[:, 5, 10], guide[:, 5, 10]).astype(int)
    assert np.all((band >= lo) & (band <= hi))


def test_the_weight_is_one_minus_the_eroded_mask_blurred_by_a_box():
    covered = np.ones((1, 9, 9), bool)
    covered[0, 4, 4] = False
    w = covered_weight(covered, feather=1)[0]
    # erosion by a 3x3 square zeroes the 3x3 around the hole; a 3x3 box mean of that is k/9 at each pixel
    inner = np.ones((9, 9))
    inner[3:6, 3:6] = 0
    expect = np.array(
        [[inner[max(0, i - 1) : i + 2, max(0, j - 1) : j + 2].mean() if 0 < i < 8 and 0 < j < 8 else 1.0
          for j in range(9)] for i in range(9)]
    )  # fmt: skip
    assert np.allclose(w[1:8, 1:8], expect[1:8, 1:8], atol=1e-6)
    assert w[4, 4] == 0.0 and w[0, 0] == 1.0


def test_feather_zero_is_a_hard_paste_and_a_mask_video_is_read_at_128():
    gen, guide, covered = _videos()
    mask_video = np.repeat(np.where(covered, 250, 3).astype(np.uint8)[..., None], 3, axis=-1)
    out = keep_covered(gen, guide, mask_video, feather=0)
    assert np.array_equal(out, np.where(covered[..., None], guide, gen))


@pytest.mark.parametrize(
    "args, needle",
    [
        (
            (np.zeros((2, 8, 8, 3), np.uint8), np.zeros((2, 8, 9, 3), np.uint8), np.ones((2, 8, 8), bool)),
            "must both",
        ),
        (
            (np.zeros((2, 8, 8, 3), np.uint8), np.zeros((2, 8, 8, 3), np.uint8), np.ones((2, 8, 7), bool)),
            "mask",
        ),
    ],
)
def test_shapes_that_disagree_are_refused(args, needle):
    with pytest.raises(InputError, match=needle):
        keep_covered(*args)

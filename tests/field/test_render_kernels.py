"""The compiled helpers of render_field: grid_stretch and rigid_transform against direct NumPy readings."""

import numpy as np

from gsdit.field.render import rigid_transform
from gsdit.field.sizing import SAME_SURFACE, grid_stretch


def _reference(means, K, footprint, index, num_gaussians, image_size):
    """Per Gaussian: the largest output-pixel distance to a drawn left/right/up/down source-grid neighbour
    whose footprint differs by at most SAME_SURFACE (relative); 0 without one."""
    H, W = image_size
    pos = {int(g): i for i, g in enumerate(index)}
    z = means[:, 2]
    front = z > 1e-6
    uv = np.stack([K[0, 0] * means[:, 0] / z + K[0, 2], K[1, 1] * means[:, 1] / z + K[1, 2]], -1)
    uv = uv.astype(np.float32)
    out = np.zeros(len(means), np.float32)
    for i, g in enumerate(index):
        r, y, x = g // (H * W), (g % (H * W)) // W, g % W
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            y2, x2 = y + dy, x + dx
            if not (0 <= y2 < H and 0 <= x2 < W):
                continue
            j = pos.get(int(r * H * W + y2 * W + x2))
            if j is None or not (front[i] and front[j]):
                continue
            fa, fb = footprint[i], footprint[j]
            if abs(fb - fa) > np.float32(SAME_SURFACE) * min(fa, fb):
                continue
            d = np.float32(np.sqrt(np.sum((uv[j] - uv[i]) ** 2, dtype=np.float32)))
            out[i] = max(out[i], d)
    return out


def test_matches_the_definition_with_edges_gaps_and_points_behind():
    rng = np.random.default_rng(3)
    H, W, R = 7, 9, 2
    n = R * H * W
    index = np.sort(rng.choice(n, size=n - 15, replace=False))  # some Gaussians not drawn
    means = np.stack(
        [rng.uniform(-1, 1, len(index)), rng.uniform(-1, 1, len(index)), rng.uniform(1, 3, len(index))], -1
    )
    means = means.astype(np.float32)
    means[:4, 2] = -1.0  # behind the camera
    footprint = rng.uniform(0.01, 0.012, len(index)).astype(np.float32)
    footprint[::7] *= 2.0  # depth edges
    K = np.array([[60.0, 0, 4.5], [0, 55.0, 3.5], [0, 0, 1]])
    got = grid_stretch(means, K, footprint, index, n, (H, W))
    want = _reference(means, K, footprint, index, n, (H, W))
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-5)
    assert (got > 0).sum() > len(index) // 2 and (got == 0).any()


def test_not_a_grid_gives_none():
    means = np.ones((5, 3), np.float32)
    assert grid_stretch(means, np.eye(3), np.ones(5, np.float32), None, 5, (2, 2)) is None


def test_rigid_transform_is_the_float64_product():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(1000, 3)).astype(np.float32)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = q, rng.normal(size=3)
    want = (p.astype(np.float64) @ q.T + T[:3, 3]).astype(np.float32)
    got = rigid_transform(p, T)
    assert got.dtype == np.float32 and got.shape == p.shape
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)

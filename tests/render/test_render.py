"""Tests of gsdit.render: the backends against each other, against an independent float64 brute force,
against closed-form single-Gaussian values, edge cases, input checks and the input/output kinds."""

from __future__ import annotations

import math
import sys
import time
import types

import numpy as np
import pytest
import torch
from paths import DATA

from gsdit.errors import InputError
from gsdit.render import RenderOutput, gsplat_available, rasterize
from gsdit.render.reference import rasterize_reference


# ----------------------------------------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------------------------------------
def random_scene(seed: int, n: int, width: int, height: int, aniso: bool = True, f: float = 60.0) -> dict:
    """Overlapping Gaussians in front of the camera, some partly or fully off-screen, varied opacity."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.8, 5.0, n)
    # Spread the centres 20% beyond the image so that some footprints cross the border.
    u = rng.uniform(-0.2 * width, 1.2 * width, n)
    v = rng.uniform(-0.2 * height, 1.2 * height, n)
    K = np.array([[f, 0, width / 2], [0, f * 1.1, height / 2], [0, 0, 1.0]])
    means = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], 1)
    if aniso:
        scales = rng.uniform(0.3, 4.0, (n, 3)) * z[:, None] / f  # 0.3–4 px per axis, z as deep
    else:
        scales = rng.uniform(0.3, 4.0, n) * z / f
    opacities = rng.uniform(0.0, 1.0, n)
    opacities[rng.random(n) < 0.1] = 1.0  # some fully opaque (α clamps to 0.99)
    opacities[rng.random(n) < 0.05] = 0.0
    colors = rng.uniform(0.0, 1.0, (n, 3))
    f32 = np.float32
    return dict(
        means=means.astype(f32),
        colors=colors.astype(f32),
        opacities=opacities.astype(f32),
        scales=scales.astype(f32),
        K=K,
        width=width,
        height=height,
        background=np.array([0.2, 0.5, 0.7], f32),
    )


def twin(scene: dict, dtype: torch.dtype = torch.float64, **kw) -> tuple[np.ndarray, ...]:
    t = {k: torch.as_tensor(np.asarray(scene[k]), dtype=dtype) for k in ("means", "colors", "opacities")}
    out = rasterize_reference(
        t["means"], t["colors"], t["opacities"],
        torch.as_tensor(scene["scales"], dtype=dtype), torch.as_tensor(scene["K"], dtype=dtype),
        scene["width"], scene["height"], torch.as_tensor(scene["background"], dtype=dtype), **kw,
    )  # fmt: skip
    return tuple(x.numpy() for x in out)


def render(scene: dict, backend: str) -> RenderOutput:
    return rasterize(**scene, backend=backend)


def assert_render_close(out: RenderOutput | tuple, ref: tuple, tol: float) -> None:
    got = (out.rgb, out.alpha, out.depth) if isinstance(out, RenderOutput) else out
    for name, a, b in zip(("rgb", "alpha", "depth"), got, ref, strict=True):
        assert a.shape == b.shape, (name, a.shape, b.shape)
        err = float(np.max(np.abs(np.asarray(a, np.float64) - b))) if a.size else 0.0
        assert err <= tol, f"{name}: max abs difference {err:.3g} > {tol:g}"


def brute_force(scene: dict, tile: int = 16, eps2d: float = 0.3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 3DGS forward pass written out per pixel in float64, independently of the package.

    A Gaussian is evaluated at a pixel iff the pixel's 16×16 tile overlaps the square of half-width
    r = ceil(3·sqrt(λmax(Σ2D))) around the projected mean (the tile rule of the 3DGS CUDA code)."""
    means = scene["means"].astype(np.float64)
    colors, opacities = scene["colors"].astype(np.float64), scene["opacities"].astype(np.float64)
    background = np.asarray(scene["background"], np.float64)
    scales = np.asarray(scene["scales"], np.float64)
    scales = np.repeat(scales[:, None], 3, 1) if scales.ndim == 1 else scales
    fx, fy, cx, cy = scene["K"][0, 0], scene["K"][1, 1], scene["K"][0, 2], scene["K"][1, 2]
    W, H = scene["width"], scene["height"]
    gauss = []
    for k in np.argsort(means[:, 2], kind="stable"):
        x, y, z = means[k]
        if not z > 0.01:
            continue
        J = np.array([[fx / z, 0, -fx * x / z**2], [0, fy / z, -fy * y / z**2]])
        cov = J @ np.diag(scales[k] ** 2) @ J.T + eps2d * np.eye(2)
        r = math.ceil(3 * math.sqrt(np.linalg.eigvalsh(cov).max()))
        mean2d = np.array([fx * x / z + cx, fy * y / z + cy])
        gauss.append((mean2d, np.linalg.inv(cov), r, k, z))
    rgb = np.zeros((H, W, 3))
    alpha = np.zeros((H, W))
    depth = np.zeros((H, W))
    for i in range(H):
        for j in range(W):
            tx, ty = j // tile, i // tile
            T, c, wz, ws = 1.0, np.zeros(3), 0.0, 0.0
            for mean2d, conic, r, k, z in gauss:
                (u, v) = mean2d
                if not (u - r < tile * (tx + 1) and u + r > tile * tx):
                    continue
                if not (v - r < tile * (ty + 1) and v + r > tile * ty):
                    continue
                d = np.array([j + 0.5, i + 0.5]) - mean2d
                a = min(0.99, opacities[k] * math.exp(-0.5 * d @ conic @ d))
                if a < 1 / 255:
                    continue
                if T * (1 - a) < 1e-4:
                    break
                w = a * T
                c += w * colors[k]
                wz += w * z
                ws += w
                T *= 1 - a
            rgb[i, j] = c + T * background
            alpha[i, j] = 1 - T
            depth[i, j] = wz / ws if ws > 0 else 0.0
    return rgb, alpha, depth


def single(
    x: float, y: float, z: float, s: float, o: float, K: np.ndarray, width: int, height: int, **kw
) -> dict:
    f32 = np.float32
    return dict(
        means=np.array([[x, y, z]], f32),
        colors=np.array([kw.get("color", [1.0, 0.5, 0.25])], f32),
        opacities=np.array([o], f32),
        scales=np.array([s], f32),
        K=K,
        width=width,
        height=height,
        background=np.array(kw.get("background", [0.0, 0.0, 0.0]), f32),
    )


def concat(a: dict, b: dict) -> dict:
    out = dict(a)
    for k in ("means", "colors", "opacities", "scales"):
        out[k] = np.concatenate([a[k], b[k]])
    return out


# ----------------------------------------------------------------------------------------------------
# Backends agree
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "seed,n,aniso", [(0, 300, True), (1, 1500, True), (2, 3000, False), (3, 800, False), (4, 2500, True)]
)
def test_cpu_matches_twin_on_random_scenes(seed: int, n: int, aniso: bool) -> None:
    scene = random_scene(seed, n, width=80 + 8 * seed, height=56 + 4 * seed, aniso=aniso)
    ref = twin(scene, torch.float32)
    out = render(scene, "cpu")
    assert_render_close(out, ref, 1e-4)
    assert out.alpha.max() > 0.9 and out.alpha.std() > 0.01  # overlapping, not uniform


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_twin_and_cpu_match_brute_force_on_tiny_scenes(seed: int) -> None:
    scene = random_scene(seed, 20, width=32, height=24, aniso=seed != 11, f=30.0)
    ref = brute_force(scene)
    assert_render_close(twin(scene, torch.float64), ref, 1e-9)
    assert_render_close(render(scene, "cpu"), ref, 2e-5)


def test_torch_backend_is_the_twin() -> None:
    scene = random_scene(5, 400, 48, 40)
    out = render(scene, "torch")
    assert_render_close(out, twin(scene, torch.float32), 1e-6)


def test_auto_backend_without_cuda_is_cpu() -> None:
    if gsplat_available():
        pytest.skip("auto picks gsplat here")
    scene = random_scene(6, 200, 40, 32)
    auto, cpu = render(scene, "auto"), render(scene, "cpu")
    assert_render_close(auto, (cpu.rgb, cpu.alpha, cpu.depth), 0.0)


@pytest.mark.skipif(not gsplat_available(), reason="needs CUDA and the gsplat package")
def test_gsplat_matches_twin() -> None:
    scene = random_scene(7, 3000, 96, 64)
    scene["opacities"] = np.minimum(scene["opacities"], 0.99)  # above 0.99 gsplat's α differs (documented)
    dev = {k: torch.as_tensor(np.asarray(v)).cuda() if k != "K" else v for k, v in scene.items()}
    dev["width"], dev["height"] = scene["width"], scene["height"]
    out = rasterize(**dev, backend="gsplat")
    assert out.rgb.is_cuda
    ref = twin(scene, torch.float32)
    got = [x.cpu().numpy() for x in (out.rgb, out.alpha, out.depth)]
    for a, b in zip(got, ref, strict=True):
        err = np.abs(a - b)
        # Decisions exactly on a threshold (__expf, <= vs <) may flip; they must stay very rare.
        assert np.mean(err > 1e-4) < 1e-3 and err.max() < 0.05, err.max()


def _fake_gsplat(version: str) -> types.ModuleType:
    """The three gsplat kernels that the backend calls, re-implemented per pixel in plain torch after
    their documented semantics (tile lists from floor/ceil of (mean ± radius)/tile, stable (tile, depth)
    sort, α = min(0.999, o·exp(−σ)), skip α < 1/255, stop when T' <= 1e-4), to check the glue on a CPU."""
    fake = types.ModuleType("gsplat")
    fake.__version__ = version
    two_axes = version.startswith("1.5")

    def isect_tiles(means2d, radii, depths, tile_size, tile_width, tile_height):
        n = means2d.shape[1]
        assert means2d.shape == (1, n, 2) and depths.shape == (1, n) and radii.dtype == torch.int32
        assert radii.shape == ((1, n, 2) if two_axes else (1, n))
        r = (radii if two_axes else radii[..., None].expand(1, n, 2))[0].float()
        lo = torch.floor(means2d[0] / tile_size - r / tile_size)
        hi = torch.ceil(means2d[0] / tile_size + r / tile_size)
        size = torch.tensor([tile_width, tile_height])
        lo, hi = torch.minimum(lo.clamp(min=0), size).long(), torch.minimum(hi.clamp(min=0), size).long()
        pairs = []
        for g in range(n):
            if (r[g] > 0).all():
                for ty in range(lo[g, 1], hi[g, 1]):
                    for tx in range(lo[g, 0], hi[g, 0]):
                        pairs.append((ty * tile_width + tx, float(depths[0, g]), g))
        pairs.sort()  # by tile, then depth, then index: a stable sort of (tile, depth) keys
        isect_ids = torch.tensor([t for t, _, _ in pairs], dtype=torch.int64) << 32
        flatten_ids = torch.tensor([g for _, _, g in pairs], dtype=torch.int32)
        return None, isect_ids, flatten_ids

    def isect_offset_encode(isect_ids, n_images, tile_width, tile_height):
        tiles = isect_ids >> 32
        starts = torch.searchsorted(tiles, torch.arange(tile_width * tile_height))
        return starts.to(torch.int32).reshape(1, tile_height, tile_width)

    def rasterize_to_pixels(
        means2d, conics, colors, opacities, width, height, tile_size, offsets, flatten_ids, backgrounds
    ):
        channels = colors.shape[-1]
        out = torch.zeros(1, height, width, channels)
        alphas = torch.zeros(1, height, width, 1)
        flat = offsets.flatten().tolist() + [len(flatten_ids)]
        tile_width = offsets.shape[-1]
        for i in range(height):
            for j in range(width):
                t = (i // tile_size) * tile_width + j // tile_size
                T, acc = 1.0, torch.zeros(channels)
                for g in flatten_ids[flat[t] : flat[t + 1]].tolist():
                    d = means2d[0, g] - torch.tensor([j + 0.5, i + 0.5])
                    a, b, c = conics[0, g].tolist()
                    sigma = 0.5 * (a * d[0] ** 2 + c * d[1] ** 2) + b * d[0] * d[1]
                    alpha = min(0.999, float(opacities[0, g]) * math.exp(-float(sigma)))
                    if sigma < 0 or alpha < 1 / 255:
                        continue
                    if T * (1 - alpha) <= 1e-4:
                        break
                    acc += colors[0, g] * alpha * T
                    T *= 1 - alpha
                out[0, i, j] = acc + T * backgrounds[0]
                alphas[0, i, j, 0] = 1 - T
        return out, alphas

    fake.isect_tiles, fake.isect_offset_encode, fake.rasterize_to_pixels = (
        isect_tiles, isect_offset_encode, rasterize_to_pixels,
    )  # fmt: skip
    return fake


def _through_fake_gsplat(monkeypatch, version: str, seed: int, n: int, *eps2d: float):
    """A random 32×24 scene through the gsplat glue with a stand-in gsplat: (scene, tensors, output)."""
    from gsdit.render.gsplat_backend import rasterize_gsplat

    monkeypatch.setitem(sys.modules, "gsplat", _fake_gsplat(version))
    scene = random_scene(seed, n, 32, 24, aniso=True, f=30.0)
    scene["opacities"] = np.minimum(scene["opacities"], 0.99)
    t = {
        k: torch.as_tensor(np.asarray(v), dtype=torch.float32)
        for k, v in scene.items()
        if k not in ("width", "height")
    }
    got = rasterize_gsplat(
        t["means"], t["colors"], t["opacities"], t["scales"], t["K"], 32, 24, t["background"], *eps2d
    )  # fmt: skip
    return scene, t, got


@pytest.mark.parametrize("version", ["1.4.0", "1.5.3"])
def test_gsplat_backend_glue_with_a_fake_gsplat(monkeypatch: pytest.MonkeyPatch, version: str) -> None:
    from gsdit.render.gsplat_backend import rasterize_gsplat

    scene, t, got = _through_fake_gsplat(monkeypatch, version, 8, 40)
    assert_render_close(tuple(x.numpy() for x in got), twin(scene, torch.float32), 1e-5)
    empty = rasterize_gsplat(
        *(x[:0] for x in (t["means"], t["colors"], t["opacities"], t["scales"])),
        t["K"],
        32,
        24,
        t["background"],
    )
    assert not empty[1].any() and torch.equal(empty[0][5, 7], t["background"])


# ----------------------------------------------------------------------------------------------------
# Closed-form values and semantics
# ----------------------------------------------------------------------------------------------------
K_SMALL = np.array([[100.0, 0, 16.5], [0, 100.0, 12.5], [0, 0, 1]])  # principal point on pixel (12, 16)


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_single_gaussian_centred_on_a_pixel(backend: str) -> None:
    bg = [0.1, 0.2, 0.3]
    scene = single(0.0, 0.0, 2.0, 0.02, 0.5, K_SMALL, 32, 24, color=[1.0, 0.0, 0.5], background=bg)
    out = render(scene, backend)
    assert out.alpha[12, 16] == pytest.approx(0.5, abs=1e-6)
    np.testing.assert_allclose(
        out.rgb[12, 16], 0.5 * np.array([1.0, 0.0, 0.5]) + 0.5 * np.array(bg), atol=1e-6
    )
    assert out.depth[12, 16] == pytest.approx(2.0, abs=1e-6)
    # One pixel to the right: σ² = (100·0.02/2)² + 0.3 = 1.3 px², so α = 0.5·exp(−½·1/1.3).
    assert out.alpha[12, 17] == pytest.approx(0.5 * math.exp(-0.5 / 1.3), abs=1e-6)
    assert out.depth[0, 0] == 0.0 and out.alpha[0, 0] == 0.0
    np.testing.assert_allclose(out.rgb[0, 0], bg, atol=1e-7)


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_opacity_one_clamps_to_0_99(backend: str) -> None:
    out = render(single(0.0, 0.0, 2.0, 0.02, 1.0, K_SMALL, 32, 24), backend)
    assert out.alpha[12, 16] == pytest.approx(0.99, abs=1e-6)
    out = render(single(0.0, 0.0, 2.0, 0.02, 5.0, K_SMALL, 32, 24), backend)
    assert out.alpha[12, 16] == pytest.approx(0.99, abs=1e-6)
    assert out.alpha[12, 17] == pytest.approx(0.99, abs=1e-6)  # 5·exp(−½/1.3) > 0.99


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_early_termination_with_opaque_layers(backend: str) -> None:
    # Ten coincident layers with α = 0.95 at the centre pixel: T = 0.05, 0.0025, 1.25e-4, and the
    # fourth would take T to 6.25e-6 < 1e-4, so the pixel stops before it: three layers contribute.
    layers = [
        single(0.0, 0.0, 1.0 + 0.1 * k, 0.01, 0.95, K_SMALL, 32, 24, color=np.eye(3)[k % 3])
        for k in range(10)
    ]
    scene = layers[0]
    for layer in layers[1:]:
        scene = concat(scene, layer)
    scene["background"] = np.array([1.0, 1.0, 1.0], np.float32)
    rng = np.random.default_rng(0)
    order = rng.permutation(10)  # input order must not matter: depth does
    for key in ("means", "colors", "opacities", "scales"):
        scene[key] = scene[key][order]
    out = render(scene, backend)
    T, rgb, wz = 1.0, np.zeros(3), 0.0
    for k in range(3):
        rgb += 0.95 * T * np.eye(3)[k]
        wz += 0.95 * T * (1.0 + 0.1 * k)
        T *= 0.05
    assert out.alpha[12, 16] == pytest.approx(1 - T, abs=1e-6)
    np.testing.assert_allclose(out.rgb[12, 16], rgb + T, atol=1e-6)
    assert out.depth[12, 16] == pytest.approx(wz / (1 - T), abs=1e-5)


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_equal_depths_keep_input_order(backend: str) -> None:
    red = single(0.0, 0.0, 2.0, 0.02, 0.5, K_SMALL, 32, 24, color=[1.0, 0.0, 0.0])
    green = single(0.0, 0.0, 2.0, 0.02, 0.5, K_SMALL, 32, 24, color=[0.0, 1.0, 0.0])
    np.testing.assert_allclose(render(concat(red, green), backend).rgb[12, 16], [0.5, 0.25, 0.0], atol=1e-6)
    np.testing.assert_allclose(render(concat(green, red), backend).rgb[12, 16], [0.25, 0.5, 0.0], atol=1e-6)


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_footprint_selects_whole_tiles(backend: str) -> None:
    # σ2D = 3.33 px, so r = ceil(9.99) = 10 and the square [u − 10, u + 10] with u = 5.99 ends at 15.99:
    # only tile column 0 is covered. Pixel 15 (tile 0) is evaluated at 3.18σ, pixel 16 (tile 1) is not,
    # although its α (0.99·exp(−½·(10.51/3.33)²) ≈ 0.0068) would pass the 1/255 test.
    var = 3.33**2
    s = math.sqrt(var - 0.3) * 2.0 / 100.0
    K = np.array([[100.0, 0, 5.99], [0, 100.0, 8.5], [0, 0, 1]])
    out = render(single(0.0, 0.0, 2.0, s, 0.99, K, 32, 16), backend)
    expected_15 = 0.99 * math.exp(-0.5 * (15.5 - 5.99) ** 2 / var)
    assert out.alpha[8, 15] == pytest.approx(expected_15, rel=1e-4)
    assert 0.99 * math.exp(-0.5 * (16.5 - 5.99) ** 2 / var) > 1 / 255
    assert out.alpha[8, 16] == 0.0
    assert out.alpha[8, 0] == pytest.approx(0.99 * math.exp(-0.5 * (0.5 - 5.99) ** 2 / var), rel=1e-4)


# ----------------------------------------------------------------------------------------------------
# Edge cases
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_culled_points_contribute_nothing(backend: str) -> None:
    scene = random_scene(20, 50, 40, 30, aniso=False)
    base = render(scene, backend)
    f32 = np.float32
    junk = dict(
        means=np.array(
            [
                [0, 0, -1],
                [0, 0, 0],
                [0.0, 0, 0.01],
                [0.001, 0, 0.005],
                [50, 0, 1],
                [0, -80, 2],
            ],
            f32,
        ),
        colors=np.full((6, 3), 0.5, f32),
        opacities=np.full(6, 0.9, f32),
        scales=np.full(6, 0.01, f32),
    )
    junk["opacities"][0] = 0.0
    out = render(concat(scene, junk), backend)
    assert_render_close(out, (base.rgb, base.alpha, base.depth), 1e-6)


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_zero_opacity_changes_nothing(backend: str) -> None:
    scene = random_scene(21, 300, 48, 32)
    ghost = random_scene(22, 300, 48, 32)
    ghost["opacities"][:] = 0.0
    ghost["means"][:, 2] = 0.5  # in front of everything
    base = render(scene, backend)
    # cpu drops them outright; the twin multiplies them in as zeros (reordering float sums slightly)
    tol = 0.0 if backend == "cpu" else 1e-5
    assert_render_close(render(concat(ghost, scene), backend), (base.rgb, base.alpha, base.depth), tol)


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_off_screen_centre_with_footprint_on_screen_contributes(backend: str) -> None:
    # Centre 2 px left of the image with σ2D² = 2.3 px²: the border column still sees it.
    s = math.sqrt(2.0) * 2.0 / 100.0
    K = np.array([[100.0, 0, -2.0], [0, 100.0, 8.5], [0, 0, 1]])
    out = render(single(0.0, 0.0, 2.0, s, 0.8, K, 16, 16), backend)
    assert out.alpha[8, 0] == pytest.approx(0.8 * math.exp(-0.5 * 2.5**2 / 2.3), rel=1e-4)
    far = np.array([[100.0, 0, -40.0], [0, 100.0, 8.5], [0, 0, 1]])  # footprint ends far left of the image
    assert render(single(0.0, 0.0, 2.0, s, 0.8, far, 16, 16), backend).alpha.max() == 0.0


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_empty_scene_returns_background(backend: str) -> None:
    f32 = np.float32
    bg = np.array([0.3, 0.6, 0.9], f32)
    out = rasterize(
        np.zeros((0, 3), f32),
        np.zeros((0, 3), f32),
        np.zeros(0, f32),
        np.zeros(0, f32),
        K_SMALL,
        32,
        24,
        bg,
        backend,
    )
    assert out.rgb.shape == (24, 32, 3) and out.alpha.shape == (24, 32) and out.depth.shape == (24, 32)
    np.testing.assert_array_equal(out.rgb, np.broadcast_to(bg, (24, 32, 3)))
    assert not out.alpha.any() and not out.depth.any()


def test_huge_footprint_near_the_near_plane_is_bounded() -> None:
    # A point just beyond the near plane covers the whole image many times over; the work must stay
    # bounded by the image size (footprints are clamped to it) and the backends must still agree.
    scene = random_scene(23, 200, 64, 48, aniso=False)
    scene = concat(scene, single(0.02, -0.01, 0.0100001, 0.01, 0.3, scene["K"], 64, 48))
    scene = concat(scene, single(0.0, 0.0, 0.011, 0.5, 0.2, scene["K"], 64, 48))
    render(scene, "cpu")  # compile outside the timing
    t0 = time.perf_counter()
    out = render(scene, "cpu")
    assert time.perf_counter() - t0 < 2.0
    assert all(np.isfinite(x).all() for x in (out.rgb, out.alpha, out.depth))
    assert out.alpha.min() > 0.3  # the near Gaussians cover every pixel
    assert_render_close(out, twin(scene, torch.float32), 1e-4)


def test_cpu_kernels_compile_once() -> None:
    from gsdit.render import cpu

    for aniso in (False, True):
        render(random_scene(30, 100, 40, 24, aniso=aniso), "cpu")
    f32 = np.float32
    rasterize(
        np.zeros((0, 3), f32),
        np.zeros((0, 3), f32),
        np.zeros(0, f32),
        np.zeros((0, 3), f32),
        K_SMALL,
        8,
        8,
        backend="cpu",
    )
    rasterize(
        torch.zeros(5, 3, dtype=torch.float64),
        torch.rand(5, 3),
        torch.rand(5),
        torch.rand(5),
        K_SMALL,
        9,
        7,
        backend="cpu",
    )
    for kernel in (cpu._project, cpu._sort_by_depth, cpu._count_tiles, cpu._fill_tiles, cpu._composite):
        assert len(kernel.signatures) == 1, (kernel, kernel.signatures)


# ----------------------------------------------------------------------------------------------------
# Input and output kinds
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_numpy_in_numpy_out_and_torch_in_torch_out(backend: str) -> None:
    scene = random_scene(40, 200, 40, 24)
    out_np = render(scene, backend)
    for x in (out_np.rgb, out_np.alpha, out_np.depth):
        assert isinstance(x, np.ndarray) and x.dtype == np.float32
    t_scene = dict(scene)
    for k in ("means", "colors", "opacities", "scales", "K", "background"):
        t_scene[k] = torch.as_tensor(np.asarray(scene[k]))
    out_t = render(t_scene, backend)
    for x, y in zip(
        (out_t.rgb, out_t.alpha, out_t.depth), (out_np.rgb, out_np.alpha, out_np.depth), strict=True
    ):
        assert isinstance(x, torch.Tensor) and x.dtype == torch.float32 and x.device.type == "cpu"
        np.testing.assert_allclose(x.numpy(), y, atol=1e-6)
    t_scene["means"] = t_scene["means"].double()  # float64 in still gives float32 out
    assert render(t_scene, backend).rgb.dtype == torch.float32


def test_lists_and_integer_sizes_are_accepted() -> None:
    out = rasterize(
        [[0.0, 0.0, 2.0]], [[1.0, 1.0, 1.0]], [0.5], [0.02], K_SMALL.tolist(), np.int64(32), 24, backend="cpu"
    )
    assert out.alpha[12, 16] == pytest.approx(0.5, abs=1e-6)


@pytest.mark.parametrize(
    "change,word",
    [
        (dict(means=np.zeros((4, 2), np.float32)), "means"),
        (dict(colors=np.zeros((3, 3), np.float32)), "colors"),
        (dict(colors=np.zeros((4, 3), np.uint8)), "colors"),
        (dict(opacities=np.zeros((4, 1), np.float32)), "opacities"),
        (dict(scales=np.zeros((4, 2), np.float32)), "scales"),
        (dict(K=np.eye(4)), "K"),
        (dict(K=np.array([[np.nan, 0, 1], [0, 1, 1], [0, 0, 1]])), "K"),
        (dict(K=np.array([[-5.0, 0, 1], [0, 5, 1], [0, 0, 1]])), "K"),
        (dict(width=0), "width"),
        (dict(width=3.5), "width"),
        (dict(height=-2), "height"),
        (dict(background=np.zeros(4, np.float32)), "background"),
        (dict(background=np.array([0, np.inf, 0], np.float32)), "background"),
        (dict(backend="vulkan"), "backend"),
    ],
)
def test_invalid_input_raises_input_error(change: dict, word: str) -> None:
    f32 = np.float32
    args = dict(
        means=np.zeros((4, 3), f32), colors=np.zeros((4, 3), f32), opacities=np.zeros(4, f32),
        scales=np.zeros(4, f32), K=K_SMALL, width=8, height=8, background=None, backend="cpu",
    )  # fmt: skip
    args.update(change)
    with pytest.raises(InputError, match=word) as info:
        rasterize(**args)
    assert "\n" not in str(info.value)


def test_gsplat_backend_without_cuda_is_an_input_error() -> None:
    if gsplat_available():
        pytest.skip("gsplat is available here")
    scene = random_scene(41, 10, 16, 16)
    with pytest.raises(InputError, match="gsplat"):
        render(scene, "gsplat")


# ----------------------------------------------------------------------------------------------------
# Real data
# ----------------------------------------------------------------------------------------------------
def test_garden_point_cloud_cpu_matches_twin() -> None:
    path = DATA / "garden" / "test_garden.npz"
    if not path.exists():
        pytest.skip(f"real data not found at {path}")
    d = np.load(path)
    w2c, K = d["viewmats"][0].astype(np.float64), d["Ks"][0].astype(np.float64)
    pts = d["means3d"][::7].astype(np.float64)  # a 20K-point subset keeps the twin quick
    cam = pts @ w2c[:3, :3].T + w2c[:3, 3]
    scale = 0.25  # a quarter-size image: 162×105
    Ks = K.copy()
    Ks[:2] *= scale
    W, H = int(int(d["width"]) * scale), int(int(d["height"]) * scale)
    scene = dict(
        means=cam.astype(np.float32),
        colors=(d["colors"][::7] / 255.0).astype(np.float32),
        opacities=np.full(len(cam), 0.9, np.float32),
        scales=(0.004 * np.abs(cam[:, 2])).astype(np.float32),
        K=Ks, width=W, height=H, background=np.ones(3, np.float32),
    )  # fmt: skip
    out = render(scene, "cpu")
    assert out.alpha.mean() > 0.5
    assert_render_close(out, twin(scene, torch.float32), 1e-4)


# ----------------------------------------------------------------------------------------------------
# eps2d: the screen-space dilation
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("eps2d", [0.0, 0.1, 0.3, 2.0])
def test_eps2d_cpu_matches_twin_and_brute_force(eps2d: float) -> None:
    scene = random_scene(20, 200, 40, 32, aniso=True)
    assert_render_close(
        rasterize(**scene, backend="cpu", eps2d=eps2d), twin(scene, torch.float32, eps2d=eps2d), 1e-4
    )
    assert_render_close(
        rasterize(**scene, backend="torch", eps2d=eps2d), twin(scene, torch.float32, eps2d=eps2d), 1e-6
    )
    tiny = random_scene(21, 12, 32, 24, aniso=True, f=30.0)
    ref = brute_force(tiny, eps2d=eps2d)
    assert_render_close(twin(tiny, torch.float64, eps2d=eps2d), ref, 1e-9)
    assert_render_close(rasterize(**tiny, backend="cpu", eps2d=eps2d), ref, 2e-5)


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_eps2d_sets_the_drawn_width(backend: str) -> None:
    """One Gaussian on a pixel centre: α one pixel away is o·exp(−½ / (s² + eps2d)) with s in pixels."""
    s_px, o = 0.5, 0.9
    for eps2d in (0.0, 0.1, 2.0):
        out = rasterize(
            **single(0.0, 0.0, 2.0, s_px * 2.0 / 100.0, o, K_SMALL, 32, 24), backend=backend, eps2d=eps2d
        )
        assert out.alpha[12, 16] == pytest.approx(o, abs=1e-6)
        assert out.alpha[12, 17] == pytest.approx(o * math.exp(-0.5 / (s_px**2 + eps2d)), rel=1e-4)


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_eps2d_default_is_0_3(backend: str) -> None:
    scene = random_scene(22, 80, 24, 24)
    a, b = rasterize(**scene, backend=backend), rasterize(**scene, backend=backend, eps2d=0.3)
    for x, y in zip((a.rgb, a.alpha, a.depth), (b.rgb, b.alpha, b.depth), strict=True):
        np.testing.assert_array_equal(x, y)
    c = rasterize(**scene, backend=backend, eps2d=0.1)
    assert np.abs(c.rgb - a.rgb).max() > 1e-3  # and the argument is used


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -1.0, -1e-9, 1e3, 100.5, "x", None, [0.3, 0.3]])
def test_eps2d_invalid_is_an_input_error(bad) -> None:
    scene = random_scene(23, 10, 16, 16)
    with pytest.raises(InputError, match="eps2d") as info:
        rasterize(**scene, backend="cpu", eps2d=bad)
    assert "\n" not in str(info.value)


def test_eps2d_accepts_the_bounds() -> None:
    scene = random_scene(24, 10, 16, 16)
    for ok in (0, 100, "0.5", np.float32(1.0)):
        rasterize(**scene, backend="cpu", eps2d=ok)


@pytest.mark.parametrize("eps2d", [0.1, 2.0])
def test_eps2d_reaches_the_gsplat_glue(monkeypatch: pytest.MonkeyPatch, eps2d: float) -> None:

    scene, _, got = _through_fake_gsplat(monkeypatch, "1.5.3", 25, 30, eps2d)
    assert_render_close(tuple(x.numpy() for x in got), twin(scene, torch.float32, eps2d=eps2d), 1e-5)

"""Reliability of the rasterizer (``gsdit.render.rasterize``): bad Gaussians, extreme values, huge images.

Every case gives bad input and expects one :class:`InputError` naming the argument, before any work;
the agreement cases check that the cpu kernel and the torch twin draw extreme but valid input alike.
"""

from __future__ import annotations

import numpy as np
import pytest

from gsdit.errors import InputError
from gsdit.render import rasterize

F32 = np.float32
K = np.array([[50.0, 0.0, 16.0], [0.0, 50.0, 12.0], [0.0, 0.0, 1.0]])


def _scene(n: int = 4, **change) -> dict:
    rng = np.random.default_rng(0)
    args = dict(
        means=np.column_stack([rng.uniform(-0.3, 0.3, (n, 2)), rng.uniform(1.0, 2.0, n)]).astype(F32),
        colors=rng.uniform(0, 1, (n, 3)).astype(F32),
        opacities=np.full(n, 0.8, F32),
        scales=np.full(n, 0.02, F32),
        K=K,
        width=32,
        height=24,
        backend="cpu",
    )
    args.update(change)
    return args


def _refused(word: str, **change) -> None:
    with pytest.raises(InputError, match=word) as info:
        rasterize(**_scene(**change))
    assert "\n" not in str(info.value)


def test_values_negative_scales():
    """Negative scales (defect before: drawn as if positive)."""
    _refused("scales", scales=np.array([0.02, -0.1, 0.02, 0.02], F32))


def test_values_huge_colors():
    """Colours of 1e6 (defect before: rendered, saturating the image)."""
    _refused("colors", colors=np.full((4, 3), 1e6, F32))


def test_values_negative_colors():
    """Negative colours (defect before: rendered)."""
    _refused("colors", colors=np.full((4, 3), -0.5, F32))


def test_values_negative_opacities():
    """Negative opacities (defect before: silently dropped)."""
    _refused("opacities", opacities=np.array([0.5, -1.0, 0.5, 0.5], F32))


@pytest.mark.parametrize("name", ["means", "colors", "opacities", "scales"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_values_non_finite(name, bad):
    """Non-finite means, colours, opacities or scales (defect before: silently dropped)."""
    args = _scene()
    a = np.array(args[name], copy=True)
    a.reshape(-1)[1] = bad
    _refused(name, **{name: a})


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_values_non_finite_torch_tensors(backend):
    """A NaN in torch tensors is refused like one in numpy arrays (defect before: dropped)."""
    torch = pytest.importorskip("torch")
    args = _scene(backend=backend)
    means = torch.as_tensor(args["means"])
    means[0, 0] = float("nan")
    with pytest.raises(InputError, match="means"):
        rasterize(**{**args, "means": means})


@pytest.mark.parametrize("backend", ["cpu", "torch"])
def test_agreement_overflowing_scale_refused(backend):
    """scales=1e30 (defect before: cpu drew alpha 1 over the image, torch drew nothing)."""
    _refused("scales", scales=np.full(4, 1e30, F32), backend=backend)


EXTREMES = {
    "largest accepted scale": ([[0.0, 0.0, 1.0]], [1e6]),
    "largest scale at the near plane": ([[0.0, 0.0, 0.0101]], [1e6]),
    "zero scale": ([[0.0, 0.0, 1.0]], [0.0]),
    "far away": ([[0.0, 0.0, 1e30]], [1.0]),
    "behind the camera": ([[0.0, 0.0, -1.0]], [1e6]),
}
OFF_AXIS = {
    "far off-axis at the near plane": ([[1e10, 0.0, 0.011]], [1e6]),
    "very far off-axis": ([[1e30, 0.0, 0.011]], [1.0]),
}


def _assert_backends_agree(case: str, means, scales) -> None:
    args = dict(
        means=np.array(means, F32), colors=np.full((1, 3), 0.5, F32), opacities=np.ones(1, F32),
        scales=np.array(scales, F32), K=K, width=32, height=24,
    )  # fmt: skip
    a, b = rasterize(**args, backend="cpu"), rasterize(**args, backend="torch")
    for name in ("rgb", "alpha", "depth"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.isfinite(x).all() and np.isfinite(y).all(), name
        np.testing.assert_allclose(x, y, atol=1e-5, rtol=1e-5, err_msg=f"{case}: {name}")


@pytest.mark.parametrize("case", list(OFF_AXIS))
def test_agreement_extreme_off_axis(case):
    """Means far off-axis near the near plane (defect before: the twin's float32 projection overflowed
    and dropped the Gaussian, the cpu kernel's float64 one drew it over the image)."""
    _assert_backends_agree(case, *OFF_AXIS[case])


@pytest.mark.parametrize("case", list(EXTREMES))
def test_agreement_extreme_inputs(case):
    """cpu and torch backends agree on extreme but valid Gaussians (clean before)."""
    _assert_backends_agree(case, *EXTREMES[case])


def test_agreement_huge_gaussian_covers_the_image():
    """The largest accepted scale covers every pixel with α = min(0.99, o) in both backends (clean
    before)."""
    args = _scene(1, scales=np.full(1, 1e6, F32), opacities=np.full(1, 0.5, F32))
    for backend in ("cpu", "torch"):
        out = rasterize(**{**args, "backend": backend})
        np.testing.assert_allclose(out.alpha, 0.5, atol=1e-6)


def test_size_pixel_limit_before_allocating():
    """A 10^6 x 10^6 image (defect before: MemoryError/RuntimeError from the allocation)."""
    _refused("width x height", width=10**6, height=10**6)


def test_size_pixel_limit_torch_backend():
    """The pixel limit holds for the torch backend too (defect before: it tried to allocate)."""
    _refused("width x height", width=10**6, height=10**6, backend="torch")


def test_shape_wrong_means():
    """means of shape (N, 2) (clean before)."""
    _refused("means", means=np.zeros((4, 2), F32))


def test_shape_object_dtype():
    """An object array as means (clean before)."""
    _refused("means", means=np.array([[object()] * 3] * 4, dtype=object))


def test_shape_skewed_K():
    """K with skew (clean before)."""
    _refused("K", K=np.array([[50.0, 1.0, 16.0], [0.0, 50.0, 12.0], [0.0, 0.0, 1.0]]))


def test_shape_negative_focal_length():
    """K with fx < 0 (clean before)."""
    _refused("K", K=np.array([[-50.0, 0.0, 16.0], [0.0, 50.0, 12.0], [0.0, 0.0, 1.0]]))


def test_shape_unknown_backend():
    """An unknown backend name (clean before)."""
    _refused("backend", backend="vulkan")

"""Exact ray casting of synthetic scenes (numba, parallel over image rows).

For pixel centre (j + ½, i + ½) the camera ray is d_c = K⁻¹ (u, v, 1) with d_c,z = 1, so the ray
parameter of a hit *is* its camera z-depth. The ray is carried to each object's local frame
(o_l = Rᵀ(o − p), d_l = Rᵀ d — a rigid map keeps the parameter) and intersected analytically:

* plane z = 0:        t = −o_z / d_z, inside |x| ≤ hx, |y| ≤ hy;
* sphere |x| = r:     the smaller positive root of |o + t d|² = r²;
* box |x_k| ≤ h_k:    slab test, entry t (outward) or exit t (``inward`` rooms).

The nearest hit gives depth z, the object id, the local hit point and local normal. Colour is the
object's solid texture at the local point (band-limited by the pixel footprint, see
:mod:`gsdit.synth.textures`) times Lambertian shading ``ambient + (1 − ambient)·max(0, n·l)`` with the
normal turned towards the camera. No hit (only possible outside the room): id −1, depth 0, local 0,
a constant sky colour.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from gsdit.errors import InputError
from gsdit.io.clip import Clip
from gsdit.synth.scene import Scene
from gsdit.synth.textures import texture_rgb

__all__ = ["SceneRender", "render_scene", "raycast", "raycast_pixels", "scene_clip", "SKY_RGB"]

log = logging.getLogger(__name__)

SKY_RGB = (0.62, 0.72, 0.88)
_KIND_CODE = {"plane": 0, "sphere": 1, "box": 2}
_EPS = 1e-7


@dataclass
class SceneRender:
    """Rendered frames with exact ground truth (``raycast`` returns the same fields without the T axis)."""

    rgb: np.ndarray  # [T, H, W, 3] uint8
    depth: np.ndarray  # [T, H, W] float32 camera z in metres; 0 where no hit
    ids: np.ndarray  # [T, H, W] int32 object index (0 ground, 1 backdrop, 2.. objects; −1 no hit)
    local: np.ndarray | None = None  # [T, H, W, 3] float32 hit point in the hit object's local frame
    c2w: np.ndarray | None = None  # [T, 4, 4] the cameras used
    K: np.ndarray | None = None  # [T, 3, 3] the intrinsics used
    times: np.ndarray | None = None  # [T] scene time of each frame


# ---------------------------------------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------------------------------------


@nb.njit(cache=True)
def _trace(ox, oy, oz, dx, dy, dz, poses, kinds, dims, inward):
    """Nearest hit of the ray o + t d (t > 0) among all objects.

    Returns (t, id, local x, y, z, local normal x, y, z); id = −1 for no hit.
    """
    best_t = np.inf
    best = -1
    bl0 = 0.0
    bl1 = 0.0
    bl2 = 0.0
    bn0 = 0.0
    bn1 = 0.0
    bn2 = 0.0
    for m in range(kinds.shape[0]):
        # Ray in the local frame: o_l = Rᵀ (o − p), d_l = Rᵀ d.
        qx = ox - poses[m, 0, 3]
        qy = oy - poses[m, 1, 3]
        qz = oz - poses[m, 2, 3]
        lo0 = poses[m, 0, 0] * qx + poses[m, 1, 0] * qy + poses[m, 2, 0] * qz
        lo1 = poses[m, 0, 1] * qx + poses[m, 1, 1] * qy + poses[m, 2, 1] * qz
        lo2 = poses[m, 0, 2] * qx + poses[m, 1, 2] * qy + poses[m, 2, 2] * qz
        ld0 = poses[m, 0, 0] * dx + poses[m, 1, 0] * dy + poses[m, 2, 0] * dz
        ld1 = poses[m, 0, 1] * dx + poses[m, 1, 1] * dy + poses[m, 2, 1] * dz
        ld2 = poses[m, 0, 2] * dx + poses[m, 1, 2] * dy + poses[m, 2, 2] * dz
        k = kinds[m]
        t = np.inf
        n0 = 0.0
        n1 = 0.0
        n2 = 0.0
        if k == 0:  # plane z = 0
            if abs(ld2) > 1e-15:
                tt = -lo2 / ld2
                if _EPS < tt < best_t:
                    if abs(lo0 + tt * ld0) <= dims[m, 0] and abs(lo1 + tt * ld1) <= dims[m, 1]:
                        t = tt
                        n2 = 1.0
        elif k == 1:  # sphere
            r = dims[m, 0]
            a = ld0 * ld0 + ld1 * ld1 + ld2 * ld2
            hb = lo0 * ld0 + lo1 * ld1 + lo2 * ld2
            c = lo0 * lo0 + lo1 * lo1 + lo2 * lo2 - r * r
            disc = hb * hb - a * c
            if disc >= 0.0:
                sq = math.sqrt(disc)
                tt = (-hb - sq) / a
                if tt <= _EPS:
                    tt = (-hb + sq) / a
                if _EPS < tt < best_t:
                    t = tt
                    n0 = (lo0 + t * ld0) / r
                    n1 = (lo1 + t * ld1) / r
                    n2 = (lo2 + t * ld2) / r
        else:  # box, slab test
            tn = -np.inf
            tf = np.inf
            miss = False
            for ax in range(3):
                o_ = lo0 if ax == 0 else (lo1 if ax == 1 else lo2)
                d_ = ld0 if ax == 0 else (ld1 if ax == 1 else ld2)
                h = dims[m, ax]
                if abs(d_) < 1e-15:
                    if abs(o_) > h:
                        miss = True
                else:
                    t1 = (-h - o_) / d_
                    t2 = (h - o_) / d_
                    if t1 > t2:
                        t1, t2 = t2, t1
                    tn = max(tn, t1)
                    tf = min(tf, t2)
            if not miss and tn <= tf:
                if inward[m]:
                    tt = tf
                else:
                    tt = tn if tn > _EPS else tf
                if _EPS < tt < best_t:
                    t = tt
                    # Face normal: the axis where the hit point is closest to the face, relative to size.
                    px = lo0 + t * ld0
                    py = lo1 + t * ld1
                    pz = lo2 + t * ld2
                    ex = abs(px) / dims[m, 0]
                    ey = abs(py) / dims[m, 1]
                    ez = abs(pz) / dims[m, 2]
                    if ex >= ey and ex >= ez:
                        n0 = 1.0 if px > 0 else -1.0
                    elif ey >= ez:
                        n1 = 1.0 if py > 0 else -1.0
                    else:
                        n2 = 1.0 if pz > 0 else -1.0
        if t < best_t:
            best_t = t
            best = m
            bl0 = lo0 + t * ld0
            bl1 = lo1 + t * ld1
            bl2 = lo2 + t * ld2
            bn0 = n0
            bn1 = n1
            bn2 = n2
    if best >= 0 and kinds[best] == 0:
        bl2 = 0.0  # exactly on the plane
    return best_t, best, bl0, bl1, bl2, bn0, bn1, bn2


@nb.njit(cache=True)
def _shade_pixel(
    ox,
    oy,
    oz,
    dx,
    dy,
    dz,
    pix,
    poses,
    kinds,
    dims,
    inward,
    tex_seed,
    tex_scale,
    palettes,
    npal,
    light,
    ambient,
):
    """Trace one ray and shade it: (t, id, local xyz, r, g, b)."""
    t, m, l0, l1, l2, n0, n1, n2 = _trace(ox, oy, oz, dx, dy, dz, poses, kinds, dims, inward)
    if m < 0:
        return 0.0, -1, 0.0, 0.0, 0.0, SKY_RGB[0], SKY_RGB[1], SKY_RGB[2]
    # World normal, turned towards the camera.
    w0 = poses[m, 0, 0] * n0 + poses[m, 0, 1] * n1 + poses[m, 0, 2] * n2
    w1 = poses[m, 1, 0] * n0 + poses[m, 1, 1] * n1 + poses[m, 1, 2] * n2
    w2 = poses[m, 2, 0] * n0 + poses[m, 2, 1] * n1 + poses[m, 2, 2] * n2
    dn = math.sqrt(dx * dx + dy * dy + dz * dz)
    cosi = (w0 * dx + w1 * dy + w2 * dz) / dn
    if cosi > 0.0:
        w0 = -w0
        w1 = -w1
        w2 = -w2
        cosi = -cosi
    # Footprint of the pixel on the surface: z / f across the ray, stretched by 1 / cos(incidence).
    foot = t * pix / max(-cosi, 0.15)
    r, g, b = texture_rgb(l0, l1, l2, foot, tex_seed[m], tex_scale[m], palettes[m], npal[m])
    lam = max(0.0, w0 * light[0] + w1 * light[1] + w2 * light[2])
    s = ambient + (1.0 - ambient) * lam
    return t, m, l0, l1, l2, r * s, g * s, b * s


@nb.njit(cache=True, inline="always")
def _ray_direction(C, Ki, u, v):
    """World direction of the ray through (u, v): R · K⁻¹ (u, v, 1), normalised to camera z = 1 so that
    the ray parameter t is the camera z-depth."""
    cx = Ki[0, 0] * u + Ki[0, 1] * v + Ki[0, 2]
    cy = Ki[1, 0] * u + Ki[1, 1] * v + Ki[1, 2]
    cz = Ki[2, 0] * u + Ki[2, 1] * v + Ki[2, 2]
    cx /= cz
    cy /= cz
    dx = C[0, 0] * cx + C[0, 1] * cy + C[0, 2]
    dy = C[1, 0] * cx + C[1, 1] * cy + C[1, 2]
    dz = C[2, 0] * cx + C[2, 1] * cy + C[2, 2]
    return dx, dy, dz


@nb.njit(cache=True, parallel=True)
def _render_kernel(
    c2w,  # [T, 4, 4]
    Kinv,  # [T, 3, 3]
    pix,  # [T] 1 / sqrt(fx fy)
    poses,  # [T, M, 4, 4]
    kinds,  # [M] int64
    dims,  # [M, 3]
    inward,  # [M] bool
    tex_seed,  # [M] int64
    tex_scale,  # [M]
    palettes,  # [M, P, 3]
    npal,  # [M] int64
    light,  # [3]
    ambient,
    out_rgb,  # [T, H, W, 3] uint8
    out_depth,  # [T, H, W] float32
    out_ids,  # [T, H, W] int32
    out_local,  # [T, H, W, 3] float32 (or [1, 1, 1, 3] when not wanted)
    want_local,
):
    T, H, W = out_depth.shape
    for row in nb.prange(T * H):
        f = row // H
        i = row % H
        C = c2w[f]
        Ki = Kinv[f]
        P = poses[f]
        v = i + 0.5
        for j in range(W):
            u = j + 0.5
            dx, dy, dz = _ray_direction(C, Ki, u, v)
            t, m, l0, l1, l2, r, g, b = _shade_pixel(
                C[0, 3], C[1, 3], C[2, 3], dx, dy, dz, pix[f], P, kinds, dims, inward,
                tex_seed, tex_scale, palettes, npal, light, ambient,
            )  # fmt: skip
            out_depth[f, i, j] = t
            out_ids[f, i, j] = m
            out_rgb[f, i, j, 0] = np.uint8(min(255.0, max(0.0, r * 255.0 + 0.5)))
            out_rgb[f, i, j, 1] = np.uint8(min(255.0, max(0.0, g * 255.0 + 0.5)))
            out_rgb[f, i, j, 2] = np.uint8(min(255.0, max(0.0, b * 255.0 + 0.5)))
            if want_local:
                out_local[f, i, j, 0] = l0
                out_local[f, i, j, 1] = l1
                out_local[f, i, j, 2] = l2


@nb.njit(cache=True, parallel=True)
def _points_kernel(C, Ki, uv, poses, kinds, dims, inward, out_t, out_ids, out_local):
    for n in nb.prange(uv.shape[0]):
        u = uv[n, 0]
        v = uv[n, 1]
        dx, dy, dz = _ray_direction(C, Ki, u, v)
        t, m, l0, l1, l2, _, _, _ = _trace(C[0, 3], C[1, 3], C[2, 3], dx, dy, dz, poses, kinds, dims, inward)
        out_t[n] = t if m >= 0 else 0.0
        out_ids[n] = m
        out_local[n, 0] = l0
        out_local[n, 1] = l1
        out_local[n, 2] = l2


# ---------------------------------------------------------------------------------------------------------
# Python front end
# ---------------------------------------------------------------------------------------------------------


def _pack(scene: Scene) -> dict:
    """The scene's static object data as contiguous arrays for the kernels."""
    objs = scene.objects
    P = max(len(o.palette) for o in objs)
    palettes = np.zeros((len(objs), P, 3))
    for m, o in enumerate(objs):
        palettes[m, : len(o.palette)] = o.palette
    dims = np.array(
        [[o.radius, o.radius, o.radius] if o.kind == "sphere" else list(o.half_extents) for o in objs],
        dtype=np.float64,
    )
    return {
        "kinds": np.array([_KIND_CODE[o.kind] for o in objs], dtype=np.int64),
        "dims": dims,
        "inward": np.array([o.inward for o in objs], dtype=np.bool_),
        "tex_seed": np.array([o.tex_seed for o in objs], dtype=np.int64),
        "tex_scale": np.array([o.tex_scale for o in objs], dtype=np.float64),
        "palettes": palettes,
        "npal": np.array([len(o.palette) for o in objs], dtype=np.int64),
    }


def _check_K(K: np.ndarray, name: str = "K") -> None:
    if not np.all(np.isfinite(K)) or np.any(np.abs(np.linalg.det(K.reshape(-1, 3, 3))) < 1e-12):
        raise InputError(f"{name} must be finite and invertible")


def render_scene(
    scene: Scene,
    c2w: np.ndarray | None = None,  # [T, 4, 4] cameras; default: the scene's own camera path
    K: np.ndarray | None = None,  # [3, 3] or [T, 3, 3]; default scene.K (rescaled to height/width)
    times: np.ndarray | None = None,  # [T] scene time of each frame; default 0..T−1
    height: int | None = None,
    width: int | None = None,
    return_local: bool = False,
    progress: bool = False,
) -> SceneRender:
    """Ray-cast frames of ``scene``: the source video by default, or ground-truth novel views.

    ``times`` defaults to 0..num_frames−1 (or 0..len(c2w)−1 when cameras are given); ``c2w`` defaults
    to the source camera at each time. Without ``K``, the scene's intrinsics are scaled to the requested
    ``height`` × ``width``.
    """
    # 1. Resolve the frame list.
    if times is not None:
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(times)):
            raise InputError("times must be finite")
    if c2w is not None:
        c2w = np.asarray(c2w, dtype=np.float64)
        if c2w.ndim == 2:
            c2w = c2w[None]
        if c2w.ndim != 3 or c2w.shape[1:] != (4, 4) or not np.all(np.isfinite(c2w)):
            raise InputError(f"c2w must be finite [T,4,4], got {c2w.shape}")
        if times is None:
            times = np.arange(c2w.shape[0], dtype=np.float64)
        elif times.shape[0] != c2w.shape[0]:
            raise InputError(f"times has {times.shape[0]} entries but c2w has {c2w.shape[0]} cameras")
    else:
        if times is None:
            times = np.arange(scene.num_frames, dtype=np.float64)
        c2w = scene.camera_path(times)
    T = times.shape[0]
    if T == 0:
        raise InputError("nothing to render: zero frames")
    H = scene.height if height is None else int(height)
    W = scene.width if width is None else int(width)
    if H < 1 or W < 1:
        raise InputError(f"height and width must be >= 1, got {H}x{W}")
    # 2. Intrinsics.
    if K is None:
        K = scene.K.copy()
        K[0] *= W / scene.width
        K[1] *= H / scene.height
    K = np.asarray(K, dtype=np.float64)
    if K.shape == (3, 3):
        K = np.broadcast_to(K, (T, 3, 3))
    if K.shape != (T, 3, 3):
        raise InputError(f"K must be [3,3] or [{T},3,3], got {K.shape}")
    _check_K(K)
    Kinv = np.ascontiguousarray(np.linalg.inv(K))
    pix = 1.0 / np.sqrt(np.abs(K[:, 0, 0] * K[:, 1, 1]))
    # 3. Poses and packed objects.
    poses = np.ascontiguousarray(np.stack([scene.object_poses(float(t)) for t in times]))
    pk = _pack(scene)
    rgb = np.empty((T, H, W, 3), dtype=np.uint8)
    depth = np.empty((T, H, W), dtype=np.float32)
    ids = np.empty((T, H, W), dtype=np.int32)
    local = np.empty((T, H, W, 3), dtype=np.float32) if return_local else np.empty((1, 1, 1, 3), np.float32)
    light = np.asarray(scene.light_dir, dtype=np.float64)
    # 4. Cast, in chunks of frames when progress is logged.
    chunk = 8 if progress else T
    for a in range(0, T, chunk):
        b = min(T, a + chunk)
        _render_kernel(
            np.ascontiguousarray(c2w[a:b]), Kinv[a:b], pix[a:b], poses[a:b], pk["kinds"], pk["dims"],
            pk["inward"], pk["tex_seed"], pk["tex_scale"], pk["palettes"], pk["npal"], light,
            scene.ambient, rgb[a:b], depth[a:b], ids[a:b], local[a:b] if return_local else local,
            return_local,
        )  # fmt: skip
        if progress:
            log.info("synth: rendered %d/%d frames", b, T)
    return SceneRender(
        rgb=rgb,
        depth=depth,
        ids=ids,
        local=local if return_local else None,
        c2w=c2w.copy(),
        K=np.array(K),
        times=times,
    )


def raycast(
    scene: Scene,
    c2w: np.ndarray,  # [4, 4]
    K: np.ndarray | None = None,  # [3, 3]
    t: float = 0.0,
    height: int | None = None,
    width: int | None = None,
    return_local: bool = True,
) -> SceneRender:
    """One frame at scene time ``t`` seen by camera ``c2w``: a SceneRender without the T axis."""
    r = render_scene(
        scene, c2w=np.asarray(c2w)[None], K=K, times=np.array([t]), height=height, width=width,
        return_local=return_local,
    )  # fmt: skip
    return SceneRender(
        rgb=r.rgb[0],
        depth=r.depth[0],
        ids=r.ids[0],
        local=None if r.local is None else r.local[0],
        c2w=r.c2w[0],
        K=r.K[0],
        times=r.times,
    )


def raycast_pixels(
    scene: Scene,
    c2w: np.ndarray,  # [4, 4]
    K: np.ndarray,  # [3, 3]
    t: float,
    uv: np.ndarray,  # [N, 2] continuous pixel coordinates (pixel centres at +0.5)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # depth [N] f64, ids [N] int32, local [N, 3] f64
    """Exact hits of the rays through arbitrary image points (for ground-truth visibility of tracks)."""
    c2w = np.ascontiguousarray(c2w, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    if c2w.shape != (4, 4) or K.shape != (3, 3):
        raise InputError(f"c2w must be [4,4] and K [3,3], got {c2w.shape} and {K.shape}")
    _check_K(K)
    uv = np.ascontiguousarray(np.asarray(uv, dtype=np.float64).reshape(-1, 2))
    pk = _pack(scene)
    poses = np.ascontiguousarray(scene.object_poses(float(t)))
    depth = np.empty(uv.shape[0])
    ids = np.empty(uv.shape[0], dtype=np.int32)
    local = np.empty((uv.shape[0], 3))
    _points_kernel(c2w, np.linalg.inv(K), uv, poses, pk["kinds"], pk["dims"], pk["inward"], depth, ids, local)
    return depth, ids, local


def scene_clip(scene: Scene, render: SceneRender | None = None):
    """The source video of ``scene`` as a :class:`gsdit.io.clip.Clip` with exact depth, poses and ids."""
    if render is None:
        render = render_scene(scene)
    if render.rgb.ndim != 4:
        raise InputError("scene_clip needs a multi-frame SceneRender (from render_scene)")
    K = scene.K if render.K is None else np.asarray(render.K)
    if K.ndim == 3:
        if not np.allclose(K, K[:1]):
            raise InputError("scene_clip needs one K for all frames (a Clip has a single K)")
        K = K[0]
    c2w = render.c2w if render.c2w is not None else scene.camera_path(render.times)
    return Clip(
        frames=render.rgb,
        fps=scene.fps,
        K=K,
        c2w=c2w,
        depth=render.depth,
        masks=render.ids.astype(np.int32),
        name=f"synth-{scene.seed}" if scene.seed is not None else "synth",
        meta={
            "synth_scene": scene.to_dict(),
            "times": [float(x) for x in render.times] if render.times is not None else None,
            "ids": "0 ground, 1 backdrop (room), 2.. objects, -1 no hit",
        },
    )

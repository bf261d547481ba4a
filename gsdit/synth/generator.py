"""The random generator of procedural scenes, :func:`make_scene` (conventions: :mod:`gsdit.synth.scene`).

A scene from ``make_scene(seed)`` is the textured room (ground id 0, backdrop id 1) and
``num_objects`` foreground spheres and boxes (ids 2..) placed without overlap, clear of the camera path
and of the ±30° arcball cameras about the pivot (0, 0, 2), under a slowly dollying handheld camera.
"""

from __future__ import annotations

import colorsys
import math

import numpy as np

from gsdit.errors import InputError
from gsdit.synth.scene import DOWN, CameraPath, Scene, SceneObject

__all__ = ["make_scene"]


def _palette(rng: np.random.Generator, n: int = 4, sat=(0.45, 0.85), val=(0.35, 0.95)) -> tuple:
    """``n`` colours around a random hue and its complement, with varied saturation and value."""
    h0 = rng.random()
    hues = [h0, h0 + 0.07, h0 + 0.5, h0 + 0.57, h0 + 0.25, h0 + 0.75][:n]
    vals = np.linspace(val[0], val[1], n)
    rng.shuffle(vals)
    return tuple(colorsys.hsv_to_rgb(h % 1.0, rng.uniform(*sat), v) for h, v in zip(hues, vals, strict=True))


def _arcball_offsets() -> np.ndarray:  # [S, 3] camera-frame eye positions on the ±30° arcball about (0,0,2)
    out = []
    for ang in np.deg2rad([10.0, 20.0, 30.0]):
        for a in np.deg2rad(np.arange(0, 360, 45)):
            dx, dy = math.cos(a), math.sin(a)
            out.append([2.0 * math.sin(ang) * dx, 2.0 * math.sin(ang) * dy, 2.0 - 2.0 * math.cos(ang)])
    return np.asarray(out)


def make_scene(
    seed: int = 0,
    num_frames: int = 49,
    height: int = 320,
    width: int = 512,
    num_objects: int = 5,
    fov_deg: float = 60.0,
    fps: float = 8.0,
) -> Scene:
    """A random textured dynamic scene, deterministic per ``seed``.

    ``fov_deg`` is the horizontal field of view; square pixels, centred principal point (W/2, H/2).
    ``num_objects`` foreground objects (at least one sphere and one box when ≥ 2) are placed without
    overlap (bounding spheres, at every half frame), above the ground, clear of the camera path and of
    the ±30° arcball cameras about the pivot (0, 0, 2) of every source camera. The first object is moving
    and sits near the pivot.
    """
    if not (isinstance(num_frames, (int, np.integer)) and num_frames >= 1):
        raise InputError(f"num_frames must be an integer >= 1, got {num_frames!r}")
    if height < 8 or width < 8:
        raise InputError(f"height and width must be >= 8, got {height}x{width}")
    if not 0 <= num_objects <= 12:
        raise InputError(f"num_objects must be in 0..12, got {num_objects}")
    if not 10.0 <= fov_deg <= 140.0:
        raise InputError(f"fov_deg must be in [10, 140], got {fov_deg}")
    rng = np.random.default_rng(seed)
    f = 0.5 * width / math.tan(math.radians(fov_deg) / 2.0)
    K = np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])
    span = float(max(num_frames - 1, 1))
    times = np.linspace(0.0, num_frames - 1, max(2, 2 * num_frames - 1))

    # 1. Camera: ~1.4 m above the ground, pitched ~20° down at a target 2 m ahead (the arcball pivot),
    #    dollying/trucking 0.3–0.5 m over the clip with a gentle shake.
    cam_h = rng.uniform(1.35, 1.5)
    pitch = math.radians(rng.uniform(17.0, 22.0))
    yaw = math.radians(rng.uniform(-8.0, 8.0))
    fwd = np.array([math.cos(pitch) * math.sin(yaw), math.sin(pitch), math.cos(pitch) * math.cos(yaw)])
    start = np.array([0.0, -cam_h, 0.0])
    target = start + 2.0 * fwd
    side = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
    move = rng.uniform(0.3, 0.5) * rng.choice([-1.0, 1.0]) * side
    move += rng.uniform(-0.2, 0.2) * np.array([fwd[0], 0.0, fwd[2]]) + np.array(
        [0, rng.uniform(-0.05, 0.05), 0]
    )
    camera = CameraPath(
        start=start,
        end=start + move,
        duration=span,
        target=target,
        target_amplitude=rng.uniform(-0.05, 0.05, 3),
        target_frequency=rng.uniform(0.3, 0.8) / span,
        target_phase=rng.uniform(0, 2 * math.pi),
        shake_amplitude=rng.uniform(0.004, 0.012, 3),
        shake_frequency=rng.uniform(2.0, 4.0, 3) / span,
        shake_phase=rng.uniform(0, 2 * math.pi, 3),
        roll_amplitude=math.radians(rng.uniform(0.5, 1.5)),
        roll_frequency=rng.uniform(0.5, 1.5) / span,
        roll_phase=rng.uniform(0, 2 * math.pi),
    )
    cams = np.stack([camera.c2w(float(t)) for t in times])  # [S, 4, 4]
    eyes = cams[:, :3, 3]
    novel = np.einsum("sij,kj->ski", cams[:, :3, :3], _arcball_offsets()) + eyes[:, None]  # [S, O, 3]
    c2w0 = cams[0]
    Kinv = np.linalg.inv(K)

    # 2. Ground and room (backdrop).
    objects = [
        SceneObject(
            kind="plane",
            name="ground",
            half_extents=(40.0, 40.0, 0.0),
            rotation=(math.pi / 2, 0.0, 0.0),  # local +z -> world −y (up)
            tex_seed=int(rng.integers(1 << 30)),
            tex_scale=float(rng.uniform(0.22, 0.32)),
            palette=_palette(rng, sat=(0.1, 0.35), val=(0.35, 0.8)),
        ),
        SceneObject(
            kind="box",
            name="backdrop",
            inward=True,
            half_extents=(rng.uniform(6.5, 8.0), 2.7, rng.uniform(7.0, 8.0)),
            position=(0.0, -2.1, rng.uniform(2.5, 3.5)),  # floor 0.6 m below the ground plane
            tex_seed=int(rng.integers(1 << 30)),
            tex_scale=float(rng.uniform(0.45, 0.65)),
            palette=_palette(rng, sat=(0.12, 0.4), val=(0.45, 0.9)),
        ),
    ]

    # 3. Foreground objects by rejection sampling.
    kinds = ["sphere", "box"][: min(num_objects, 2)] + list(
        rng.choice(["sphere", "box"], max(0, num_objects - 2))
    )
    rng.shuffle(kinds)
    placed: list[tuple[SceneObject, np.ndarray]] = []  # (object, centres at `times` [S, 3])
    for idx, kind in enumerate(kinds):
        obj = None
        for _ in range(5000):
            cand = _sample_object(rng, kind, idx, K, Kinv, c2w0, span, width, height)
            if cand is not None and _valid(cand, times, eyes, novel, placed):
                obj = cand
                break
        if obj is None:
            raise InputError(f"could not place {num_objects} objects without overlap (seed {seed})")
        placed.append((obj, np.stack([obj.position_at(float(t)) for t in times])))
        objects.append(obj)
    return Scene(
        objects=objects,
        K=K,
        width=width,
        height=height,
        num_frames=num_frames,
        fps=fps,
        camera=camera,
        seed=seed,
    )


def _sample_object(rng, kind, idx, K, Kinv, c2w0, span, width, height) -> SceneObject | None:
    """One candidate object: shape, placement at t = 0 (visible near the image centre), motion, texture."""
    first = idx == 0
    if kind == "sphere":
        radius, half = float(rng.uniform(0.15, 0.32)), (0.0, 0.0, 0.0)
        size = radius
    else:
        radius, half = 0.0, tuple(float(h) for h in rng.uniform(0.1, 0.27, 3))
        size = float(np.mean(half))
    resting = (not first) and rng.random() < 0.5
    # Pixel near the centre; the first object sits on the pivot ray.
    if first:
        u = width / 2 + rng.uniform(-0.05, 0.05) * width
        v = height / 2 + rng.uniform(-0.05, 0.05) * height
    else:
        u = width / 2 + rng.uniform(-0.33, 0.33) * width
        v = height / 2 + rng.uniform(-0.3, 0.38) * height
    ray = c2w0[:3, :3] @ (Kinv @ np.array([u, v, 1.0]))  # z-depth-1 ray in world
    eye = c2w0[:3, 3]
    if kind == "box":
        yaw = rng.uniform(0, 2 * math.pi)
        rot = np.array([0.0, yaw, 0.0]) if resting else rng.normal(size=3) * rng.uniform(0.3, 1.5)
    else:
        rot = rng.normal(size=3)
    obj = SceneObject(
        kind=kind, radius=radius, half_extents=half if kind == "box" else (0.0, 0.0, 0.0), rotation=rot
    )
    lowest = obj.extent_along(DOWN, 0.0)
    if resting:
        y = -lowest - 0.004  # rests 4 mm above the ground (world y = 0), no touching surfaces
        if ray[1] <= 1e-6:
            return None
        z = (y - eye[1]) / ray[1]
    else:
        z = rng.uniform(1.8, 2.4) if first else rng.uniform(1.5, 3.0)
    if not 1.5 <= z <= 3.0:
        return None
    centre = eye + z * ray
    # Motion: ~20% static (never the first object), else drift / oscillate / tumble moderately.
    static = (not first) and rng.random() < 0.2
    vel = np.zeros(3)
    omega = np.zeros(3)
    amp = np.zeros(3)
    freq, phase = 0.0, 0.0
    if not static:
        heading = rng.uniform(0, 2 * math.pi)
        speed = rng.uniform(0.1, 0.35) / span
        vel = speed * np.array([math.cos(heading), 0.0, math.sin(heading)])
        if resting and kind == "sphere":
            omega = np.cross(-DOWN, vel) / radius  # rolling without slipping
        elif resting:
            omega = np.array([0.0, rng.uniform(-1.5, 1.5) / span, 0.0])
        else:
            vel[1] = rng.uniform(-0.1, 0.1) / span
            axis = rng.normal(size=3)
            omega = axis / np.linalg.norm(axis) * rng.uniform(0.5, 2.0) / span
            amp = rng.uniform(-0.06, 0.06, 3)
            freq = rng.uniform(0.5, 1.5) / span
            phase = rng.uniform(0, 2 * math.pi)
    obj.position = tuple(float(x) for x in centre)
    obj.velocity = tuple(float(x) for x in vel)
    obj.angular_velocity = tuple(float(x) for x in omega)
    obj.osc_amplitude = tuple(float(x) for x in amp)
    obj.osc_frequency = float(freq)
    obj.osc_phase = float(phase)
    obj.name = f"{kind}{idx}"
    obj.tex_seed = int(rng.integers(1 << 30))
    obj.tex_scale = float(size * rng.uniform(0.35, 0.6))
    obj.palette = _palette(rng)
    return obj


def _valid(obj: SceneObject, times, eyes, novel, placed) -> bool:
    """Above the ground, clear of the source and arcball cameras and of the other objects at all times,
    and not hidden behind another object in the first frame (angular separation of the bounding discs)."""
    R = obj.bounding_radius
    c0 = np.asarray(obj.position) - eyes[0]
    for other, centres in placed:
        o0 = centres[0] - eyes[0]
        cosang = float(c0 @ o0) / (np.linalg.norm(c0) * np.linalg.norm(o0))
        ang = math.acos(min(1.0, max(-1.0, cosang)))
        radii = math.asin(min(1.0, R / np.linalg.norm(c0))) + math.asin(
            min(1.0, other.bounding_radius / np.linalg.norm(o0))
        )
        if ang < 0.6 * radii:
            return False
    for k, t in enumerate(times):
        c = obj.position_at(float(t))
        if c[1] + obj.extent_along(DOWN, float(t)) > -0.002:  # below the ground (y = 0)
            return False
        if c[1] - R < -3.0:  # too high
            return False
        if np.linalg.norm(eyes[k] - c) < R + 0.4 or np.min(np.linalg.norm(novel[k] - c, axis=1)) < R + 0.3:
            return False
        for other, centres in placed:
            if np.linalg.norm(centres[k] - c) < R + other.bounding_radius + 0.04:
                return False
    return True

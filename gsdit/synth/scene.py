"""Procedural dynamic scenes with exact ground truth: the description and the random generator.

A :class:`Scene` is a list of rigid :class:`SceneObject` s (planes, spheres, boxes), a camera path and
intrinsics. Object ``m`` is ``scene.objects[m]`` and its index is the id written to the id maps of
:func:`gsdit.synth.render_scene`. Scenes from :func:`make_scene` always use

* id 0 — the ground: a large textured plane (world ``y = 0``; world "up" is −y, OpenCV-style);
* id 1 — the backdrop: a big box seen from the inside (``inward=True``), i.e. a room whose far wall is
  the backdrop and whose side walls and ceiling enclose every reasonable camera, so no ray escapes
  (id −1, "no hit", can only appear for cameras outside the room);
* ids 2.. — the foreground spheres and boxes, placed 1.5–3 m in front of the first camera around the
  arcball pivot (0, 0, 2) of the source camera, some resting on the ground, some floating.

Time ``t`` is continuous and counted in source frames. An object's pose is

    R(t) = Exp(ω t) · Exp(r₀),     p(t) = p₀ + v t + a ⊙ (sin(2π f t + φ) − sin φ),

so ``pose(0)`` is the placement (``position``, ``rotation``). Rolling spheres use ω = (n_up × v) / r,
which keeps their contact point still. The camera is a slow dolly from ``start`` to ``end`` with a
small handheld shake, always looking at a (slightly wandering) target near the pivot, with a small roll.
Textures live in each object's local frame (see :mod:`gsdit.synth.textures`).
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from gsdit.errors import InputError
from gsdit.utils.jsonable import jsonable

__all__ = [
    "SceneObject",
    "CameraPath",
    "Scene",
    "make_scene",
    "rotvec_to_matrix",
    "look_at",
    "SCENE_FORMAT",
]

SCENE_FORMAT = "gsdit-synth-scene"
_KINDS = ("plane", "sphere", "box")
_DOWN = np.array([0.0, 1.0, 0.0])  # world "down" (+y); "up" is −y


def rotvec_to_matrix(rotvec) -> np.ndarray:  # [3] -> [3, 3]
    """Rodrigues' formula: the rotation by |r| radians about r / |r|."""
    r = np.asarray(rotvec, dtype=np.float64)
    theta = float(np.linalg.norm(r))
    if theta < 1e-15:
        return np.eye(3)
    k = r / theta
    Kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(theta) * Kx + (1.0 - math.cos(theta)) * (Kx @ Kx)


def look_at(eye, target, roll: float = 0.0) -> np.ndarray:  # -> [4, 4]
    """OpenCV camera-to-world looking from ``eye`` at ``target`` (x right, y down, z forward), world up −y,
    then rolled by ``roll`` radians about the optical axis."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(_DOWN, z)
    if np.linalg.norm(x) < 1e-9:  # looking straight up or down
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = math.cos(roll), math.sin(roll)
    R = np.stack([x, y, z], axis=1) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    out = np.eye(4)
    out[:3, :3] = R
    out[:3, 3] = eye
    return out


def _vec(v, n: int = 3) -> tuple[float, ...]:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise InputError(f"expected {n} finite numbers, got {v!r}")
    return tuple(float(x) for x in a)


@dataclass
class SceneObject:
    """One rigid body. Geometry is given in its local frame:

    * ``plane``: the rectangle |x| ≤ hx, |y| ≤ hy of the local plane z = 0 (normal +z), hx, hy from
      ``half_extents``; two-sided.
    * ``sphere``: centre at the local origin, ``radius``.
    * ``box``: |x_k| ≤ half_extents[k]; ``inward=True`` shows only the inside faces (a room).
    """

    kind: str  # "plane" | "sphere" | "box"
    name: str = ""
    radius: float = 0.0  # sphere
    half_extents: tuple[float, float, float] = (0.0, 0.0, 0.0)  # box; plane uses (hx, hy, ·)
    inward: bool = False  # box seen from the inside
    # Motion (see the module docstring); t in frames.
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # world position of the local origin at t = 0
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)  # axis-angle orientation at t = 0
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # metres / frame
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad / frame, world axis
    osc_amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)  # metres
    osc_frequency: float = 0.0  # cycles / frame
    osc_phase: float = 0.0  # radians
    # Texture (gsdit.synth.textures): cell size in metres, hash seed, palette of RGB colours in [0, 1].
    tex_seed: int = 0
    tex_scale: float = 0.1
    palette: tuple[tuple[float, float, float], ...] = ((0.5, 0.5, 0.5),)

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise InputError(f"object kind must be one of {_KINDS}, got {self.kind!r}")
        for name in ("half_extents", "position", "rotation", "velocity", "angular_velocity", "osc_amplitude"):
            setattr(self, name, _vec(getattr(self, name)))
        self.radius = float(self.radius)
        self.inward = bool(self.inward)
        self.osc_frequency = float(self.osc_frequency)
        self.osc_phase = float(self.osc_phase)
        self.tex_seed = int(self.tex_seed)
        self.tex_scale = float(self.tex_scale)
        self.palette = tuple(_vec(c) for c in self.palette)
        if self.kind == "sphere" and not self.radius > 0:
            raise InputError(f"sphere radius must be > 0, got {self.radius}")
        if self.kind == "box" and not min(self.half_extents) > 0:
            raise InputError(f"box half_extents must be > 0, got {self.half_extents}")
        if self.kind == "plane" and not min(self.half_extents[:2]) > 0:
            raise InputError(f"plane half_extents (hx, hy) must be > 0, got {self.half_extents}")
        if not self.tex_scale > 0:
            raise InputError(f"tex_scale must be > 0, got {self.tex_scale}")
        if not 1 <= len(self.palette) <= 16:
            raise InputError(f"palette needs 1..16 colours, got {len(self.palette)}")

    # -- motion ---------------------------------------------------------------------------------------
    def rotation_at(self, t: float) -> np.ndarray:  # [3, 3]
        return rotvec_to_matrix(np.asarray(self.angular_velocity) * t) @ rotvec_to_matrix(self.rotation)

    def position_at(self, t: float) -> np.ndarray:  # [3]
        w = 2.0 * math.pi * self.osc_frequency
        osc = math.sin(w * t + self.osc_phase) - math.sin(self.osc_phase)
        return (
            np.asarray(self.position) + np.asarray(self.velocity) * t + np.asarray(self.osc_amplitude) * osc
        )

    def pose(self, t: float) -> np.ndarray:  # [4, 4] object-to-world
        """Object-to-world transform at (continuous) time ``t`` in frame units."""
        out = np.eye(4)
        out[:3, :3] = self.rotation_at(t)
        out[:3, 3] = self.position_at(t)
        return out

    @property
    def is_static(self) -> bool:
        return not (any(self.velocity) or any(self.angular_velocity) or any(self.osc_amplitude))

    @property
    def bounding_radius(self) -> float:
        if self.kind == "sphere":
            return self.radius
        return float(np.linalg.norm(self.half_extents))

    def extent_along(self, direction, t: float) -> float:
        """Support function: max over the body of (x − centre) · direction (unit direction, world)."""
        d = np.asarray(direction, dtype=np.float64)
        if self.kind == "sphere":
            return self.radius * float(np.linalg.norm(d))
        dl = self.rotation_at(t).T @ d
        h = np.asarray(self.half_extents)
        if self.kind == "plane":
            h = np.array([h[0], h[1], 0.0])
        return float(np.abs(dl) @ h)


@dataclass
class CameraPath:
    """Source camera: a linear dolly ``start → end`` (reached at t = ``duration``) plus handheld shake,
    looking at ``target`` (plus a slow wander) with a small roll. ``c2w(0)`` = ``look_at(start, target)``."""

    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    end: tuple[float, float, float] = (0.0, 0.0, 0.0)
    duration: float = 1.0  # frames
    target: tuple[float, float, float] = (0.0, 0.0, 2.0)
    target_amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    target_frequency: float = 0.0  # cycles / frame
    target_phase: float = 0.0
    shake_amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)  # metres
    shake_frequency: tuple[float, float, float] = (0.0, 0.0, 0.0)  # cycles / frame
    shake_phase: tuple[float, float, float] = (0.0, 0.0, 0.0)
    roll_amplitude: float = 0.0  # radians
    roll_frequency: float = 0.0
    roll_phase: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            setattr(self, f.name, _vec(v) if isinstance(v, (tuple, list, np.ndarray)) else float(v))
        if not self.duration > 0:
            raise InputError(f"camera duration must be > 0, got {self.duration}")

    @staticmethod
    def _osc(a, f, phase, t: float) -> np.ndarray:
        a, f, phase = (np.asarray(x, dtype=np.float64) for x in (a, f, phase))
        return a * (np.sin(2.0 * math.pi * f * t + phase) - np.sin(phase))

    def eye(self, t: float) -> np.ndarray:  # [3]
        s = t / self.duration
        p = (1.0 - s) * np.asarray(self.start) + s * np.asarray(self.end)
        return p + self._osc(self.shake_amplitude, self.shake_frequency, self.shake_phase, t)

    def c2w(self, t: float) -> np.ndarray:  # [4, 4]
        tgt = np.asarray(self.target) + self._osc(
            self.target_amplitude, self.target_frequency, self.target_phase, t
        )
        roll = float(self._osc(self.roll_amplitude, self.roll_frequency, self.roll_phase, t))
        return look_at(self.eye(t), tgt, roll)


@dataclass
class Scene:
    """A dynamic scene: rigid objects (index = id in the id maps), intrinsics and the source camera path."""

    objects: list[SceneObject]
    K: np.ndarray  # [3, 3]
    width: int
    height: int
    num_frames: int
    fps: float
    camera: CameraPath = field(default_factory=CameraPath)
    light_dir: tuple[float, float, float] = (0.35, -0.85, -0.4)  # towards the light, world
    ambient: float = 0.55  # shade = ambient + (1 − ambient) · max(0, n·l)
    seed: int | None = None

    def __post_init__(self) -> None:
        self.K = np.asarray(self.K, dtype=np.float64)
        if self.K.shape != (3, 3) or not np.all(np.isfinite(self.K)):
            raise InputError(f"scene K must be a finite 3x3 matrix, got {self.K.shape}")
        self.width, self.height, self.num_frames = int(self.width), int(self.height), int(self.num_frames)
        if self.width < 1 or self.height < 1 or self.num_frames < 1:
            raise InputError(f"scene size must be positive, got {self.num_frames}x{self.height}x{self.width}")
        self.fps = float(self.fps)
        l = np.asarray(_vec(self.light_dir))
        if np.linalg.norm(l) == 0:
            raise InputError("light_dir must be non-zero")
        self.light_dir = tuple(float(x) for x in l / np.linalg.norm(l))
        self.ambient = float(self.ambient)
        if not self.objects:
            raise InputError("scene has no objects")

    def camera_c2w(self, t: float) -> np.ndarray:  # [4, 4]
        """Source camera-to-world at time ``t`` (frames)."""
        return self.camera.c2w(t)

    def camera_path(self, times=None) -> np.ndarray:  # [T, 4, 4]
        """Source cameras at ``times`` (default every frame 0..num_frames−1)."""
        times = np.arange(self.num_frames) if times is None else np.asarray(times, dtype=np.float64)
        return np.stack([self.camera_c2w(float(t)) for t in times])

    def object_poses(self, t: float) -> np.ndarray:  # [M, 4, 4]
        """Object-to-world transforms of every object at time ``t``."""
        return np.stack([o.pose(t) for o in self.objects])

    def local_to_world(
        self,
        ids: np.ndarray,  # [N] int object index
        local: np.ndarray,  # [N, 3] points in each object's local frame
        t: float,
    ) -> np.ndarray:  # [N, 3] world points at time t
        """Carry surface points, given as (object id, local point), to world space at time ``t``."""
        ids = np.asarray(ids)
        local = np.asarray(local, dtype=np.float64)
        if ids.size and (ids.min() < 0 or ids.max() >= len(self.objects)):
            raise InputError(f"ids must be in 0..{len(self.objects) - 1}")
        P = self.object_poses(t)[ids]  # [N, 4, 4]
        return np.einsum("nij,nj->ni", P[:, :3, :3], local) + P[:, :3, 3]

    # -- serialisation ----------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-serialisable description with every parameter (floats round-trip exactly through json)."""
        return {
            "format": SCENE_FORMAT,
            "version": 1,
            "objects": [jsonable(asdict(o)) for o in self.objects],
            "K": self.K.tolist(),
            "width": self.width,
            "height": self.height,
            "num_frames": self.num_frames,
            "fps": self.fps,
            "camera": jsonable(asdict(self.camera)),
            "light_dir": list(self.light_dir),
            "ambient": self.ambient,
            "seed": self.seed,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Scene:
        if not isinstance(d, dict) or d.get("format") != SCENE_FORMAT:
            raise InputError(f"not a {SCENE_FORMAT} description (format={d.get('format')!r})")
        if d.get("version") != 1:
            raise InputError(f"unsupported {SCENE_FORMAT} version {d.get('version')!r}")
        try:
            objects = [SceneObject(**o) for o in d["objects"]]
            camera = CameraPath(**d["camera"])
            return cls(
                objects=objects,
                K=np.asarray(d["K"], dtype=np.float64),
                width=d["width"],
                height=d["height"],
                num_frames=d["num_frames"],
                fps=d["fps"],
                camera=camera,
                light_dir=tuple(d["light_dir"]),
                ambient=d["ambient"],
                seed=d.get("seed"),
            )
        except (KeyError, TypeError) as e:
            raise InputError(f"bad {SCENE_FORMAT} description: {e}") from None


# ---------------------------------------------------------------------------------------------------------
# Procedural generator
# ---------------------------------------------------------------------------------------------------------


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
    lowest = obj.extent_along(_DOWN, 0.0)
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
            omega = np.cross(-_DOWN, vel) / radius  # rolling without slipping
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
        if c[1] + obj.extent_along(_DOWN, float(t)) > -0.002:  # below the ground (y = 0)
            return False
        if c[1] - R < -3.0:  # too high
            return False
        if np.linalg.norm(eyes[k] - c) < R + 0.4 or np.min(np.linalg.norm(novel[k] - c, axis=1)) < R + 0.3:
            return False
        for other, centres in placed:
            if np.linalg.norm(centres[k] - c) < R + other.bounding_radius + 0.04:
                return False
    return True

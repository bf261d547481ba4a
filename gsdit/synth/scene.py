"""Procedural dynamic scenes with exact ground truth: the scene description (:mod:`.generator` makes them).

A :class:`Scene` is a list of rigid :class:`SceneObject` s (planes, spheres, boxes), a camera path and
intrinsics. Object ``m`` is ``scene.objects[m]`` and its index is the id written to the id maps of
:func:`gsdit.synth.render_scene`. Scenes from :func:`gsdit.synth.generator.make_scene` always use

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

import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from gsdit.errors import InputError
from gsdit.utils.jsonable import jsonable

__all__ = [
    "SceneObject",
    "CameraPath",
    "Scene",
    "rotvec_to_matrix",
    "look_at",
    "SCENE_FORMAT",
    "DOWN",
]

SCENE_FORMAT = "gsdit-synth-scene"
_KINDS = ("plane", "sphere", "box")
DOWN = np.array([0.0, 1.0, 0.0])  # world "down" (+y); "up" is −y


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
    x = np.cross(DOWN, z)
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

"""A synthetic clip with a known disocclusion, and its ground-truth holes (shared by the pair tests).

A textured ball (radius 0.45 m, 2.5 m away) slides right 1.1 m over the clip in front of a textured room
while the camera trucks 0.3 m to the right, keeping its eye on a point 2.5 m ahead: the background the ball
covered in frame 0 is uncovered, and the camera turns onto a strip of the room that frame 0 does not
see. Nothing rotates, so no surface of the ball that frame 0 misses comes into view but a ~1 px rim.

The ground-truth hole map comes from the scene alone (exact ray casts of :mod:`gsdit.synth.groundtruth`),
not from any field or render: pixel p of frame t is a hole when the surface point seen there at time t
is not visible in frame 0 (out of its frame or occluded there), i.e. no frame-0 pixel shows it.
"""

from __future__ import annotations

import math

import numpy as np

from gsdit.synth.groundtruth import pixel_centres, track_points
from gsdit.synth.raycast import SceneRender, render_scene
from gsdit.synth.scene import CameraPath, Scene, SceneObject

__all__ = ["disocclusion_scene", "ground_truth_holes", "FRAMES", "HEIGHT", "WIDTH"]

FRAMES, HEIGHT, WIDTH = 17, 64, 96


def disocclusion_scene(frames: int = FRAMES, height: int = HEIGHT, width: int = WIDTH) -> Scene:
    """The scene of the module docstring (60° horizontal field of view, as gsdit assumes for a video)."""
    f = 0.5 * width / math.tan(math.radians(30.0))
    K = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
    span = frames - 1
    objects = [
        SceneObject(
            kind="plane",
            name="ground",
            half_extents=(40.0, 40.0, 0.0),
            rotation=(math.pi / 2, 0.0, 0.0),
            tex_seed=1,
            tex_scale=0.25,
            palette=((0.3, 0.3, 0.3), (0.7, 0.7, 0.6), (0.5, 0.4, 0.3)),
        ),
        SceneObject(
            kind="box",
            name="backdrop",
            inward=True,
            half_extents=(7.0, 2.7, 7.0),
            position=(0.0, -2.1, 3.0),
            tex_seed=2,
            tex_scale=0.5,
            palette=((0.6, 0.7, 0.8), (0.4, 0.5, 0.3), (0.8, 0.6, 0.5)),
        ),
        SceneObject(
            kind="sphere",
            name="ball",
            radius=0.45,
            position=(-0.6, -0.55, 2.5),
            velocity=(1.12 / span, 0.0, 0.0),
            tex_seed=3,
            tex_scale=0.08,
            palette=((0.9, 0.2, 0.2), (0.2, 0.8, 0.3), (0.2, 0.3, 0.9), (0.9, 0.9, 0.2)),
        ),
    ]
    camera = CameraPath(start=(0.0, -1.2, 0.0), end=(0.3, -1.2, 0.0), duration=span, target=(0.0, -0.7, 2.5))
    return Scene(objects=objects, K=K, width=width, height=height, num_frames=frames, fps=8.0, camera=camera)


def ground_truth_holes(scene: Scene, render: SceneRender | None = None) -> np.ndarray:  # [T, H, W] bool
    """True where frame t shows a surface point that frame 0 does not see (module docstring)."""
    T, H, W = scene.num_frames, scene.height, scene.width
    cams = scene.camera_path()
    uv = pixel_centres(H, W)
    holes = np.zeros((T, H, W), bool)
    for t in range(1, T):
        # The points seen in frame t (query frame 1 of the pair of cameras [0, t]), checked in frame 0.
        pts = track_points(scene, 1, uv, c2w=cams[[0, t]], times=np.array([0.0, t]), height=H, width=W)
        holes[t] = ~pts.visible[0].reshape(H, W)
    return holes


def render(scene: Scene) -> SceneRender:
    """The source video with exact depth."""
    return render_scene(scene)
